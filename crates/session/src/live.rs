//! Live commands: the changes a running session's frames take while it flies. One type for
//! the three ways they arrive — the viewer's keys, the viewer's statistics socket (whose line
//! protocol is [`LiveCommand`]'s `FromStr` and `Display`) and the terminal profiler — and one
//! [`LiveCommand::apply`] over whatever holds the switches ([`LiveTarget`]: the viewer's live
//! state, the profiler's own pipeline).
//!
//! ```text
//! method raster            # any method name
//! level 3 | level auto | level finer | level coarser
//! profile balanced         # one of the session's profiles (exact, balanced, fast, a file's)
//! effect fog on|off|toggle # any effect the pack supports
//! pause | resume           # stop making frames / go on
//! screenshot [PATH]
//! ```

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use hc_cast::{Effect, Effects, EffectsError, Method, UnknownMethod};

/// A change to the frames being made.
#[derive(Clone, Debug, PartialEq)]
pub enum LiveCommand {
    /// Switch the traversal method.
    Method(Method),
    /// Change the bounding level.
    Level(LevelCommand),
    /// A render profile by name.
    Profile(String),
    /// Turn an effect on, off or over.
    Effect(Effect, Switch),
    /// Stop making frames.
    Pause,
    /// Go on making frames.
    Resume,
    /// Save the next frame (to this path, else a numbered name).
    Screenshot(Option<PathBuf>),
}

/// Which bounding level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelCommand {
    /// This level.
    Fixed(usize),
    /// The session's own choice (its size rule or its controller).
    Auto,
    /// One step finer (lower) than the level in use ([`level_step`]).
    Finer,
    /// One step coarser.
    Coarser,
}

/// What to do with an effect.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Switch {
    /// On (nothing to do when it is).
    On,
    /// Off.
    Off,
    /// Over to the other state.
    Toggle,
}

