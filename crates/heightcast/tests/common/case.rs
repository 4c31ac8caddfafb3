//! The bad-input tests' case: a temporary directory, the binary run in it, and the checks
//! every refusal must meet (one line, non-zero exit, no file left behind).
#![allow(dead_code, clippy::unwrap_used)]

use std::path::PathBuf;
use std::process::Command;

/// A temporary directory the binary runs in.
pub struct Case {
    pub dir: tempfile::TempDir,
}

impl Case {
    pub fn new() -> Self {
        Case {
            dir: tempfile::tempdir().unwrap(),
        }
    }
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    pub fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }
    pub fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(self.dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
    /// Runs heightcast, expects failure with one stderr line containing every `needle`, and
    /// checks the directory holds exactly the files it held before.
    pub fn fails(&self, args: &[&str], needles: &[&str]) {
        let before = self.files();
        let out = Command::new(env!("CARGO_BIN_EXE_heightcast"))
            .args(args)
            .current_dir(self.dir.path())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded: {stderr}");
        assert_eq!(
            stderr.trim_end().lines().count(),
            1,
            "{args:?}: not one line:\n{stderr}"
        );
        for n in needles {
            assert!(stderr.contains(n), "{args:?}: '{n}' not in: {stderr}");
        }
        assert_eq!(self.files(), before, "{args:?} left files behind");
    }
    pub fn ok(&self, args: &[&str]) -> String {
        self.ok_both(args).0
    }
    /// Runs heightcast, expects success; its stdout and stderr.
    pub fn ok_both(&self, args: &[&str]) -> (String, String) {
        let out = Command::new(env!("CARGO_BIN_EXE_heightcast"))
            .args(args)
            .current_dir(self.dir.path())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{args:?}: {stderr}");
        (String::from_utf8_lossy(&out.stdout).into_owned(), stderr)
    }
}

/// A small generated pack, `good.hcf`, in `c`.
pub fn good_pack(c: &Case) -> PathBuf {
    c.ok(&[
        "gen", "--size", "33x17", "--kind", "cliffs", "-o", "good.hcf",
    ]);
    c.path("good.hcf")
}

/// One refused command: the files it needs written first (name, contents), its arguments,
/// and the words its one error line must hold.
pub struct Refused {
    pub writes: &'static [(&'static str, &'static str)],
    pub args: &'static [&'static str],
    pub says: &'static [&'static str],
}

impl Refused {
    /// Runs every case in `c` (which holds `good.hcf`), in order.
    pub fn all(c: &Case, cases: &[Refused]) {
        for r in cases {
            for (name, text) in r.writes {
                c.write(name, text.as_bytes());
            }
            c.fails(r.args, r.says);
        }
    }
}
