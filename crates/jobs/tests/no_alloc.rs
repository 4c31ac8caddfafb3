//! A frame allocates nothing once the job log has its capacity: a counting global allocator
//! (this test binary holds only this test, so nothing else allocates meanwhile).
#![allow(clippy::unwrap_used)]

use hc_jobs::{CountingAllocator, JobLog, JobSystem, frame_tiles};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator::new();

#[test]
fn frames_allocate_nothing() {
    let tiles = frame_tiles(800, 600, 16, false);
    let mut pool = JobSystem::new("alloc", 2).unwrap();
    let mut log = JobLog::with_capacity(tiles.len(), pool.threads());
    let mut out = vec![0u64; tiles.len()];
    let work = |ctx: hc_jobs::JobCtx, o: &mut u64| {
        let t = tiles[ctx.job];
        // A little arithmetic per pixel so that jobs overlap and steals happen.
        let mut acc = 0u64;
        for i in 0..u64::from(t.w * t.h) * 20 {
            acc = acc.wrapping_mul(6364136223846793005).wrapping_add(i);
        }
        *o = acc;
    };
    for _ in 0..3 {
        pool.run(&mut out, &mut log, work).unwrap(); // warm-up: thread-locals, epoch handles
    }
    let before = GLOBAL.allocations();
    let mut steals = 0;
    for _ in 0..50 {
        pool.run(&mut out, &mut log, work).unwrap();
        steals += log.steals();
    }
    let after = GLOBAL.allocations();
    assert_eq!(
        after - before,
        0,
        "{} allocations in 50 frames ({steals} steals)",
        after - before
    );
    println!(
        "50 frames of {} jobs, {steals} steals, 0 allocations",
        tiles.len()
    );
}