/// Why a live command was refused: it changed nothing.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LiveCommandError {
    /// Nothing but blanks.
    #[error("empty command")]
    Empty,
    /// Not a command of the protocol (the line, at most 80 characters).
    #[error(
        "unknown command '{0}' (method NAME, level N|auto|finer|coarser, profile NAME, effect NAME [on|off|toggle], pause, resume, screenshot [PATH])"
    )]
    Unknown(String),
    /// Not a method's name.
    #[error(transparent)]
    Method(#[from] UnknownMethod),
    /// Not an effect's name.
    #[error(transparent)]
    Effect(#[from] EffectsError),
    /// Not a level word.
    #[error("level '{0}': not a number, auto, finer or coarser")]
    LevelWord(String),
    /// Not on, off or toggle.
    #[error("effect: '{0}' is not on, off or toggle")]
    SwitchWord(String),
    /// A level the pack does not have.
    #[error("level {level}: not 1..{top}")]
    LevelRange {
        /// Asked for.
        level: usize,
        /// The coarsest there is.
        top: usize,
    },
    /// A profile the session does not have.
    #[error("profile '{name}': not one of {}", .known.join(", "))]
    Profile {
        /// Asked for.
        name: String,
        /// The session's.
        known: Vec<String>,
    },
    /// An effect the pack cannot give.
    #[error("effect {} is not available for this pack", .0.name())]
    Unavailable(Effect),
    /// A command this target does not take.
    #[error("{0}")]
    Unsupported(&'static str),
}

impl FromStr for LiveCommand {
    type Err = LiveCommandError;

    /// One socket line (words separated by blanks).
    fn from_str(line: &str) -> Result<Self, Self::Err> {
        let words: Vec<&str> = line.split_whitespace().collect();
        Ok(match words.as_slice() {
            [] => return Err(LiveCommandError::Empty),
            ["method", m] => LiveCommand::Method(m.parse()?),
            ["level", l] => LiveCommand::Level(match *l {
                "auto" => LevelCommand::Auto,
                "finer" => LevelCommand::Finer,
                "coarser" => LevelCommand::Coarser,
                n => LevelCommand::Fixed(
                    n.parse()
                        .map_err(|_| LiveCommandError::LevelWord(n.to_string()))?,
                ),
            }),
            ["profile", name] => LiveCommand::Profile((*name).to_string()),
            ["effect", e, how @ ..] if how.len() <= 1 => LiveCommand::Effect(
                e.parse()?,
                match how.first() {
                    Some(&"on") => Switch::On,
                    Some(&"off") => Switch::Off,
                    Some(&"toggle") | None => Switch::Toggle,
                    Some(x) => return Err(LiveCommandError::SwitchWord((*x).to_string())),
                },
            ),
            ["pause"] => LiveCommand::Pause,
            ["resume"] => LiveCommand::Resume,
            ["screenshot", p @ ..] if p.len() <= 1 => {
                LiveCommand::Screenshot(p.first().map(PathBuf::from))
            }
            _ => {
                return Err(LiveCommandError::Unknown(
                    line.trim().chars().take(80).collect(),
                ));
            }
        })
    }
}

impl fmt::Display for LiveCommand {
    /// The socket line (which parses back to the same command; a screenshot path with blanks
    /// does not survive).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LiveCommand::Method(m) => write!(f, "method {}", m.name()),
            LiveCommand::Level(LevelCommand::Fixed(l)) => write!(f, "level {l}"),
            LiveCommand::Level(LevelCommand::Auto) => f.write_str("level auto"),
            LiveCommand::Level(LevelCommand::Finer) => f.write_str("level finer"),
            LiveCommand::Level(LevelCommand::Coarser) => f.write_str("level coarser"),
            LiveCommand::Profile(p) => write!(f, "profile {p}"),
            LiveCommand::Effect(e, s) => {
                let s = match s {
                    Switch::On => "on",
                    Switch::Off => "off",
                    Switch::Toggle => "toggle",
                };
                write!(f, "effect {} {s}", e.name())
            }
            LiveCommand::Pause => f.write_str("pause"),
            LiveCommand::Resume => f.write_str("resume"),
            LiveCommand::Screenshot(None) => f.write_str("screenshot"),
            LiveCommand::Screenshot(Some(p)) => write!(f, "screenshot {}", p.display()),
        }
    }
}

/// What live commands change: the switches of the frames a session makes, wherever they are
/// held.
pub trait LiveTarget {
    /// The method for the next frames.
    fn set_method(&mut self, m: Method);
    /// The level asked for (`None`: the session's own), the level the session's own choice
    /// stands at now, and the coarsest level there is.
    fn levels(&self) -> (Option<usize>, usize, usize);
    /// Asks for a level (`None`: the session's own).
    fn set_level(&mut self, level: Option<usize>);
    /// The render profiles by name, in index order.
    fn profiles(&self) -> &[String];
    /// The profile for the next frames, by index.
    fn set_profile(&mut self, k: u8);
    /// The effects in use.
    fn effects(&self) -> Effects;
    /// The effects for the next frames.
    fn set_effects(&mut self, e: Effects);
    /// The effects the pack can give.
    fn available(&self) -> &[Effect];
    /// The distance fog takes when turned on.
    fn fog_distance(&self) -> f32;
    /// Stops (`true`) or resumes making frames.
    fn set_paused(&mut self, _paused: bool) -> Result<(), LiveCommandError> {
        Err(LiveCommandError::Unsupported("this session cannot pause"))
    }
    /// Saves the next frame.
    fn screenshot(&mut self, _path: Option<PathBuf>) -> Result<(), LiveCommandError> {
        Err(LiveCommandError::Unsupported(
            "this session takes no screenshots",
        ))
    }
}

/// The level one step finer (`true`: lower, never below 1) or coarser (never above `top`)
/// than `now`: the one level-step rule.
pub fn level_step(now: usize, top: usize, finer: bool) -> usize {
    if finer {
        now.saturating_sub(1).max(1)
    } else {
        (now + 1).min(top.max(1))
    }
}

