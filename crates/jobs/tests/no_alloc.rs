//! A frame allocates nothing once the job log has its capacity: a counting global allocator
//! (this test binary holds only this test, so nothing else allocates meanwhile).
#![allow(clippy::unwrap_used)]

use hc_jobs::{CountingAllocator, JobLog, JobSystem};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator::new();

#[test]
fn frames_allocate_nothing() {
    // The tiles of an 800 x 600 frame, 16 pixels a side: their pixel counts.
    let tiles: Vec<u32> = (0..600u32.div_ceil(16))
        .flat_map(|ty| (0..800u32.div_ceil(16)).map(move |tx| (tx, ty)))
        .map(|(tx, ty)| 16u32.min(800 - tx * 16) * 16u32.min(600 - ty * 16))
        .collect();
    let mut pool = JobSystem::new("alloc", 2).unwrap();
    let mut log = JobLog::with_capacity(tiles.len(), pool.threads());
    let mut out = vec![0u64; tiles.len()];
    let work = |ctx: hc_jobs::JobCtx, o: &mut u64| {
        let pixels = tiles[ctx.job];
        // A little arithmetic per pixel so that jobs overlap and steals happen.
        let mut acc = 0u64;
        for i in 0..u64::from(pixels) * 20 {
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
