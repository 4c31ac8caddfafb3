//! The worker pool: persistent named threads, one `crossbeam-deque` deque each, ranges of job
//! indices split in halves and stolen from the cold end.
//!
//! Why ranges and not one deque entry per job: a worker starts a frame with one contiguous
//! range of the (locality-ordered) job list. Before running a job it splits its range in two,
//! keeps the near half and pushes the far half; so its own pops walk the list front to back,
//! and a thief (stealing from the deque's other end) takes the largest, farthest piece, far
//! from what the victim is touching. A deque never holds more than about log2(jobs) entries,
//! so it never outgrows its initial buffer: a frame allocates nothing, and no job takes a
//! lock. The only lock is taken twice per frame per worker (wake up, report done).
//!
//! A frame's closure and items are borrowed from the caller's stack. The workers are
//! persistent, so the borrow is passed as a type-erased pointer; [`JobSystem::run`] does not
//! return until every worker has reported that it left the frame, which is what makes that
//! sound (the same argument as a scoped thread).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::Instant;

use crossbeam_deque::{Steal, Stealer, Worker};

use crate::log::{JobLog, JobRecord, WorkerRecord};

/// Which job a closure is running, and where.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JobCtx {
    /// The worker (`0..threads`).
    pub worker: usize,
    /// The job's index in the frame's list.
    pub job: usize,
}

/// A frame could not complete normally.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// A job panicked; the other jobs of the frame still ran, and the pool is still usable.
    #[error("a job panicked on worker thread '{thread}'")]
    Panicked {
        /// Name of the worker thread.
        thread: String,
    },
    /// The pool could not start its threads.
    #[error("cannot start worker thread '{thread}': {source}")]
    Spawn {
        /// Name of the thread.
        thread: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Zero threads were asked for.
    #[error("a job system needs at least one thread")]
    NoThreads,
}

#[derive(Clone, Copy, Debug)]
struct Range {
    start: usize,
    end: usize,
    stolen: bool,
}

/// A frame in flight, type-erased. It lives on the stack of [`JobSystem::run`].
struct Task {
    n_jobs: usize,
    remaining: AtomicUsize,
    /// Set when a worker failed outside a job: the others stop waiting for its jobs.
    aborted: AtomicBool,
    /// Worker index of the first panicking job, plus one (0: none).
    panicked_on: AtomicUsize,
    t0: Instant,
    run_job: *const (dyn Fn(usize, usize) + Sync),
    records: *mut JobRecord,
    workers: *mut WorkerRecord,
}

#[derive(Clone, Copy)]
struct TaskPtr(*const Task);
// SAFETY: the pointer is only dereferenced by workers between the frame's start and their
// report that they left it, while `run` keeps the task alive (see the module docs).
unsafe impl Send for TaskPtr {}

struct State {
    epoch: u64,
    task: TaskPtr,
    running: usize,
    shutdown: bool,
}

struct Shared {
    state: Mutex<State>,
    start: Condvar,
    done: Condvar,
    stealers: Vec<Stealer<Range>>,
}

fn lock(m: &Mutex<State>) -> MutexGuard<'_, State> {
    // A worker never panics while holding the lock; if one did, the state is still coherent
    // (every field is written in one step).
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A pool of worker threads that runs a frame's jobs with work stealing and records, per job,
/// its start, end, worker and whether it was stolen.
///
/// ```
/// use hc_jobs::{JobLog, JobSystem};
///
/// let mut pool = JobSystem::new("doc", 2).unwrap();
/// let mut squares: Vec<u64> = (0..100).collect();
/// let mut log = JobLog::with_capacity(100, 2);
/// pool.run(&mut squares, &mut log, |_, x| *x *= *x).unwrap();
/// assert_eq!(squares[9], 81);
/// assert_eq!(log.workers.iter().map(|w| w.jobs).sum::<u32>(), 100);
/// ```
pub struct JobSystem {
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
    names: Vec<String>,
}