impl LiveCommand {
    /// Applies the command to `t` and says what it did (one line); a refused command changes
    /// nothing.
    pub fn apply(&self, t: &mut impl LiveTarget) -> Result<String, LiveCommandError> {
        Ok(match self {
            LiveCommand::Method(m) => {
                t.set_method(*m);
                format!("method {}", m.name())
            }
            LiveCommand::Level(l) => {
                let (asked, auto, top) = t.levels();
                let level = match l {
                    LevelCommand::Auto => {
                        t.set_level(None);
                        return Ok(format!("bounding level auto ({auto} now)"));
                    }
                    LevelCommand::Fixed(n) => *n,
                    LevelCommand::Finer => level_step(asked.unwrap_or(auto), top, true),
                    LevelCommand::Coarser => level_step(asked.unwrap_or(auto), top, false),
                };
                if !(1..=top).contains(&level) {
                    return Err(LiveCommandError::LevelRange { level, top });
                }
                t.set_level(Some(level));
                format!("bounding level {level}")
            }
            LiveCommand::Profile(name) => {
                let known = t.profiles();
                let Some(k) = known.iter().position(|p| p == name) else {
                    return Err(LiveCommandError::Profile {
                        name: name.clone(),
                        known: known.to_vec(),
                    });
                };
                t.set_profile(k as u8);
                format!("profile {name}")
            }
            LiveCommand::Effect(e, s) => {
                if !t.available().contains(e) {
                    return Err(LiveCommandError::Unavailable(*e));
                }
                let mut effects = t.effects();
                let has = effects.has(*e);
                let word = |on: bool| if on { "on" } else { "off" };
                if matches!((s, has), (Switch::On, true) | (Switch::Off, false)) {
                    return Ok(format!("effect {} already {}", e.name(), word(has)));
                }
                let on = effects.toggle(*e, t.fog_distance());
                t.set_effects(effects);
                format!("effect {} {}", e.name(), word(on))
            }
            LiveCommand::Pause => {
                t.set_paused(true)?;
                "paused".into()
            }
            LiveCommand::Resume => {
                t.set_paused(false)?;
                "resumed".into()
            }
            LiveCommand::Screenshot(p) => {
                t.screenshot(p.clone())?;
                "screenshot asked for".into()
            }
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// A target of 6 levels, three profiles, fog and normals available.
    struct T {
        method: Method,
        level: Option<usize>,
        profiles: Vec<String>,
        profile: u8,
        effects: Effects,
        available: Vec<Effect>,
    }

    impl LiveTarget for T {
        fn set_method(&mut self, m: Method) {
            self.method = m;
        }
        fn levels(&self) -> (Option<usize>, usize, usize) {
            (self.level, 3, 6)
        }
        fn set_level(&mut self, level: Option<usize>) {
            self.level = level;
        }
        fn profiles(&self) -> &[String] {
            &self.profiles
        }
        fn set_profile(&mut self, k: u8) {
            self.profile = k;
        }
        fn effects(&self) -> Effects {
            self.effects
        }
        fn set_effects(&mut self, e: Effects) {
            self.effects = e;
        }
        fn available(&self) -> &[Effect] {
            &self.available
        }
        fn fog_distance(&self) -> f32 {
            1000.0
        }
    }

    fn target() -> T {
        T {
            method: Method::Raster,
            level: None,
            profiles: ["exact", "balanced", "fast"].map(String::from).to_vec(),
            profile: 0,
            effects: Effects::NONE,
            available: vec![Effect::Fog, Effect::Normals],
        }
    }

    #[test]
    fn every_command_survives_its_socket_line() {
        let all = [
            LiveCommand::Method(Method::Quadtree),
            LiveCommand::Level(LevelCommand::Fixed(4)),
            LiveCommand::Level(LevelCommand::Auto),
            LiveCommand::Level(LevelCommand::Finer),
            LiveCommand::Level(LevelCommand::Coarser),
            LiveCommand::Profile("fast".into()),
            LiveCommand::Effect(Effect::Fog, Switch::On),
            LiveCommand::Effect(Effect::TracedShadows, Switch::Toggle),
            LiveCommand::Pause,
            LiveCommand::Resume,
            LiveCommand::Screenshot(None),
            LiveCommand::Screenshot(Some("shot.png".into())),
        ];
        for c in all {
            assert_eq!(c.to_string().parse::<LiveCommand>().unwrap(), c, "{c}");
        }
        assert_eq!(
            "  effect   fog ".parse::<LiveCommand>().unwrap(),
            LiveCommand::Effect(Effect::Fog, Switch::Toggle)
        );
    }

    #[test]
    fn garbage_is_refused_with_its_reason() {
        let err = |s: &str| s.parse::<LiveCommand>().unwrap_err();
        assert_eq!(err("  "), LiveCommandError::Empty);
        assert!(matches!(err("method fastest"), LiveCommandError::Method(_)));
        assert!(matches!(err("effect glow on"), LiveCommandError::Effect(_)));
        assert_eq!(
            err("level high"),
            LiveCommandError::LevelWord("high".into())
        );
        assert_eq!(
            err("effect fog maybe"),
            LiveCommandError::SwitchWord("maybe".into())
        );
        assert!(
            err("fly to the moon")
                .to_string()
                .contains("unknown command 'fly to the moon'")
        );
        assert!(matches!(err("pause now"), LiveCommandError::Unknown(_)));
    }

    #[test]
    fn apply_changes_the_target_or_nothing() {
        let mut t = target();
        let run = |t: &mut T, s: &str| s.parse::<LiveCommand>().unwrap().apply(t);
        assert_eq!(run(&mut t, "method hybrid").unwrap(), "method hybrid");
        assert_eq!(t.method, Method::Hybrid);
        // Steps go from the session's own level while none is asked for, within 1..=6.
        assert_eq!(run(&mut t, "level finer").unwrap(), "bounding level 2");
        assert_eq!(run(&mut t, "level finer").unwrap(), "bounding level 1");
        assert_eq!(run(&mut t, "level finer").unwrap(), "bounding level 1");
        assert_eq!(run(&mut t, "level 6").unwrap(), "bounding level 6");
        assert_eq!(run(&mut t, "level coarser").unwrap(), "bounding level 6");
        assert_eq!(
            run(&mut t, "level 7").unwrap_err(),
            LiveCommandError::LevelRange { level: 7, top: 6 }
        );
        assert_eq!(t.level, Some(6));
        assert!(
            run(&mut t, "level auto")
                .unwrap()
                .starts_with("bounding level auto")
        );
        assert_eq!(t.level, None);
        assert_eq!(run(&mut t, "profile fast").unwrap(), "profile fast");
        assert_eq!(t.profile, 2);
        let e = run(&mut t, "profile turbo").unwrap_err();
        assert_eq!(
            e.to_string(),
            "profile 'turbo': not one of exact, balanced, fast"
        );
        assert_eq!(run(&mut t, "effect fog on").unwrap(), "effect fog on");
        assert!(t.effects.has(Effect::Fog));
        assert_eq!(
            run(&mut t, "effect fog on").unwrap(),
            "effect fog already on"
        );
        assert_eq!(run(&mut t, "effect fog").unwrap(), "effect fog off");
        assert_eq!(
            run(&mut t, "effect texture on").unwrap_err(),
            LiveCommandError::Unavailable(Effect::Texture)
        );
        assert!(matches!(
            run(&mut t, "pause").unwrap_err(),
            LiveCommandError::Unsupported(_)
        ));
        assert_eq!(level_step(1, 0, false), 1);
    }
}
