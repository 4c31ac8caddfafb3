//! Where frames come from and where changes go: the profiler's own pipeline
//! ([`crate::own`]), a viewer's stats socket ([`Attach`]) or a `--stats-jsonl` file
//! ([`replay`]). Each sends [`Event`]s over one channel and takes [`Command`]s through
//! [`Control`], so the model, the panes and the sweep know nothing of the source.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::sync::mpsc::Sender;

use hc_cast::{Effect, Method};
use hc_pipeline::FrameRecord;
use hc_session::{LevelCommand, LiveCommand, LiveCommandError, Switch};

/// What a source sends.
#[derive(Debug)]
pub enum Event {
    /// A frame's statistics.
    Frame(Box<FrameRecord>),
    /// The answer to a command (`ok: ...` or `error: ...`).
    Reply(String),
    /// Something the user should read (a malformed line, a notice of the session).
    Notice(String),
    /// The source has ended, and why (a replay's end, a viewer that went away, an error).
    Ended(String),
}

/// A change to the frames being made.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Command {
    /// Switch the traversal method.
    Method(Method),
    /// A fixed bounding level.
    Level(usize),
    /// One level finer (`true`) or coarser.
    LevelStep(bool),
    /// A render profile by name.
    Profile(String),
    /// Toggle an effect.
    Effect(Effect),
    /// Casting threads (the profiler's own pipeline only).
    Threads(usize),
    /// Start the camera path again (the profiler's own pipeline only).
    Rewind,
}

impl Command {
    /// The live command it is (`None`: threads and rewind, which only the profiler's own
    /// pipeline takes).
    pub fn live(&self) -> Option<LiveCommand> {
        Some(match self {
            Command::Method(m) => LiveCommand::Method(*m),
            Command::Level(l) => LiveCommand::Level(LevelCommand::Fixed(*l)),
            Command::LevelStep(true) => LiveCommand::Level(LevelCommand::Finer),
            Command::LevelStep(false) => LiveCommand::Level(LevelCommand::Coarser),
            Command::Profile(p) => LiveCommand::Profile(p.clone()),
            Command::Effect(e) => LiveCommand::Effect(*e, Switch::Toggle),
            Command::Threads(_) | Command::Rewind => return None,
        })
    }

    /// The command's line in the stats socket's protocol (`None`: the socket has none).
    pub fn socket_line(&self) -> Option<String> {
        self.live().map(|c| c.to_string())
    }
}

/// Why a source did not take a command.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The command itself was refused (nothing changed).
    #[error(transparent)]
    Live(#[from] LiveCommandError),
    /// This source takes no such command.
    #[error("{0}")]
    Unsupported(String),
    /// The attached viewer is gone.
    #[error("the viewer went away ({0})")]
    Gone(std::io::Error),
    /// No casting thread.
    #[error("threads: at least 1")]
    NoThreads,
}

