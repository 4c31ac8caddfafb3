//! Work-stealing scheduling of a frame's tiles, with per-job timing.
//!
//! A [`JobSystem`] owns named worker threads, each with a `crossbeam-deque` deque. A frame is a
//! list of jobs (tiles in [`frame_tiles`]' locality order); each worker starts with a
//! contiguous share of it and steals ranges from the others when it runs dry. Every job's
//! start, end, worker and whether it was stolen land in a [`JobLog`] that is allocated once
//! and reused, so a frame takes no lock per job and allocates nothing.
//!
//! ```
//! use hc_jobs::{JobLog, JobSystem, frame_tiles};
//!
//! let tiles = frame_tiles(64, 48, 16, false);
//! let mut sums = vec![0u64; tiles.len()];
//! let mut pool = JobSystem::new("cast", 2).unwrap();
//! let mut log = JobLog::with_capacity(tiles.len(), pool.threads());
//! pool.run(&mut sums, &mut log, |ctx, s| {
//!     let t = tiles[ctx.job];
//!     *s = u64::from(t.w * t.h);
//! })
//! .unwrap();
//! assert_eq!(sums.iter().sum::<u64>(), 64 * 48);
//! assert!(log.jobs.iter().all(|r| r.end_ns >= r.start_ns));
//! ```

mod alloc;
mod log;
mod order;
mod pool;

pub use alloc::CountingAllocator;
pub use log::{JobLog, JobRecord, WorkerRecord};
pub use order::{frame_tiles, hilbert_index};
pub use pool::{JobCtx, JobError, JobSystem};

/// The number of cores this process may use (1 when unknown): the default thread count.
pub fn available_threads() -> usize {
    std::thread::available_parallelism().map_or(1, usize::from)
}
