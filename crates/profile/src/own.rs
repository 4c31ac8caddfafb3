//! The profiler's own pipeline: a [`Session`] flying a camera path in a loop into the null
//! sink, its frames' statistics sent as [`Event`]s, and [`Own`] — the [`Control`] that
//! switches method, level, profile, effects and threads between frames.

use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use hc_cast::{Effect, Effects, Method};
use hc_pipeline::{
    ChannelObserver, FrameRecord, FrameSource, NullSink, Observer, PathSource, StageError, View,
};
use hc_session::{LiveTarget, RunMode, Session};

use crate::feed::{Command, Control, ControlError, Event};

impl From<FrameRecord> for Event {
    fn from(f: FrameRecord) -> Self {
        Event::Frame(Box::new(f))
    }
}

/// What the frames are made with; the pipeline's source reads it at every frame.
#[derive(Clone, Debug)]
pub struct Controls {
    /// Traversal method.
    pub method: Method,
    /// A fixed bounding level (`None`: the session's).
    pub level: Option<usize>,
    /// Render profile (index).
    pub profile: u8,
    /// Effects.
    pub effects: Effects,
    /// Casting threads.
    pub threads: usize,
    /// Stop.
    pub quit: bool,
    /// Start the path again at the next frame.
    rewind: bool,
    /// Restart the pipeline (thread count changed).
    restart: bool,
}

/// The controls behind a lock.
pub struct Live {
    state: Mutex<Controls>,
}

impl Live {
    /// The controls a session starts with.
    pub fn new(session: &Session<'_>) -> Arc<Live> {
        let v = session.view();
        Arc::new(Live {
            state: Mutex::new(Controls {
                method: v.method,
                level: None,
                profile: v.profile,
                effects: v.effects,
                threads: session.threads(),
                quit: false,
                rewind: false,
                restart: false,
            }),
        })
    }

    /// The controls, locked.
    pub fn lock(&self) -> MutexGuard<'_, Controls> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Tells the pipeline to stop after the frames in flight.
    pub fn quit(&self) {
        self.lock().quit = true;
    }
}

/// The path, looped, with the controls over each view.
struct LoopSource<'a> {
    path: &'a PathSource,
    live: &'a Live,
    k: u32,
    default_level: usize,
}

impl FrameSource for LoopSource<'_> {
    fn next_view(&mut self, _frame: u64) -> Result<Option<View>, StageError> {
        let mut c = self.live.lock();
        if c.quit || c.restart {
            return Ok(None);
        }
        if std::mem::take(&mut c.rewind) {
            self.k = 0;
        }
        let n = self.path.frames().max(1);
        let mut v = self
            .path
            .view(self.k % n)
            .ok_or_else(|| format!("camera path frame {}: no camera there", self.k % n))?;
        self.k = self.k.wrapping_add(1);
        v.method = c.method;
        v.level = c.level.unwrap_or(self.default_level);
        // A level asked for (a command, the sweep) is fixed; otherwise `--level auto` stays
        // as the session has it.
        v.auto &= c.level.is_none();
        v.profile = c.profile;
        v.effects = c.effects;
        Ok(Some(v))
    }
}

/// Runs `session` along `path` in a loop until [`Live::quit`], sending every frame to `tx`;
/// a thread-count change restarts the pipeline with a rebuilt caster. Errors end it with an
/// [`Event::Ended`] naming them.
pub fn run(session: &mut Session<'_>, path: &PathSource, live: &Live, tx: &Sender<Event>) {
    let default_level = session.view().level;
    let mut k = 0;
    loop {
        let threads = {
            let mut c = live.lock();
            if c.quit {
                break;
            }
            c.restart = false;
            c.threads
        };
        if threads != session.threads() {
            let params = session.params().clone();
            if let Err(e) = session.set_params(params, threads) {
                let _ = tx.send(Event::Reply(format!("error: threads {threads}: {e}")));
                live.lock().threads = session.threads();
            }
        }
        let mut source = LoopSource {
            path,
            live,
            k,
            default_level,
        };
        let mut sink = NullSink;
        let mut chan = ChannelObserver::to(tx.clone());
        let mut observers: [&mut dyn Observer; 1] = [&mut chan];
        let r = session.run(
            &mut source,
            &mut sink,
            &mut observers,
            RunMode::Pipelined { workspaces: 3 },
        );
        k = source.k;
        if let Err(e) = r {
            let _ = tx.send(Event::Ended(format!("the pipeline stopped: {e}")));
            return;
        }
    }
    let _ = tx.send(Event::Ended("the pipeline stopped".into()));
}

/// [`Control`] of the profiler's own pipeline.
pub struct Own {
    live: Arc<Live>,
    profiles: Vec<String>,
    top: usize,
    default_level: usize,
    available: Vec<Effect>,
    fog_distance: f32,
    what: String,
}

impl Own {
    /// Control over `live` for frames of `session` (its profiles, levels and effects).
    pub fn new(
        live: Arc<Live>,
        session: &Session<'_>,
        available: Vec<Effect>,
        what: String,
    ) -> Own {
        Own {
            live,
            profiles: session.profile_names(),
            top: session.volumes(),
            default_level: session.view().level,
            available,
            fog_distance: session.fog_distance(),
            what,
        }
    }
}

impl Own {
    /// The controls it changes (to stop the pipeline when the profiler ends).
    pub fn live(&self) -> Arc<Live> {
        self.live.clone()
    }
}

/// The profiler's own pipeline's switches, as live commands see them.
struct OwnTarget<'a> {
    c: &'a mut Controls,
    own: &'a Own,
}

impl LiveTarget for OwnTarget<'_> {
    fn set_method(&mut self, m: Method) {
        self.c.method = m;
    }
    fn levels(&self) -> (Option<usize>, usize, usize) {
        (self.c.level, self.own.default_level, self.own.top)
    }
    fn set_level(&mut self, level: Option<usize>) {
        self.c.level = level;
    }
    fn profiles(&self) -> &[String] {
        &self.own.profiles
    }
    fn set_profile(&mut self, k: u8) {
        self.c.profile = k;
    }
    fn effects(&self) -> Effects {
        self.c.effects
    }
    fn set_effects(&mut self, e: Effects) {
        self.c.effects = e;
    }
    fn available(&self) -> &[Effect] {
        &self.own.available
    }
    fn fog_distance(&self) -> f32 {
        self.own.fog_distance
    }
}

impl Control for Own {
    fn send(&mut self, cmd: &Command) -> Result<Option<String>, ControlError> {
        let mut c = self.live.lock();
        let said = match cmd {
            Command::Threads(n) => {
                if *n == 0 {
                    return Err(ControlError::NoThreads);
                }
                if c.threads != *n {
                    c.threads = *n;
                    c.restart = true;
                }
                format!("threads {n}")
            }
            Command::Rewind => {
                c.rewind = true;
                "rewind".into()
            }
            // Every other command is a live one: the one `LiveCommand::apply`.
            live => match live.live() {
                Some(l) => l.apply(&mut OwnTarget {
                    c: &mut c,
                    own: self,
                })?,
                None => return Err(ControlError::Unsupported(format!("{live:?}"))),
            },
        };
        Ok(Some(format!("ok: {said}")))
    }
    fn profiles(&self) -> Vec<String> {
        self.profiles.clone()
    }
    fn top_level(&self) -> Option<usize> {
        Some(self.top)
    }
    fn owns_pipeline(&self) -> bool {
        true
    }
    fn describe(&self) -> String {
        self.what.clone()
    }
}