impl JobSystem {
    /// Starts `threads` workers named `{purpose}-0`, `{purpose}-1`, ...
    pub fn new(purpose: &str, threads: usize) -> Result<Self, JobError> {
        if threads == 0 {
            return Err(JobError::NoThreads);
        }
        let locals: Vec<Worker<Range>> = (0..threads).map(|_| Worker::new_lifo()).collect();
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                epoch: 0,
                task: TaskPtr(std::ptr::null()),
                running: 0,
                shutdown: false,
            }),
            start: Condvar::new(),
            done: Condvar::new(),
            stealers: locals.iter().map(Worker::stealer).collect(),
        });
        let mut pool = JobSystem {
            shared,
            handles: Vec::with_capacity(threads),
            names: Vec::with_capacity(threads),
        };
        for (id, local) in locals.into_iter().enumerate() {
            let name = format!("{purpose}-{id}");
            let shared = Arc::clone(&pool.shared);
            let handle = std::thread::Builder::new()
                .name(name.clone())
                .spawn(move || worker_main(id, &local, &shared))
                .map_err(|source| JobError::Spawn {
                    thread: name.clone(),
                    source,
                })?; // on error, Drop stops the threads already started
            pool.handles.push(handle);
            pool.names.push(name);
        }
        Ok(pool)
    }

    /// The number of worker threads.
    pub fn threads(&self) -> usize {
        self.handles.len()
    }

    /// Runs `f` once on every item, in parallel, and fills `log` with one record per item.
    /// Items are handed out in list order as contiguous ranges (see `hc_cast::frame_tiles` for
    /// a locality order). Returns when every job has finished; a panicking job is caught, the
    /// rest of the frame still runs, and the panic is reported as [`JobError::Panicked`].
    ///
    /// Allocates nothing when `log` already has the capacity (see [`JobLog::with_capacity`]).
    pub fn run<T, F>(&mut self, items: &mut [T], log: &mut JobLog, f: F) -> Result<(), JobError>
    where
        T: Send,
        F: Fn(JobCtx, &mut T) + Sync,
    {
        let n_jobs = items.len();
        let threads = self.threads();
        log.reset(n_jobs, threads);
        if n_jobs == 0 {
            return Ok(());
        }
        let base = ItemPtr(items.as_mut_ptr());
        let call = move |worker: usize, job: usize| {
            // SAFETY: `job < n_jobs`, and each job index is run exactly once: the ranges
            // handed out at the start partition `0..n_jobs`, splitting keeps them disjoint,
            // and a deque entry is popped or stolen exactly once. So no two threads ever hold
            // `&mut` to the same item, and `items` outlives the frame (we block below).
            let item = unsafe { &mut *base.at(job) };
            f(JobCtx { worker, job }, item);
        };
        let call: &(dyn Fn(usize, usize) + Sync + '_) = &call;
        // SAFETY: erases the closure's lifetime only; it is called only until every worker
        // has reported leaving the frame, and we wait for that before `call` is dropped.
        let run_job: *const (dyn Fn(usize, usize) + Sync) = unsafe {
            std::mem::transmute::<
                *const (dyn Fn(usize, usize) + Sync + '_),
                *const (dyn Fn(usize, usize) + Sync + 'static),
            >(call)
        };
        let task = Task {
            n_jobs,
            remaining: AtomicUsize::new(n_jobs),
            aborted: AtomicBool::new(false),
            panicked_on: AtomicUsize::new(0),
            t0: Instant::now(),
            run_job,
            records: log.jobs.as_mut_ptr(),
            workers: log.workers.as_mut_ptr(),
        };
        {
            let mut st = lock(&self.shared.state);
            st.task = TaskPtr(&task);
            st.running = threads;
            st.epoch += 1;
        }
        self.shared.start.notify_all();
        {
            let mut st = lock(&self.shared.state);
            while st.running > 0 {
                st = self
                    .shared
                    .done
                    .wait(st)
                    .unwrap_or_else(PoisonError::into_inner);
            }
            st.task = TaskPtr(std::ptr::null());
        }
        log.wall_ns = task.t0.elapsed().as_nanos() as u64;
        match task.panicked_on.load(Ordering::Acquire) {
            0 if !task.aborted.load(Ordering::Acquire) => Ok(()),
            0 => Err(JobError::Panicked {
                thread: "unknown".into(),
            }),
            w => Err(JobError::Panicked {
                thread: self.names.get(w - 1).cloned().unwrap_or_default(),
            }),
        }
    }
}

impl Drop for JobSystem {
    fn drop(&mut self) {
        lock(&self.shared.state).shutdown = true;
        self.shared.start.notify_all();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

struct ItemPtr<T>(*mut T);
impl<T> ItemPtr<T> {
    fn at(&self, i: usize) -> *mut T {
        // SAFETY (of callers): `i` is in bounds of the slice the pointer came from.
        self.0.wrapping_add(i)
    }
}
// SAFETY: items are `Send` and each is touched by one thread at a time (see `run`).
unsafe impl<T: Send> Send for ItemPtr<T> {}
// SAFETY: as above; sharing the base pointer hands out disjoint items only.
unsafe impl<T: Send> Sync for ItemPtr<T> {}

fn worker_main(id: usize, local: &Worker<Range>, shared: &Shared) {
    let mut seen = 0u64;
    loop {
        let task = {
            let mut st = lock(&shared.state);
            while st.epoch == seen && !st.shutdown {
                st = shared
                    .start
                    .wait(st)
                    .unwrap_or_else(PoisonError::into_inner);
            }
            if st.shutdown {
                return;
            }
            seen = st.epoch;
            st.task
        };
        // SAFETY: `run` published this task and keeps it alive until `running` reaches 0,
        // which cannot happen before our decrement below.
        let task = unsafe { &*task.0 };
        if catch_unwind(AssertUnwindSafe(|| work(id, local, &shared.stealers, task))).is_err() {
            task.aborted.store(true, Ordering::Release);
        }
        // Leave nothing of this frame in the deque (only after an abort can there be any).
        while local.pop().is_some() {}
        let mut st = lock(&shared.state);
        st.running -= 1;
        if st.running == 0 {
            shared.done.notify_all();
        }
    }
}

fn work(id: usize, local: &Worker<Range>, stealers: &[Stealer<Range>], task: &Task) {
    let k = stealers.len();
    let (a, b) = (id * task.n_jobs / k, (id + 1) * task.n_jobs / k);
    if a < b {
        local.push(Range {
            start: a,
            end: b,
            stolen: false,
        });
    }
    // SAFETY: worker `id` alone writes `workers[id]` during the frame; `id < threads`.
    let me = unsafe { &mut *task.workers.add(id) };
    let mut spins = 0u32;
    loop {
        let next = local.pop().or_else(|| steal(id, stealers, me));
        let Some(mut r) = next else {
            if task.remaining.load(Ordering::Acquire) == 0 || task.aborted.load(Ordering::Acquire) {
                return;
            }
            // Others are finishing the last jobs, which cannot be split further.
            spins += 1;
            if spins < 64 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
            continue;
        };
        spins = 0;
        while r.end - r.start > 1 {
            let mid = r.start + (r.end - r.start) / 2;
            local.push(Range { start: mid, ..r });
            r.end = mid;
        }
        let job = r.start;
        let start = task.t0.elapsed();
        // SAFETY: `run_job` is alive for the frame (see `run`).
        let f = unsafe { &*task.run_job };
        if catch_unwind(AssertUnwindSafe(|| f(id, job))).is_err() {
            let _ =
                task.panicked_on
                    .compare_exchange(0, id + 1, Ordering::AcqRel, Ordering::Relaxed);
        }
        let end = task.t0.elapsed();
        // SAFETY: `job < n_jobs` and each job is run once, so this record is ours alone.
        unsafe {
            *task.records.add(job) = JobRecord {
                start_ns: start.as_nanos() as u64,
                end_ns: end.as_nanos() as u64,
                worker: id as u16,
                stolen: r.stolen,
            };
        }
        me.jobs += 1;
        me.busy_ns += (end - start).as_nanos() as u64;
        me.last_end_ns = end.as_nanos() as u64;
        task.remaining.fetch_sub(1, Ordering::AcqRel);
    }
}

/// Takes a range from another worker's deque (the far end of its list), trying each victim in
/// turn from the next worker on; `None` when every other deque is empty.
fn steal(id: usize, stealers: &[Stealer<Range>], me: &mut WorkerRecord) -> Option<Range> {
    let k = stealers.len();
    loop {
        let mut retry = false;
        for o in 1..k {
            match stealers[(id + o) % k].steal() {
                Steal::Success(r) => {
                    me.steals += 1;
                    return Some(Range { stolen: true, ..r });
                }
                Steal::Retry => retry = true,
                Steal::Empty => {}
            }
        }
        if !retry {
            return None;
        }
    }
}