/// Why a source could not be started.
#[derive(Debug, thiserror::Error)]
pub enum FeedError {
    /// No viewer listens at the socket.
    #[error("{}: cannot attach: {cause} (is `heightcast view --stats-socket {}` running?)", .path.display(), .path.display())]
    Attach {
        /// The socket.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// The statistics file cannot be opened.
    #[error("{}: {cause}", .path.display())]
    Open {
        /// The file or socket.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// The reader thread did not start.
    #[error("cannot start the {what} reader: {cause}")]
    Thread {
        /// Which reader.
        what: &'static str,
        /// Why.
        cause: std::io::Error,
    },
}

/// Takes commands to whatever makes the frames.
pub trait Control {
    /// Applies (or sends) `cmd`. `Ok(Some(reply))` when applied at once, `Ok(None)` when the
    /// reply comes later as an [`Event::Reply`], `Err` when this source cannot do it.
    fn send(&mut self, cmd: &Command) -> Result<Option<String>, ControlError>;
    /// The render profiles frames can switch between (by name).
    fn profiles(&self) -> Vec<String>;
    /// The coarsest bounding level, where known.
    fn top_level(&self) -> Option<usize>;
    /// Whether [`Command::Threads`] and [`Command::Rewind`] work (the sweep tries thread
    /// counts only then).
    fn owns_pipeline(&self) -> bool {
        false
    }
    /// One line saying what the source is.
    fn describe(&self) -> String;
}

/// A viewer's `--stats-socket`, attached.
pub struct Attach {
    path: PathBuf,
    out: UnixStream,
}

/// The profiles a viewer offers by default (its own list is not sent on the socket).
const VIEWER_PROFILES: [&str; 3] = ["exact", "balanced", "fast"];

impl Attach {
    /// Connects to `path` and starts a reader thread sending events to `tx`.
    pub fn connect(path: &Path, tx: Sender<Event>) -> Result<Attach, FeedError> {
        let stream = UnixStream::connect(path).map_err(|cause| FeedError::Attach {
            path: path.to_path_buf(),
            cause,
        })?;
        let reader = stream.try_clone().map_err(|cause| FeedError::Open {
            path: path.to_path_buf(),
            cause,
        })?;
        let shown = path.display().to_string();
        std::thread::Builder::new()
            .name("profile-attach".into())
            .spawn(move || read_stream(BufReader::new(reader), &shown, &tx))
            .map_err(|cause| FeedError::Thread {
                what: "socket",
                cause,
            })?;
        Ok(Attach {
            path: path.to_path_buf(),
            out: stream,
        })
    }
}

impl Control for Attach {
    fn send(&mut self, cmd: &Command) -> Result<Option<String>, ControlError> {
        let line = cmd.socket_line().ok_or_else(|| {
            ControlError::Unsupported("an attached viewer cannot change threads or rewind".into())
        })?;
        self.out
            .write_all(format!("{line}\n").as_bytes())
            .map_err(ControlError::Gone)?;
        Ok(None)
    }
    fn profiles(&self) -> Vec<String> {
        VIEWER_PROFILES.iter().map(|s| s.to_string()).collect()
    }
    fn top_level(&self) -> Option<usize> {
        None
    }
    fn describe(&self) -> String {
        format!("attached to {}", self.path.display())
    }
}

/// Reads a stats stream (socket lines: frames and replies) until it ends.
fn read_stream(r: impl BufRead, name: &str, tx: &Sender<Event>) {
    for (k, line) in r.lines().enumerate() {
        let line = match line {
            Ok(l) => l,
            Err(e) => {
                let _ = tx.send(Event::Ended(format!("{name}: read failed: {e}")));
                return;
            }
        };
        let ev = if line.starts_with("ok:") || line.starts_with("error:") {
            Event::Reply(line)
        } else if line.trim().is_empty() {
            continue;
        } else {
            parse_line(&line, name, k + 1)
        };
        if tx.send(ev).is_err() {
            return; // the profiler has stopped
        }
    }
    let _ = tx.send(Event::Ended(format!(
        "{name}: the viewer went away (socket closed)"
    )));
}

/// One JSON line as an event: its frame, or a notice naming the line and the problem.
fn parse_line(line: &str, name: &str, number: usize) -> Event {
    match FrameRecord::parse(line) {
        Ok(f) => Event::Frame(Box::new(f)),
        Err(e) => Event::Notice(format!(
            "{name}: line {number}: not a stats line ({e}); skipped"
        )),
    }
}

/// A replayed `--stats-jsonl` file: nothing to change.
pub struct Replay {
    path: PathBuf,
}

impl Control for Replay {
    fn send(&mut self, _cmd: &Command) -> Result<Option<String>, ControlError> {
        Err(ControlError::Unsupported(format!(
            "{}: a replay cannot change the recorded frames",
            self.path.display()
        )))
    }
    fn profiles(&self) -> Vec<String> {
        Vec::new()
    }
    fn top_level(&self) -> Option<usize> {
        None
    }
    fn describe(&self) -> String {
        format!("replay of {}", self.path.display())
    }
}

/// Reads `path` on a thread of its own, sending each frame (and a notice per malformed line)
/// to `tx`, then [`Event::Ended`].
pub fn replay(path: &Path, tx: Sender<Event>) -> Result<Replay, FeedError> {
    let file = std::fs::File::open(path).map_err(|cause| FeedError::Open {
        path: path.to_path_buf(),
        cause,
    })?;
    let name = path.display().to_string();
    std::thread::Builder::new()
        .name("profile-replay".into())
        .spawn(move || {
            let mut frames = 0usize;
            for (k, line) in BufReader::new(file).lines().enumerate() {
                let ev = match line {
                    Ok(l) if l.trim().is_empty() => continue,
                    Ok(l) => parse_line(&l, &name, k + 1),
                    Err(e) => {
                        let _ = tx.send(Event::Ended(format!(
                            "{name}: line {}: cannot read ({e})",
                            k + 1
                        )));
                        return;
                    }
                };
                frames += usize::from(matches!(ev, Event::Frame(_)));
                if tx.send(ev).is_err() {
                    return;
                }
            }
            let _ = tx.send(Event::Ended(format!(
                "{name}: end of the replay ({frames} frames)"
            )));
        })
        .map_err(|cause| FeedError::Thread {
            what: "replay",
            cause,
        })?;
    Ok(Replay {
        path: path.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::{Control, Event, replay};
    use crate::synthetic::frame;

    #[test]
    fn a_replay_reads_every_frame_and_names_a_malformed_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.jsonl");
        let mut text = String::new();
        for k in 0..3 {
            text += &serde_json::to_string(&frame(k, 1.0, 2.0, 0.1)).unwrap();
            text += "\n";
        }
        text += "{\"frame\": 3, \"truncated\n";
        text += &serde_json::to_string(&frame(4, 1.0, 2.0, 0.1)).unwrap();
        text += "\n";
        std::fs::write(&p, text).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let mut r = replay(&p, tx).unwrap();
        let events: Vec<Event> = rx.iter().collect();
        let frames: Vec<u64> = events
            .iter()
            .filter_map(|e| match e {
                Event::Frame(f) => Some(f.frame),
                _ => None,
            })
            .collect();
        assert_eq!(frames, [0, 1, 2, 4]);
        let notice = events.iter().find_map(|e| match e {
            Event::Notice(n) => Some(n.clone()),
            _ => None,
        });
        assert!(
            notice
                .as_deref()
                .is_some_and(|n| n.contains("line 4: not a stats line")),
            "{notice:?}"
        );
        assert!(matches!(events.last(), Some(Event::Ended(e)) if e.contains("4 frames")));
        assert!(
            r.send(&super::Command::Rewind)
                .unwrap_err()
                .to_string()
                .contains("cannot change")
        );
    }
}
