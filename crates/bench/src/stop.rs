//! What a run keeps when it is stopped (issue 17). Every section's files are written as soon
//! as the section ends ([`Ledger::finished`]), each atomically; a SIGINT, SIGTERM or SIGHUP
//! (Ctrl-C, `timeout`, a closed terminal) is taken by a thread that waits for a write in
//! progress, says on stderr which sections were finished and which not, removes the run's
//! scratch files (and its packs, unless `--keep-packs`), and exits with 128 + the signal.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::ValueEnum;
use serde::Serialize;

/// A section of the run, in the order they run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum Section {
    /// Preprocessing (writes the packs every other section renders: it runs whenever one does).
    Prep,
    /// Methods (paper Figure 12) and issue 6's targets.
    Methods,
    /// The GPU module (paper Tables 2 and 3) and the depth-precision table.
    Gpu,
    /// Accuracy against time.
    Accuracy,
    /// Resident memory.
    Memory,
    /// Scenes with objects.
    Scenes,
    /// Bounding volumes at equal triangle budgets: a pyramid level against a TIN (issue 15).
    Bounds,
    /// `--level auto` against fixed budgets, the default against the best exact method.
    Auto,
    /// Whole frames by distance source (issue 30).
    Frames,
    /// Every generated terrain from its mapped pack, cold and warm, with and without prefetch.
    Scale,
}

impl Section {
    pub(crate) const ALL: [Section; 10] = [
        Section::Prep,
        Section::Methods,
        Section::Gpu,
        Section::Accuracy,
        Section::Memory,
        Section::Scenes,
        Section::Bounds,
        Section::Auto,
        Section::Frames,
        Section::Scale,
    ];

    pub(crate) fn name(self) -> &'static str {
        match self {
            Section::Prep => "prep",
            Section::Methods => "methods",
            Section::Gpu => "gpu",
            Section::Accuracy => "accuracy",
            Section::Memory => "memory",
            Section::Scenes => "scenes",
            Section::Bounds => "bounds",
            Section::Auto => "auto",
            Section::Frames => "frames",
            Section::Scale => "scale",
        }
    }
}

/// Which sections a run has finished, and which it has still to run.
#[derive(Clone, Debug, Serialize)]
pub(crate) struct Sections {
    /// Written, in the order they finished.
    pub finished: Vec<Section>,
    /// Selected but not (yet) finished.
    pub pending: Vec<Section>,
    /// Not selected (`--sections`).
    pub not_selected: Vec<Section>,
}

impl Sections {
    /// Sections by name, comma-separated ("none" for none).
    pub(crate) fn names(v: &[Section]) -> String {
        if v.is_empty() {
            "none".into()
        } else {
            v.iter().map(|s| s.name()).collect::<Vec<_>>().join(", ")
        }
    }
}

/// The run's scratch files under `DIR/packs`: what a finished or a stopped run removes.
#[derive(Clone, Debug)]
pub(crate) struct Scratch {
    pub dir: PathBuf,
    /// File stems of the run's terrains (`fbm_1024`, ...).
    pub stems: Vec<String>,
    pub keep_packs: bool,
}

impl Scratch {
    /// Removes the raw samples of generated terrains, the accuracy section's extra packs,
    /// temporary files of writes cut short, and the packs themselves unless they are kept;
    /// then the directory when nothing else is left in it. Files that are not the run's stay.
    pub(crate) fn clean(&self) {
        let tmp_tail = format!(".tmp-{}", std::process::id());
        for stem in &self.stems {
            let mut names = vec![
                format!("{stem}.u16"),
                format!("{stem}.normals.hcf"),
                format!("{stem}.textured.hcf"),
            ];
            if !self.keep_packs {
                names.push(format!("{stem}.hcf"));
            }
            for n in names {
                let _ = std::fs::remove_file(self.dir.join(n));
            }
        }
        if let Ok(entries) = std::fs::read_dir(&self.dir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with('.') && name.ends_with(&tmp_tail) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        let _ = std::fs::remove_dir(&self.dir);
    }
}

struct State {
    sections: Sections,
    out: PathBuf,
    scratch: Scratch,
    t0: Instant,
}

/// The run's sections as they finish, shared with the signal thread.
pub(crate) struct Ledger {
    state: Arc<Mutex<State>>,
}

fn lock(m: &Mutex<State>) -> MutexGuard<'_, State> {
    // A write that panicked leaves nothing half-done (every writer is atomic).
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Ledger {
    /// Starts the ledger of a run of `selected` sections writing into `out`, and the thread
    /// that takes the stopping signals.
    pub(crate) fn start(
        selected: &[Section],
        out: &Path,
        scratch: Scratch,
        t0: Instant,
    ) -> Result<Self> {
        let state = Arc::new(Mutex::new(State {
            sections: Sections {
                finished: Vec::new(),
                pending: selected.to_vec(),
                not_selected: Section::ALL
                    .into_iter()
                    .filter(|s| !selected.contains(s))
                    .collect(),
            },
            out: out.to_path_buf(),
            scratch,
            t0,
        }));
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])
            .context("bench: cannot take the stopping signals")?;
        let shared = Arc::clone(&state);
        std::thread::Builder::new()
            .name("bench-stop".into())
            .spawn(move || {
                if let Some(sig) = signals.forever().next() {
                    // Waits for a section's write in progress to complete.
                    let s = lock(&shared);
                    let name = match sig {
                        SIGINT => "SIGINT",
                        SIGTERM => "SIGTERM",
                        _ => "SIGHUP",
                    };
                    let mut err = std::io::stderr();
                    if std::io::IsTerminal::is_terminal(&err) {
                        let _ = writeln!(err);
                    }
                    // A closed terminal (SIGHUP) cannot be written to: never panic for it.
                    let _ = writeln!(
                        err,
                        "heightcast bench: stopped by {name} after {:.0} s; {} holds the finished sections ({}); not finished: {}",
                        s.t0.elapsed().as_secs_f64(),
                        s.out.display(),
                        Sections::names(&s.sections.finished),
                        Sections::names(&s.sections.pending)
                    );
                    s.scratch.clean();
                    std::process::exit(128 + sig);
                }
            })
            .context("bench: cannot start the signal thread")?;
        Ok(Ledger { state })
    }

    /// The sections so far.
    pub(crate) fn sections(&self) -> Sections {
        lock(&self.state).sections.clone()
    }

    /// Marks `section` finished and runs `write` (given the sections as they now stand), with
    /// the signal thread held off until it returns: a stop never cuts a section's files.
    pub(crate) fn finished(
        &self,
        section: Section,
        write: impl FnOnce(&Sections) -> Result<()>,
    ) -> Result<()> {
        let mut s = lock(&self.state);
        s.sections.pending.retain(|&x| x != section);
        s.sections.finished.push(section);
        write(&s.sections)
    }
}

impl Drop for Ledger {
    /// The run is over, finished or failed: its scratch files go (its packs too, unless kept).
    fn drop(&mut self) {
        lock(&self.state).scratch.clean();
    }
}
