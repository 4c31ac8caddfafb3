//! The viewer for real: under a virtual X display (Xvfb) on lavapipe with the validation layer
//! on, a script flies forward, turns, switches method and level, resizes, takes two
//! screenshots and quits; the first screenshot equals a headless `render` of its camera, the
//! second differs; the window is checked from outside (an X screenshot that is not blank).
//! Outside CI a machine without Xvfb skips, saying why; in CI that is a failure.
#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test on the spot

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A virtual display for one test, killed on drop. The tests of this file take turns (one X
/// server and one viewer at a time: they would compete for the two cores anyway).
struct Xvfb {
    child: Child,
    display: String,
    _turn: std::sync::MutexGuard<'static, ()>,
}

static TURN: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl Xvfb {
    fn start() -> Option<Xvfb> {
        let turn = TURN
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if Command::new("Xvfb").arg("-help").output().is_err() {
            let why = "Xvfb is not installed (tools/setup.sh installs xvfb)";
            assert!(
                std::env::var_os("CI").is_none(),
                "{why}: a skipped viewer test in CI is a failure"
            );
            println!("skipped: {why}");
            return None;
        }
        // A display number of our own: the process id keeps parallel test binaries apart.
        for n in (std::process::id() % 400 + 100)..600 {
            if Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
                || Path::new(&format!("/tmp/.X{n}-lock")).exists()
            {
                continue;
            }
            let display = format!(":{n}");
            let mut child = Command::new("Xvfb")
                .args([&display, "-screen", "0", "1024x768x24", "-nolisten", "tcp"])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(10) {
                if let Ok(Some(_)) = child.try_wait() {
                    break; // taken meanwhile by another server: try the next number
                }
                if Path::new(&format!("/tmp/.X11-unix/X{n}")).exists() {
                    return Some(Xvfb {
                        child,
                        display,
                        _turn: turn,
                    });
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            if child.try_wait().ok().flatten().is_none() {
                panic!("Xvfb {display} did not start");
            }
        }
        panic!("no free X display number");
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        // SIGTERM lets the server remove its socket and lock file (SIGKILL would leave them).
        // SAFETY: signalling our own child process.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let _ = self.child.wait();
    }
}

mod common;

use common::heightcast;

fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let mut dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    // Opaque frames are written as RGB: decode every image as RGBA.
    dec.set_transformations(png::Transformations::ALPHA);
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Distinct pixel values of an XWD dump (`xwd -root`), 24/32-bit ZPixmap.
fn xwd_colours(bytes: &[u8]) -> usize {
    let be = |i: usize| u32::from_be_bytes(bytes[4 * i..4 * i + 4].try_into().unwrap()) as usize;
    let (header, width, height) = (be(0), be(4), be(5));
    let (bits_per_pixel, bytes_per_line, ncolors) = (be(11), be(12), be(19));
    assert_eq!(bits_per_pixel, 32, "a 24-bit screen dumps 32 bits a pixel");
    let data = &bytes[header + 12 * ncolors..];
    let mut seen = std::collections::HashSet::new();
    for y in (0..height).step_by(3) {
        for x in (0..width).step_by(3) {
            let i = y * bytes_per_line + 4 * x;
            seen.insert(&data[i..i + 3]);
        }
    }
    seen.len()
}

fn wait_for(path: &Path, child: &mut Child, secs: u64) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(secs) {
        if path.exists() {
            return true;
        }
        if let Ok(Some(_)) = child.try_wait() {
            return path.exists();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

#[test]
fn a_scripted_flight_opens_flies_switches_resizes_shoots_and_quits() {
    let Some(x) = Xvfb::start() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let made = heightcast(d)
        .args([
            "gen", "--size", "257", "--kind", "fbm", "--seed", "3", "-o", "t.hcf",
        ])
        .output()
        .unwrap();
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    std::fs::write(
        d.join("fly.txt"),
        "# the acceptance's flight\n\
         0.0 screenshot first.png\n\
         0.3 key down W\n\
         1.3 key up W\n\
         1.4 look 150 20\n\
         1.5 key press 4          # raster\n\
         1.6 key press Minus      # a coarser bounding level\n\
         1.8 resize 400x300\n\
         3.0 screenshot second.png\n\
         4.5 quit\n",
    )
    .unwrap();
    let mut viewer = heightcast(d)
        .args([
            "view",
            "t.hcf",
            "--size",
            "320x240",
            "--method",
            "hybrid",
            "--script",
            "fly.txt",
            "--record",
            "rec.toml",
            "--stats-socket",
            "stats.sock",
        ])
        .env("DISPLAY", &x.display)
        .env("WINIT_X11_SCALE_FACTOR", "1")
        .env("HEIGHTCAST_VALIDATION", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A profiler attached to the socket: it gets frames, and its command changes the method;
    // a client that vanishes and one that sends garbage disturb nothing.
    let sock = d.join("stats.sock");
    let client = std::thread::spawn(move || {
        use std::io::{BufRead, Write};
        let t0 = Instant::now();
        while !sock.exists() {
            assert!(t0.elapsed() < Duration::from_secs(60), "no socket");
            std::thread::sleep(Duration::from_millis(20));
        }
        drop(std::os::unix::net::UnixStream::connect(&sock).unwrap());
        let mut junk = std::os::unix::net::UnixStream::connect(&sock).unwrap();
        junk.write_all(b"\xff\xfe banana\nlevel 999\n").unwrap();
        let mut s = std::os::unix::net::UnixStream::connect(&sock).unwrap();
        let mut r = std::io::BufReader::new(s.try_clone().unwrap());
        let (mut frames, mut answered, mut switched) = (0, String::new(), false);
        let mut line = String::new();
        while r.read_line(&mut line).unwrap_or(0) > 0 {
            if line.starts_with('{') {
                let v: serde_json::Value = serde_json::from_str(&line).unwrap();
                assert!(v["frame"].is_u64() && v["cast_ms"].is_f64(), "{line}");
                frames += 1;
                if frames == 1 {
                    s.write_all(b"method quadtree\n").unwrap();
                }
                if v["method"] == "quadtree" {
                    switched = true;
                    break;
                }
            } else if answered.is_empty() {
                answered = line.clone();
            }
            line.clear();
        }
        (frames, answered, switched)
    });
    // The window from outside, while it shows frames.
    assert!(
        wait_for(&d.join("first.png"), &mut viewer, 120),
        "no first screenshot"
    );
    std::thread::sleep(Duration::from_millis(500));
    let xwd = Command::new("xwd")
        .args(["-root", "-silent", "-display", &x.display])
        .output()
        .unwrap();
    assert!(xwd.status.success(), "xwd failed");
    let colours = xwd_colours(&xwd.stdout);
    let out = viewer.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "viewer failed:\n{stdout}\n{stderr}");
    let (frames, answered, switched) = client.join().unwrap();
    assert!(
        frames >= 1 && switched,
        "socket: {frames} frames, switched {switched}"
    );
    assert_eq!(answered, "ok: method quadtree\n");
    assert!(
        !d.join("stats.sock").exists(),
        "the socket is removed at the end"
    );
    assert!(
        !stderr.contains("validation"),
        "validation messages:\n{stderr}"
    );
    assert!(
        colours > 50,
        "the X screen looks blank: {colours} colours\n{stdout}"
    );
    assert!(stdout.contains("method raster"), "{stdout}");
    assert!(stdout.contains("bounding level"), "{stdout}");
    println!("{stdout}");

    // The first screenshot equals a headless render of its camera.
    let cam: toml::Table =
        toml::from_str(&std::fs::read_to_string(d.join("first.toml")).unwrap()).unwrap();
    let f = |k: &str| cam[k].as_float().unwrap();
    let eye: Vec<f64> = cam["eye"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    let effects: Vec<&str> = cam["effects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let render = heightcast(d)
        .args([
            "render",
            "t.hcf",
            "--pos",
            &format!("{:?},{:?},{:?}", eye[0], eye[1], eye[2]),
            "--yaw",
            &format!("{:?}", f("yaw")),
            "--pitch",
            &format!("{:?}", f("pitch")),
            "--fov",
            &format!("{:?}", f("fov")),
            "--size",
            "320x240",
            "--method",
            cam["method"].as_str().unwrap(),
            "--level",
            &cam["level"].as_integer().unwrap().to_string(),
            "--effects",
            &effects.join(","),
            "-o",
            "ref.png",
        ])
        .output()
        .unwrap();
    assert!(
        render.status.success(),
        "{}",
        String::from_utf8_lossy(&render.stderr)
    );
    let (w1, h1, a) = decode(&d.join("first.png"));
    let (wr, hr, r) = decode(&d.join("ref.png"));
    assert_eq!((w1, h1), (wr, hr));
    let off = a
        .chunks_exact(4)
        .zip(r.chunks_exact(4))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 2))
        .count();
    assert!(
        off * 1000 <= a.len() / 4,
        "first screenshot and render differ in {off} of {} pixels",
        a.len() / 4
    );
    // The second shows another view, at the new size.
    let (w2, h2, b) = decode(&d.join("second.png"));
    assert_eq!((w2, h2), (400, 300));
    assert!(
        b.chunks_exact(4)
            .collect::<std::collections::HashSet<_>>()
            .len()
            > 50
    );
    let cam2 = std::fs::read_to_string(d.join("second.toml")).unwrap();
    assert!(cam2.contains("method = \"raster\""), "{cam2}");
    // The recorded path, replayed by render, gives the frame the second screenshot shows.
    let frame_of = |t: &str| -> u64 {
        let c: toml::Table = toml::from_str(t).unwrap();
        c["frame"].as_integer().unwrap() as u64
    };
    let k2 = frame_of(&cam2);
    std::fs::create_dir(d.join("replay")).unwrap();
    let replay = heightcast(d)
        .args([
            "render",
            "t.hcf",
            "--path",
            "rec.toml",
            "--size",
            "400x300",
            "--method",
            "raster",
            "--out-dir",
            "replay",
        ])
        .output()
        .unwrap();
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let (_, _, rb) = decode(&d.join(format!("replay/frame_{k2:05}.png")));
    let off = b
        .chunks_exact(4)
        .zip(rb.chunks_exact(4))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 2))
        .count();
    assert!(
        off * 1000 <= b.len() / 4,
        "replayed frame {k2} and the second screenshot differ in {off} of {} pixels",
        b.len() / 4
    );
    assert_ne!(
        cam2.lines().nth(1),
        std::fs::read_to_string(d.join("first.toml"))
            .unwrap()
            .lines()
            .nth(1),
        "the eye moved"
    );
}

#[test]
fn bad_viewer_input_gets_one_line_and_the_viewer_runs_where_it_can() {
    let Some(x) = Xvfb::start() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // An unknown pack, and a scene naming a missing pack: one line, exit 1, no window needed.
    for (args, needle) in [
        (vec!["view", "nope.hcf"], "nope.hcf"),
        (vec!["view", "scene.toml"], "missing.hcf"),
    ] {
        std::fs::write(
            d.join("scene.toml"),
            "pack = \"missing.hcf\"\neffects = [\"normals\"]\n",
        )
        .unwrap();
        let out = heightcast(d)
            .args(&args)
            .env("DISPLAY", &x.display)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
    // A garbage script line and an unwritable screenshot folder: said, and the viewer runs on.
    let made = heightcast(d)
        .args(["gen", "--size", "65", "--kind", "fbm", "-o", "s.hcf"])
        .output()
        .unwrap();
    assert!(made.status.success());
    std::fs::write(d.join("taken.sock"), "not a socket").unwrap();
    std::fs::write(
        d.join("bad.txt"),
        "0.2 screenshot\nbanana split\n0.5 key press 3\n1.0 quit\n",
    )
    .unwrap();
    let out = heightcast(d)
        .args([
            "view",
            "s.hcf",
            "--size",
            "160x120",
            "--script",
            "bad.txt",
            "--screenshots",
            "no/such/dir",
            "--stats-socket",
            "taken.sock",
        ])
        .env("DISPLAY", &x.display)
        .env("WINIT_X11_SCALE_FACTOR", "1")
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("bad.txt:2:") && stderr.contains("line skipped"),
        "{stderr}"
    );
    assert!(stderr.contains("no/such/dir"), "{stderr}");
    assert!(stderr.contains("cannot write screenshot"), "{stderr}");
    assert!(stderr.contains("taken.sock: exists"), "{stderr}");
    assert!(
        stdout.contains("method quadtree"),
        "the line after the garbage still played: {stdout}"
    );
}

#[test]
fn the_cpu_blit_shows_frames_where_vulkan_cannot_present() {
    let Some(x) = Xvfb::start() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let made = heightcast(d)
        .args(["gen", "--size", "129", "--kind", "ridged", "-o", "b.hcf"])
        .output()
        .unwrap();
    assert!(made.status.success());
    std::fs::write(
        d.join("b.txt"),
        "0.0 screenshot shot.png\n0.2 key press 4\n3.0 quit\n",
    )
    .unwrap();
    let mut viewer = heightcast(d)
        .args([
            "view",
            "b.hcf",
            "--size",
            "200x150",
            "--cpu-blit",
            "--script",
            "b.txt",
        ])
        .env("DISPLAY", &x.display)
        .env("WINIT_X11_SCALE_FACTOR", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        wait_for(&d.join("shot.png"), &mut viewer, 120),
        "no screenshot"
    );
    std::thread::sleep(Duration::from_millis(400));
    let xwd = Command::new("xwd")
        .args(["-root", "-silent", "-display", &x.display])
        .output()
        .unwrap();
    let colours = xwd_colours(&xwd.stdout);
    let out = viewer.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Without the GPU module, `--distance auto` is the `tiles` source.
    assert!(
        stdout.contains("cpu blit") && stdout.contains("(tiles)"),
        "{stdout}"
    );
    assert!(colours > 50, "the X screen looks blank: {colours} colours");
}

#[test]
fn the_profiler_attaches_to_a_viewer_sees_its_frames_and_sweeps_its_levels() {
    let Some(x) = Xvfb::start() else { return };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::generate(d, &["--size", "129", "--kind", "fbm", "-o", "a.hcf"]);
    // The script keeps the viewer up long enough; the test stops it once the profiler is done.
    std::fs::write(d.join("a.txt"), "300.0 quit\n").unwrap();
    let mut viewer = heightcast(d)
        .args([
            "view",
            "a.hcf",
            "--size",
            "160x120",
            "--method",
            "raster",
            "--script",
            "a.txt",
            "--stats-socket",
            "a.sock",
        ])
        .env("DISPLAY", &x.display)
        .env("WINIT_X11_SCALE_FACTOR", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let sock = d.join("a.sock");
    assert!(wait_for(&sock, &mut viewer, 120), "no stats socket");
    let prof = heightcast(d)
        .args([
            "profile",
            "--attach",
            "a.sock",
            "--headless",
            "--json",
            "att.json",
            "--frames",
            "5",
            "--sweep",
            "--timeout",
            "240",
        ])
        .output()
        .unwrap();
    let _ = viewer.kill();
    let _ = viewer.wait();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&prof.stdout),
        String::from_utf8_lossy(&prof.stderr),
    );
    assert!(prof.status.success(), "{stdout}\n{stderr}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("att.json")).unwrap()).unwrap();
    assert!(
        r["source"].as_str().unwrap().starts_with("attached to"),
        "{r}"
    );
    assert_eq!(r["frames"], 5, "{r}");
    assert_eq!(r["config"]["method"], "raster", "{r}");
    assert!(
        r["bottleneck"].as_str().unwrap().ends_with("-bound")
            || r["bottleneck"].as_str().unwrap().contains("-bound ("),
        "{r}"
    );
    // The sweep switched the viewer's level through the socket: at least two levels measured.
    let rows = r["sweep"]["rows"].as_array().unwrap();
    let levels: std::collections::BTreeSet<u64> = rows
        .iter()
        .map(|row| row["level"].as_u64().unwrap())
        .collect();
    assert!(levels.len() >= 2, "{r}");
    assert!(r["sweep"]["best"]["fps"].as_f64().unwrap() > 0.0, "{r}");
    assert!(stdout.contains("best: level"), "{stdout}");
}
