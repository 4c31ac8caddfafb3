//! The terminal profiler for real: in a tmux pane on a small pack (its numbers change, a key
//! switches the method and the change appears, `q` restores the terminal and exits 0);
//! `--headless --json` names a bottleneck; a `--stats-jsonl` file replays, a malformed line
//! named; bad input gets a clear error. (Attaching to a viewer is in `viewer.rs`, beside the
//! X server it needs.) Outside CI a machine without tmux skips, saying why; in CI that is a
//! failure.
#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test on the spot

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

mod common;

use common::heightcast;

fn pack(dir: &Path) {
    common::generate(
        dir,
        &[
            "--size", "129", "--kind", "fbm", "--seed", "5", "-o", "t.hcf",
        ],
    );
}

/// A tmux session of our own, killed on drop.
struct Tmux {
    name: String,
}

impl Tmux {
    fn capture(&self) -> String {
        let out = Command::new("tmux")
            .args(["capture-pane", "-p", "-t", &self.name])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
    fn keys(&self, k: &str) {
        let ok = Command::new("tmux")
            .args(["send-keys", "-t", &self.name, k])
            .status()
            .unwrap();
        assert!(ok.success());
    }
    /// Waits for the pane to show something `f` accepts; the last capture either way.
    fn wait(&self, secs: u64, f: impl Fn(&str) -> bool) -> (bool, String) {
        let t0 = Instant::now();
        loop {
            let s = self.capture();
            if f(&s) {
                return (true, s);
            }
            if t0.elapsed() > Duration::from_secs(secs) {
                return (false, s);
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .args(["kill-session", "-t", &self.name])
            .status();
    }
}

/// The frame number the header shows (`frame N live`).
fn header_frame(screen: &str) -> Option<u64> {
    let head = screen.lines().next()?;
    let at = head.find("· frame ")? + "· frame ".len();
    head[at..].split_whitespace().next()?.parse().ok()
}

#[test]
fn the_profiler_runs_in_tmux_shows_changing_numbers_and_switches_the_method() {
    if Command::new("tmux").arg("-V").output().is_err() {
        let why = "tmux is not installed (tools/setup.sh installs it)";
        assert!(
            std::env::var_os("CI").is_none(),
            "{why}: a skipped profiler test in CI is a failure"
        );
        println!("skipped: {why}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    pack(d);
    let bin = env!("CARGO_BIN_EXE_heightcast");
    let name = format!("hc-profile-test-{}", std::process::id());
    let cmd = format!(
        "cd '{}' && '{bin}' profile t.hcf --size 160x120 --method raster --captures caps; echo \"exit=$?\" > exit.txt; sleep 30",
        d.display()
    );
    let ok = Command::new("tmux")
        .args([
            "new-session",
            "-d",
            "-s",
            &name,
            "-x",
            "120",
            "-y",
            "40",
            &cmd,
        ])
        .env_remove("TMUX")
        .status()
        .unwrap();
    assert!(ok.success(), "tmux new-session failed");
    let t = Tmux { name };
    let (ok, s) = t.wait(120, |s| header_frame(s).is_some_and(|f| f >= 3));
    assert!(ok, "no frames on the screen:\n{s}");
    assert!(
        s.contains("pipeline timeline") && s.contains("stage balance"),
        "{s}"
    );
    // The default: `--level auto` (over the pyramid's levels on the `tiles` source, over the
    // chunks on the GPU module), which the header says.
    assert!(s.contains("(auto)"), "{s}");
    assert!(s.contains("-bound"), "no verdict:\n{s}");
    let first = header_frame(&s).unwrap();
    let (ok, s) = t.wait(60, |s| header_frame(s).is_some_and(|f| f > first + 2));
    assert!(ok, "the numbers do not change (frame {first}):\n{s}");
    // m: the next method (raster -> hybrid); the header shows it once its frames arrive.
    t.keys("m");
    let (ok, s) = t.wait(60, |s| {
        s.lines()
            .next()
            .is_some_and(|h| h.contains("· hybrid ") && h.contains("(auto)"))
    });
    assert!(ok, "the method did not switch:\n{s}");
    assert!(s.contains("ok: method hybrid"), "{s}");
    // s saves a capture; ? shows the keys; q quits with the terminal restored.
    t.keys("s");
    let (ok, s) = t.wait(20, |s| s.contains("saved caps/capture-"));
    assert!(ok, "no capture saved:\n{s}");
    t.keys("?");
    let (ok, s) = t.wait(20, |s| s.contains("scrub one frame back"));
    assert!(ok, "no help:\n{s}");
    t.keys("Escape");
    // tmux reads an Escape followed within its escape-time (500 ms) by a key as Alt+key:
    // the q would be lost and the profiler never quit (seen once here, under load).
    std::thread::sleep(Duration::from_millis(700));
    t.keys("q");
    let t0 = Instant::now();
    while !d.join("exit.txt").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the profiler did not quit"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(
        std::fs::read_to_string(d.join("exit.txt")).unwrap().trim(),
        "exit=0"
    );
    let s = t.capture();
    assert!(
        (s.contains("-bound: ") || s.contains("-bound (")) && s.contains("-> "),
        "after quitting the shell shows the verdict (normal screen restored):\n{s}"
    );
    let caps: Vec<_> = std::fs::read_dir(d.join("caps")).unwrap().collect();
    assert_eq!(caps.len(), 1);
}

#[test]
fn headless_names_a_bottleneck_and_a_replay_reads_back_with_bad_lines_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    pack(d);
    let out = heightcast(d)
        .args([
            "profile",
            "t.hcf",
            "--size",
            "120x90",
            "--headless",
            "--json",
            "r.json",
            "--frames",
            "6",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("r.json")).unwrap()).unwrap();
    let b = r["bottleneck"].as_str().unwrap();
    assert!(
        [
            "cast-bound",
            "distance-bound (GPU)",
            "distance-bound (cpu source)",
            "display-bound"
        ]
        .contains(&b),
        "{r}"
    );
    assert_eq!(r["frames"], 6);
    assert!(r["verdict"]["advice"].as_str().unwrap().len() > 10, "{r}");
    assert!(stdout.contains(b), "{stdout}");
    // A stats file from render, with a broken line, replayed headless.
    let out = heightcast(d)
        .args([
            "render",
            "t.hcf",
            "--size",
            "120x90",
            "--frames",
            "8",
            "--sink",
            "null",
            "--stats-jsonl",
            "s.jsonl",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut text = std::fs::read_to_string(d.join("s.jsonl")).unwrap();
    text.insert_str(0, "{\"frame\": oops\n");
    std::fs::write(d.join("s.jsonl"), text).unwrap();
    let out = heightcast(d)
        .args([
            "profile",
            "--replay",
            "s.jsonl",
            "--headless",
            "--json",
            "p.json",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("p.json")).unwrap()).unwrap();
    assert_eq!(
        r["frames"], 6,
        "8 frames, the first two filling the pipeline: {r}"
    );
    assert!(
        stderr.contains("s.jsonl: line 1: not a stats line"),
        "{stderr}"
    );
    assert!(
        r["ended"]
            .as_str()
            .unwrap()
            .contains("end of the replay (8 frames)"),
        "{r}"
    );
}

#[test]
fn bad_input_gets_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: [(&[&str], &str); 4] = [
        (
            &[
                "profile",
                "--attach",
                "no.sock",
                "--headless",
                "--json",
                "x.json",
            ],
            "no.sock: cannot attach",
        ),
        (
            &[
                "profile",
                "--replay",
                "none.jsonl",
                "--headless",
                "--json",
                "x.json",
            ],
            "none.jsonl: No such file",
        ),
        (
            &["profile", "missing.hcf", "--headless", "--json", "x.json"],
            "missing.hcf",
        ),
        (&["profile", "missing.hcf"], "not a terminal"),
    ];
    for (args, want) in cases {
        let out = heightcast(d).args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
    }
    assert!(!d.join("x.json").exists(), "no partial report");
}
