//! A frame allocates nothing once the job log has its capacity: a counting global allocator
//! (this test binary holds only this test, so nothing else allocates meanwhile).
#![allow(clippy::unwrap_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use hc_jobs::{JobLog, JobSystem, frame_tiles};

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator, counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as ours.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as ours.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
    let before = ALLOCS.load(Ordering::SeqCst);
    let mut steals = 0;
    for _ in 0..50 {
        pool.run(&mut out, &mut log, work).unwrap();
        steals += log.steals();
    }
    let after = ALLOCS.load(Ordering::SeqCst);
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
