//! The job system runs every job exactly once, records it, steals when work is uneven,
//! survives panicking jobs and names its threads.
#![allow(clippy::unwrap_used)]

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use hc_jobs::{JobError, JobLog, JobSystem};

#[test]
fn every_job_runs_once_and_is_recorded() {
    for threads in [1usize, 2, 3, 5] {
        let mut pool = JobSystem::new("test", threads).unwrap();
        let mut log = JobLog::with_capacity(1000, threads);
        for n in [0usize, 1, 2, 3, 7, 64, 65, 999] {
            let counts: Vec<AtomicU32> = (0..n).map(|_| AtomicU32::new(0)).collect();
            let mut items: Vec<usize> = vec![usize::MAX; n];
            pool.run(&mut items, &mut log, |ctx, it| {
                counts[ctx.job].fetch_add(1, Ordering::Relaxed);
                assert!(ctx.worker < threads);
                *it = ctx.job;
            })
            .unwrap();
            assert!(counts.iter().all(|c| c.load(Ordering::Relaxed) == 1));
            assert!(items.iter().enumerate().all(|(i, &v)| v == i));
            assert_eq!(log.jobs.len(), n);
            assert_eq!(log.workers.len(), threads);
            assert_eq!(
                log.workers.iter().map(|w| w.jobs as usize).sum::<usize>(),
                n
            );
            for r in &log.jobs {
                assert!(r.end_ns >= r.start_ns && r.end_ns <= log.wall_ns);
                assert!(usize::from(r.worker) < threads);
            }
            // A job that ran on a worker other than the one whose initial share held it was
            // stolen (a stolen range can be stolen back, so not the converse).
            for (j, r) in log.jobs.iter().enumerate() {
                let owner = (0..threads)
                    .find(|&w| j >= w * n / threads && j < (w + 1) * n / threads)
                    .unwrap();
                assert!(r.stolen || usize::from(r.worker) == owner, "job {j} of {n}");
            }
        }
    }
}

#[test]
fn uneven_work_is_stolen_and_balanced() {
    let threads = 2;
    let mut pool = JobSystem::new("steal", threads).unwrap();
    let n = 64;
    let mut items = vec![0u8; n];
    let mut log = JobLog::with_capacity(n, threads);
    // All the slow jobs are in worker 0's initial share: worker 1 must steal to stay busy.
    pool.run(&mut items, &mut log, |ctx, _| {
        if ctx.job < n / 2 {
            std::thread::sleep(Duration::from_millis(4));
        }
    })
    .unwrap();
    assert!(log.steals() >= 1, "no steals: {:?}", log.workers);
    assert!(log.jobs.iter().any(|r| r.stolen && r.worker == 1));
    let slow_on_1 = log.jobs[..n / 2].iter().filter(|r| r.worker == 1).count();
    assert!(
        slow_on_1 >= 4,
        "worker 1 took only {slow_on_1} of the slow jobs"
    );
}

#[test]
fn a_panicking_job_is_reported_and_the_pool_survives() {
    let mut pool = JobSystem::new("boom", 2).unwrap();
    let mut items = vec![0u32; 50];
    let mut log = JobLog::with_capacity(50, 2);
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let r = pool.run(&mut items, &mut log, |ctx, it| {
        if ctx.job == 17 {
            panic!("job 17");
        }
        *it = 1;
    });
    std::panic::set_hook(prev);
    match r {
        Err(JobError::Panicked { thread }) => assert!(thread.starts_with("boom-"), "{thread}"),
        other => panic!("expected a panic report, got {other:?}"),
    }
    assert_eq!(items.iter().filter(|&&v| v == 1).count(), 49);
    // The next frame runs normally.
    pool.run(&mut items, &mut log, |_, it| *it = 2).unwrap();
    assert!(items.iter().all(|&v| v == 2));
}

#[test]
fn threads_are_named_by_purpose_and_zero_is_refused() {
    let mut pool = JobSystem::new("cast", 3).unwrap();
    let mut names = vec![String::new(); 30];
    let mut log = JobLog::default();
    pool.run(&mut names, &mut log, |_, n| {
        *n = std::thread::current().name().unwrap_or("").to_string();
    })
    .unwrap();
    assert!(
        names
            .iter()
            .all(|n| ["cast-0", "cast-1", "cast-2"].contains(&n.as_str()))
    );
    assert!(matches!(JobSystem::new("x", 0), Err(JobError::NoThreads)));
}
