//! Helpers the binary's test files share (each file is its own crate: not every one uses all).
#![allow(dead_code)]

pub mod case;

use std::path::Path;
use std::process::Command;

/// The `heightcast` binary, run in `dir`.
pub fn heightcast(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_heightcast"));
    c.current_dir(dir);
    c
}

/// `heightcast gen ARGS` in `dir`, which must succeed.
pub fn generate(dir: &Path, args: &[&str]) {
    let made = heightcast(dir).arg("gen").args(args).output().unwrap();
    assert!(
        made.status.success(),
        "gen {args:?}: {}",
        String::from_utf8_lossy(&made.stderr)
    );
}
