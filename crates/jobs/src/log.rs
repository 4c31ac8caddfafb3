//! What a frame's jobs did: one record per job, one per worker, in storage that is allocated
//! once and reused frame after frame.

/// One job of a frame: when it ran (nanoseconds from the frame's start), on which worker, and
/// whether the worker had stolen it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct JobRecord {
    /// Start, nanoseconds after the frame began.
    pub start_ns: u64,
    /// End, nanoseconds after the frame began.
    pub end_ns: u64,
    /// The worker that ran it (`0..threads`).
    pub worker: u16,
    /// Whether it came to that worker by a steal (it was first given to another).
    pub stolen: bool,
}

impl JobRecord {
    /// How long the job ran.
    pub fn nanos(&self) -> u64 {
        self.end_ns.saturating_sub(self.start_ns)
    }
}

/// One worker's share of a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WorkerRecord {
    /// Jobs it ran.
    pub jobs: u32,
    /// Successful steals (each takes a range of jobs from another worker's deque).
    pub steals: u32,
    /// Nanoseconds spent inside jobs.
    pub busy_ns: u64,
    /// When it finished its last job, nanoseconds after the frame began.
    pub last_end_ns: u64,
}

/// A frame's job records. Sized by [`JobLog::with_capacity`] once; [`crate::JobSystem::run`]
/// reuses it without allocating as long as the job and worker counts fit.
#[derive(Clone, Debug, Default)]
pub struct JobLog {
    /// One record per job, in job order.
    pub jobs: Vec<JobRecord>,
    /// One record per worker.
    pub workers: Vec<WorkerRecord>,
    /// The frame's wall time in nanoseconds, from handing the jobs out to the last one done.
    pub wall_ns: u64,
}

impl JobLog {
    /// Storage for frames of up to `jobs` jobs on up to `workers` workers.
    pub fn with_capacity(jobs: usize, workers: usize) -> Self {
        JobLog {
            jobs: Vec::with_capacity(jobs),
            workers: Vec::with_capacity(workers),
            wall_ns: 0,
        }
    }

    /// Clears the records for a frame of `jobs` jobs on `workers` workers (allocates only when
    /// the capacity is too small).
    pub(crate) fn reset(&mut self, jobs: usize, workers: usize) {
        self.jobs.clear();
        self.jobs.resize(jobs, JobRecord::default());
        self.workers.clear();
        self.workers.resize(workers, WorkerRecord::default());
        self.wall_ns = 0;
    }

    /// Total steals in the frame.
    pub fn steals(&self) -> u32 {
        self.workers.iter().map(|w| w.steals).sum()
    }

    /// Fraction of the workers' time spent in jobs over the frame's wall time (1 = no idle).
    pub fn utilisation(&self) -> f64 {
        if self.wall_ns == 0 || self.workers.is_empty() {
            return 0.0;
        }
        let busy: u64 = self.workers.iter().map(|w| w.busy_ns).sum();
        busy as f64 / (self.wall_ns as f64 * self.workers.len() as f64)
    }
}
