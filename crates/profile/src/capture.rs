//! Captures: the statistics of a window of frames saved as JSON (into `profiles/captures/` by
//! default), loaded again to compare two side by side, stage by stage.

use std::path::{Path, PathBuf};

use hc_pipeline::FrameRecord;
use serde::{Deserialize, Serialize};

use crate::model::{Config, Model, Series, Stat, cells_per_ray};
use crate::sweep::SweepRow;
use crate::verdict::Verdict;

/// The folder captures go to unless told otherwise.
pub const DEFAULT_DIR: &str = "profiles/captures";
/// The version written; a capture of another version is refused by name.
pub const VERSION: u32 = 1;

/// A saved window of frames with its statistics and verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Capture {
    /// [`VERSION`].
    pub version: u32,
    /// What made the frames.
    pub source: String,
    /// Their configuration.
    pub config: Option<Config>,
    /// Per series: its label and statistic.
    pub stats: Vec<(String, Stat)>,
    /// Cells visited per ray over the frames.
    pub cells_per_ray: f64,
    /// The verdict.
    pub verdict: Option<Verdict>,
    /// A sweep's table, when one ran.
    #[serde(default)]
    pub sweep: Vec<SweepRow>,
    /// The frames.
    pub frames: Vec<FrameRecord>,
}

/// Why a capture cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// Reading or writing failed.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// Not a capture.
    #[error("{}: not a profiler capture: {cause}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// Why.
        cause: serde_json::Error,
    },
    /// Another version.
    #[error("{}: capture version {found}, this profiler reads version {VERSION}", path.display())]
    Version {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: u32,
    },
}

impl Capture {
    /// The model's statistics window as a capture.
    pub fn of(model: &Model, source: &str, top_level: Option<usize>, sweep: &[SweepRow]) -> Self {
        let window = model.window();
        Capture {
            version: VERSION,
            source: source.into(),
            config: window.last().map(|f| Config::of(f)),
            stats: Series::ALL
                .iter()
                .map(|&s| (s.label().to_string(), Stat::over(&window, s)))
                .collect(),
            cells_per_ray: cells_per_ray(window.iter().copied()),
            verdict: Verdict::of(&window, top_level),
            sweep: sweep.to_vec(),
            frames: window.into_iter().cloned().collect(),
        }
    }

    /// Writes it to `path` (whole or not at all), making the folder if needed.
    pub fn save(&self, path: &Path) -> Result<(), CaptureError> {
        let io = |cause| CaptureError::Io {
            path: path.to_path_buf(),
            cause,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        hc_field::write_atomically(path, |w| {
            serde_json::to_writer_pretty(&mut *w, self).map_err(std::io::Error::other)
        })
        .map_err(io)
    }

    /// Reads a capture.
    pub fn load(path: &Path) -> Result<Capture, CaptureError> {
        let text = std::fs::read_to_string(path).map_err(|cause| CaptureError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        #[derive(Deserialize)]
        struct Head {
            version: u32,
        }
        let head: Head = serde_json::from_str(&text).map_err(|cause| CaptureError::Format {
            path: path.to_path_buf(),
            cause,
        })?;
        if head.version != VERSION {
            return Err(CaptureError::Version {
                path: path.to_path_buf(),
                found: head.version,
            });
        }
        serde_json::from_str(&text).map_err(|cause| CaptureError::Format {
            path: path.to_path_buf(),
            cause,
        })
    }

    /// The median of a series by label (0 when absent).
    pub fn median(&self, label: &str) -> f64 {
        self.stats
            .iter()
            .find(|(l, _)| l == label)
            .map_or(0.0, |(_, s)| s.median)
    }
}

/// A new file name in `dir` for a capture saved now: `capture-<unix seconds>[-n].json`.
pub fn new_path(dir: &Path) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut p = dir.join(format!("capture-{secs}.json"));
    let mut n = 1;
    while p.exists() {
        p = dir.join(format!("capture-{secs}-{n}.json"));
        n += 1;
    }
    p
}

/// The captures in `dir`, newest name last.
pub fn list(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "json"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// One series compared: A's median, B's and the change from A to B.
#[derive(Clone, Debug, PartialEq)]
pub struct Delta {
    /// The series.
    pub label: String,
    /// A's median (ms).
    pub a: f64,
    /// B's median (ms).
    pub b: f64,
}

impl Delta {
    /// B - A (ms).
    pub fn diff(&self) -> f64 {
        self.b - self.a
    }
    /// The change in percent of A (0 when A is 0).
    pub fn percent(&self) -> f64 {
        if self.a.abs() < 1e-12 {
            0.0
        } else {
            100.0 * (self.b - self.a) / self.a
        }
    }
}

/// Per-series deltas from `a` to `b`.
pub fn compare(a: &Capture, b: &Capture) -> Vec<Delta> {
    a.stats
        .iter()
        .map(|(label, s)| Delta {
            label: label.clone(),
            a: s.median,
            b: b.median(label),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::{Capture, CaptureError, compare, list, new_path};
    use crate::model::Model;
    use crate::synthetic::stream;

    fn capture(d: f64, c: f64) -> Capture {
        let mut m = Model::new();
        for f in stream(12, d, c, 1.0) {
            m.push(f);
        }
        Capture::of(&m, "test", Some(8), &[])
    }

    #[test]
    fn a_capture_saves_loads_and_compares() {
        let dir = tempfile::tempdir().unwrap();
        let a = capture(20.0, 60.0);
        let p = new_path(dir.path());
        a.save(&p).unwrap();
        let back = Capture::load(&p).unwrap();
        assert_eq!(back, a);
        assert_eq!(back.frames.len(), 10);
        assert_eq!(list(dir.path()), std::slice::from_ref(&p));
        assert_ne!(new_path(dir.path()), p);
        let b = capture(20.0, 30.0);
        let d = compare(&a, &b);
        let cast = d.iter().find(|d| d.label == "cast").unwrap();
        assert_eq!((cast.a, cast.b), (60.0, 30.0));
        assert_eq!(cast.percent(), -50.0);
    }

    #[test]
    fn bad_captures_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.json");
        std::fs::write(&p, "{\"version\": 9}").unwrap();
        let e = Capture::load(&p).unwrap_err();
        assert!(matches!(e, CaptureError::Version { found: 9, .. }), "{e}");
        std::fs::write(&p, "not json").unwrap();
        let e = Capture::load(&p).unwrap_err().to_string();
        assert!(e.contains("x.json: not a profiler capture"), "{e}");
    }
}
