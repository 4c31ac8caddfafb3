//! Scripted input (`view --script FILE`): timed events that drive the viewer without a person,
//! in tests and demos. One event a line, `#` starts a comment:
//!
//! ```text
//! # seconds  event
//! 0.0   key down W          # hold a key (names as in the help overlay)
//! 1.0   key up W
//! 1.2   key press 3         # down and up: method 3
//! 1.5   look 120 -30        # mouse-look motion, pixels right and down
//! 2.0   scroll 2            # wheel notches (speed)
//! 2.5   resize 640x480
//! 3.0   screenshot          # or: screenshot out/a.png
//! 4.0   quit
//! ```
//!
//! Times are seconds from the first frame and must not decrease. A line that cannot be read is
//! reported (file, line, why) and left out; the rest of the script still plays.

use std::path::{Path, PathBuf};

use crate::input::Key;

/// One scripted event.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A key goes down (`true`) or up.
    Key(Key, bool),
    /// A key goes down and up (a switch: method, level, effect, screenshot).
    Press(Key),
    /// Mouse-look motion, pixels right and down.
    Look(f64, f64),
    /// Scroll-wheel notches (positive: faster).
    Scroll(f64),
    /// The window's inner size.
    Resize(u32, u32),
    /// A screenshot, to this file or (None) to a name with the time.
    Screenshot(Option<PathBuf>),
    /// Close the viewer.
    Quit,
}

/// A script: events in time order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Script {
    /// `(seconds, event)`, times not decreasing.
    pub events: Vec<(f64, Event)>,
}

/// A script line that cannot be played.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}:{line}: {why}", file.display())]
pub struct ScriptError {
    /// The script file.
    pub file: PathBuf,
    /// Line number, from 1.
    pub line: usize,
    /// What is wrong.
    pub why: LineProblem,
}

/// What is wrong with a script line (or its file).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LineProblem {
    /// The file cannot be read (line 0).
    #[error("cannot read: {0}")]
    Unreadable(String),
    /// A word is missing (what, in words).
    #[error("{0}")]
    Missing(&'static str),
    /// A number is missing (which).
    #[error("missing {0}")]
    MissingNumber(&'static str),
    /// A word that should be a finite number.
    #[error("{what} '{text}' is not a number")]
    NotNumber {
        /// Which number.
        what: &'static str,
        /// The word.
        text: String,
    },
    /// A time before 0.
    #[error("time {0} is negative")]
    Negative(f64),
    /// A time before the previous event's.
    #[error("time {t} is before the previous event's {last}")]
    Earlier {
        /// This line's.
        t: f64,
        /// The previous event's.
        last: f64,
    },
    /// A key event that is not down, up or press.
    #[error("key: '{0}' is not down, up or press")]
    KeyAction(String),
    /// A key of no name the viewer knows (its reason).
    #[error("{0}")]
    Key(String),
    /// A size that is not WIDTHxHEIGHT.
    #[error("resize: '{0}' is not WIDTHxHEIGHT")]
    SizeForm(String),
    /// A side out of range.
    #[error("resize: '{0}' must be 1..16384 a side")]
    SizeRange(String),
    /// An event of no known kind.
    #[error("unknown event '{0}' (key, look, scroll, resize, screenshot, quit)")]
    Event(String),
    /// Words after a complete event.
    #[error("unexpected '{0}' after the event")]
    Extra(String),
}

impl Script {
    /// Reads a script file: the events it could read, and one error for each line it could
    /// not. A file that cannot be read at all is an error of line 0.
    pub fn load(path: &Path) -> (Script, Vec<ScriptError>) {
        match std::fs::read_to_string(path) {
            Ok(text) => Script::parse(&text, path),
            Err(e) => (
                Script::default(),
                vec![ScriptError {
                    file: path.to_path_buf(),
                    line: 0,
                    why: LineProblem::Unreadable(e.to_string()),
                }],
            ),
        }
    }

    /// Parses script text (`file` names it in errors).
    pub fn parse(text: &str, file: &Path) -> (Script, Vec<ScriptError>) {
        let mut s = Script::default();
        let mut errors = Vec::new();
        let mut last = 0.0f64;
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            match parse_line(line) {
                Ok((t, _)) if t < last => errors.push(ScriptError {
                    file: file.to_path_buf(),
                    line: i + 1,
                    why: LineProblem::Earlier { t, last },
                }),
                Ok((t, e)) => {
                    last = t;
                    s.events.push((t, e));
                }
                Err(why) => errors.push(ScriptError {
                    file: file.to_path_buf(),
                    line: i + 1,
                    why,
                }),
            }
        }
        (s, errors)
    }

    /// The events due at or before `t` seconds that have not been taken yet (from `*next` on);
    /// `*next` moves past them.
    pub fn due(&self, t: f64, next: &mut usize) -> &[(f64, Event)] {
        let start = (*next).min(self.events.len());
        let end = start
            + self.events[start..]
                .iter()
                .take_while(|(at, _)| *at <= t)
                .count();
        *next = end;
        &self.events[start..end]
    }
}

