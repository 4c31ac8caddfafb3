//! Work-stealing scheduling of a frame's tiles, with per-job timing.
//!
//! A [`JobSystem`] owns named worker threads, each with a `crossbeam-deque` deque. A frame is a
//! list of jobs (a frame's tiles, in `hc_cast::frame_tiles`' locality order); each worker
//! starts with a
//! contiguous share of it and steals ranges from the others when it runs dry. Every job's
//! start, end, worker and whether it was stolen land in a [`JobLog`] that is allocated once
//! and reused, so a frame takes no lock per job and allocates nothing.
//!
//! ```
//! use hc_jobs::{JobLog, JobSystem};
//!
//! // Twelve jobs of 1..=12 units each; a job's output is its own slot.
//! let sizes: Vec<u64> = (1..=12).collect();
//! let mut sums = vec![0u64; sizes.len()];
//! let mut pool = JobSystem::new("cast", 2).unwrap();
//! let mut log = JobLog::with_capacity(sizes.len(), pool.threads());
//! pool.run(&mut sums, &mut log, |ctx, s| {
//!     *s = (0..sizes[ctx.job]).sum::<u64>() + sizes[ctx.job];
//! })
//! .unwrap();
//! assert_eq!(sums.iter().sum::<u64>(), (1..=12u64).map(|n| n * (n + 1) / 2).sum::<u64>());
//! assert!(log.jobs.iter().all(|r| r.end_ns >= r.start_ns));
//! ```

#[cfg(feature = "testing")]
mod alloc;
mod log;
mod pool;

/// For tests and benchmarks (feature `testing`): a global allocator that counts.
#[cfg(feature = "testing")]
pub use alloc::CountingAllocator;
pub use log::{JobLog, JobRecord, WorkerRecord};
pub use pool::{JobCtx, JobError, JobSystem};

/// The number of cores this process may use (1 when unknown): the default thread count.
pub fn available_threads() -> usize {
    std::thread::available_parallelism().map_or(1, usize::from)
}