fn number(s: Option<&str>, what: &'static str) -> Result<f64, LineProblem> {
    let s = s.ok_or(LineProblem::MissingNumber(what))?;
    s.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| LineProblem::NotNumber {
            what,
            text: s.to_string(),
        })
}

fn parse_line(line: &str) -> Result<(f64, Event), LineProblem> {
    use LineProblem::Missing;
    let mut w = line.split_whitespace();
    let t = number(w.next(), "time")?;
    if t < 0.0 {
        return Err(LineProblem::Negative(t));
    }
    let kind = w.next().ok_or(Missing("missing event after the time"))?;
    let ev = match kind {
        "key" => {
            let how = w.next().ok_or(Missing("key: missing down, up or press"))?;
            let name = w.next().ok_or(Missing("key: missing the key's name"))?;
            let key: Key = name.parse().map_err(LineProblem::Key)?;
            match how {
                "down" => Event::Key(key, true),
                "up" => Event::Key(key, false),
                "press" => Event::Press(key),
                other => return Err(LineProblem::KeyAction(other.to_string())),
            }
        }
        "look" => Event::Look(number(w.next(), "look dx")?, number(w.next(), "look dy")?),
        "scroll" => Event::Scroll(number(w.next(), "scroll notches")?),
        "resize" => {
            let size = w.next().ok_or(Missing("resize: missing WIDTHxHEIGHT"))?;
            let (a, b) = size
                .split_once(['x', 'X'])
                .ok_or_else(|| LineProblem::SizeForm(size.to_string()))?;
            match (a.parse::<u32>(), b.parse::<u32>()) {
                (Ok(x), Ok(y)) if (1..=16384).contains(&x) && (1..=16384).contains(&y) => {
                    Event::Resize(x, y)
                }
                _ => return Err(LineProblem::SizeRange(size.to_string())),
            }
        }
        "screenshot" => Event::Screenshot(w.next().map(PathBuf::from)),
        "quit" => Event::Quit,
        other => return Err(LineProblem::Event(other.to_string())),
    };
    if let Some(extra) = w.next() {
        return Err(LineProblem::Extra(extra.to_string()));
    }
    Ok((t, ev))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_script_reads_in_time_order() {
        let text = "# fly and turn\n0 key down W\n1.5 key up W  # stop\n1.5 key press 3\n1.5 look 120 -30\n2 scroll -1\n2.5 resize 640x480\n3 screenshot out/a.png\n3.5 screenshot\n4 quit\n";
        let (s, errors) = Script::parse(text, Path::new("s.txt"));
        assert!(errors.is_empty(), "{errors:?}");
        assert_eq!(s.events.len(), 9);
        assert_eq!(s.events[0], (0.0, Event::Key(Key::W, true)));
        assert_eq!(s.events[2], (1.5, Event::Press(Key::Digit(3))));
        assert_eq!(s.events[3], (1.5, Event::Look(120.0, -30.0)));
        assert_eq!(s.events[5], (2.5, Event::Resize(640, 480)));
        assert_eq!(
            s.events[6].1,
            Event::Screenshot(Some(PathBuf::from("out/a.png")))
        );
        let mut next = 0;
        assert_eq!(s.due(1.5, &mut next).len(), 4);
        assert_eq!(s.due(1.6, &mut next).len(), 0);
        assert_eq!(s.due(100.0, &mut next).len(), 5);
        assert_eq!(next, 9);
    }

    #[test]
    fn garbage_lines_are_reported_and_skipped() {
        let text = "0 key down W\nbanana\n1 key sideways W\n2 key down NoSuchKey\n3 resize 0x5\n4 look 1\n5 quit now\n6 quit\n5.5 quit";
        let (s, errors) = Script::parse(text, Path::new("bad.txt"));
        assert_eq!(s.events.len(), 2, "{:?}", s.events);
        let lines: Vec<usize> = errors.iter().map(|e| e.line).collect();
        assert_eq!(lines, [2, 3, 4, 5, 6, 7, 9]);
        assert!(matches!(errors[6].why, LineProblem::Earlier { .. }));
        for e in &errors {
            let msg = e.to_string();
            assert!(msg.starts_with(&format!("bad.txt:{}: ", e.line)), "{msg}");
            assert!(!msg.contains('\n'), "one line: {msg}");
        }
        assert_eq!(errors[3].why, LineProblem::SizeRange("0x5".into()));
    }

    #[test]
    fn a_missing_file_is_one_error() {
        let (s, errors) = Script::load(Path::new("/nonexistent/script.txt"));
        assert!(s.events.is_empty());
        assert_eq!(errors.len(), 1);
        assert!(errors[0].to_string().contains("cannot read"));
    }
}
