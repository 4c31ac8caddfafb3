//! `heightcast bench --quick` runs end to end (on lavapipe in CI): its numbers are not
//! asserted — performance is judged in benchmarks, never in tests — but every output file must
//! exist and parse, every table must have its rows, and the report must embed every plot.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;
use std::process::Command;

fn repo() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// A quick bench of one small generated size and the real DEMs, of `sections` only.
fn small_bench(sections: &str) -> Command {
    let mut c = common::heightcast(repo());
    c.args(["bench", "--quick", "--sizes", "65", "--sections", sections]);
    c
}

/// Rows of a CSV file, each with as many fields as the header (quoted fields allowed).
fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let split = |line: &str| -> Vec<String> {
        let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            match (c, quoted) {
                ('"', true) if chars.peek() == Some(&'"') => {
                    cur.push('"');
                    chars.next();
                }
                ('"', _) => quoted = !quoted,
                (',', false) => out.push(std::mem::take(&mut cur)),
                (c, _) => cur.push(c),
            }
        }
        out.push(cur);
        out
    };
    let mut lines = text.lines();
    let head = split(lines.next().unwrap_or_default());
    let rows: Vec<Vec<String>> = lines.map(split).collect();
    for r in &rows {
        assert_eq!(r.len(), head.len(), "{}: ragged row", path.display());
    }
    rows
}

#[test]
fn quick_bench_writes_every_output() {
    let out = tempfile::tempdir().unwrap();
    let t = std::time::Instant::now();
    let run = common::heightcast(repo())
        .args(["bench", "--quick", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "bench failed:\n{stdout}\n{stderr}");
    println!(
        "{stdout}\n(bench --quick took {:.0} s)",
        t.elapsed().as_secs_f64()
    );

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("results.json")).unwrap())
            .unwrap();
    for key in [
        "machine", "config", "prep", "methods", "gpu", "accuracy", "memory", "scenes", "bounds",
        "auto", "frames", "scale", "targets",
    ] {
        assert!(json.get(key).is_some(), "results.json lacks {key}");
    }
    assert!(
        json["machine"]["cpu"]
            .as_str()
            .is_some_and(|s| !s.is_empty())
    );
    assert_eq!(
        json["sections"]["finished"],
        serde_json::json!([
            "prep", "methods", "gpu", "accuracy", "memory", "scenes", "bounds", "auto", "frames",
            "scale"
        ])
    );
    assert_eq!(json["sections"]["pending"], serde_json::json!([]));
    assert!(
        json["notices"].as_array().unwrap().is_empty(),
        "{}",
        json["notices"]
    );
    let in_ci = std::env::var_os("CI").is_some();
    if in_ci {
        // CI has lavapipe: the GPU section must be there.
        assert_ne!(json["machine"]["vulkan_device"], "none");
    }
    // 2 generated sizes + 2 real DEMs, 6 methods each.
    let terrains = 4;
    assert_eq!(csv_rows(&out.path().join("prep.csv")).len(), terrains);
    assert_eq!(
        csv_rows(&out.path().join("methods.csv")).len(),
        terrains * 6
    );
    assert_eq!(csv_rows(&out.path().join("memory.csv")).len(), terrains);
    assert!(csv_rows(&out.path().join("memory_fit.csv")).len() >= 5);
    assert!(csv_rows(&out.path().join("accuracy.csv")).len() >= 15);
    assert_eq!(csv_rows(&out.path().join("accuracy_texture.csv")).len(), 7);
    assert_eq!(csv_rows(&out.path().join("targets.csv")).len(), 4);
    // The terrain alone, then the quick run's one herd in 5 variants, every one seeing cows.
    let scenes = csv_rows(&out.path().join("scenes.csv"));
    assert_eq!(scenes.len(), 6);
    let rows = json["scenes"]["rows"].as_array().unwrap();
    assert!(
        rows[1..]
            .iter()
            .all(|r| r["object_pixels"].as_u64().unwrap() > 0
                && r["nodes_per_ray"].as_f64().unwrap() > 0.0),
        "a scene variant saw no object: {rows:?}"
    );
    // Each level against the TIN and the chunks of its budget: three rows each, the chunks'
    // mean triangles within a factor of 4 of the level's (their steps about double them).
    let bounds = json["bounds"]["rows"].as_array().unwrap();
    assert_eq!(csv_rows(&out.path().join("bounds.csv")).len(), bounds.len());
    assert!(
        bounds.len() >= 6 && bounds.len().is_multiple_of(3),
        "{bounds:?}"
    );
    for set in bounds.chunks(3) {
        let kinds: Vec<_> = set.iter().map(|r| r["kind"].as_str()).collect();
        assert_eq!(kinds, [Some("pyramid"), Some("tin"), Some("chunks")]);
        assert!(
            set.iter()
                .all(|r| r["budget_level"] == set[0]["budget_level"])
        );
        let (level, chunks) = (
            set[0]["triangles"].as_f64().unwrap(),
            set[2]["triangles"].as_f64().unwrap(),
        );
        assert!(
            chunks > level / 4.0 && chunks < level * 4.0,
            "chunks of {chunks} triangles for a level of {level}: {set:?}"
        );
        for r in set {
            assert!(
                r["cells_per_ray"].as_f64().unwrap() > 0.0 && r["fps"].as_f64().unwrap() > 0.0,
                "{r}"
            );
        }
    }
    // Auto against every fixed budget, the default against the best exact method, on both
    // paths: every configuration ran, the auto runs say where their frames went.
    let rows = json["auto"]["rows"].as_array().unwrap();
    assert_eq!(csv_rows(&out.path().join("auto.csv")).len(), rows.len());
    for path in ["flyover", "low"] {
        let on: Vec<_> = rows.iter().filter(|r| r["path"] == path).collect();
        assert!(on.len() >= 8, "{path}: {on:?}");
        assert!(
            on.iter().all(|r| r["fps"].as_f64().unwrap() > 0.0),
            "{on:?}"
        );
        for role in ["fixed", "exact", "auto", "default"] {
            assert!(
                on.iter().any(|r| r["role"] == role),
                "{path}: no {role} row"
            );
        }
        assert!(
            on.iter()
                .filter(|r| r["role"] == "auto" || r["role"] == "default")
                .all(|r| r["auto"].as_str().is_some_and(|a| a.starts_with("auto: "))),
            "{on:?}"
        );
    }
    let verdicts = json["auto"]["verdicts"].as_array().unwrap();
    assert_eq!(verdicts.len(), 2, "{verdicts:?}");
    assert!(
        verdicts
            .iter()
            .all(|v| v["auto_ratio"].as_f64().unwrap() > 0.0)
    );
    let report = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(report.contains("## `--level auto` and the default configuration"));
    assert!(report.contains("## Whole frames by distance source"));
    // Whole frames: 2 generated sizes, each with the default, tiles, (vulkan,) quadtree and
    // oracle; the default and tiles rows on the tiles source where no real device runs.
    let frames = json["frames"]["rows"].as_array().unwrap();
    let configs = if json["machine"]["vulkan_device"] != "none" {
        5
    } else {
        4
    };
    assert_eq!(frames.len(), 2 * configs, "{frames:?}");
    for r in frames {
        assert!(r["fps"].as_f64().unwrap() > 0.0, "{r}");
        if r["config"] == "tiles" {
            assert!(r["sources"].as_str().unwrap().contains("tiles"), "{r}");
            assert!(r["tile_starts_ms"].as_f64().unwrap() > 0.0, "{r}");
        }
    }
    assert_eq!(csv_rows(&out.path().join("frames.csv")).len(), 2 * configs);
    // Each generated terrain cold and warm, without and with the prefetch, on `--distance
    // auto`; the pack resident by the last frame, the prefetch asking for pages on the cold
    // runs whose frames had a distance buffer (the tiles source makes its starts where they
    // are read: nothing to ask for ahead).
    let scale = json["scale"].as_array().unwrap();
    assert_eq!(csv_rows(&out.path().join("scale.csv")).len(), scale.len());
    assert_eq!(scale.len(), 2 * 4, "{scale:?}");
    for r in scale {
        assert!(r["fps"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r["resident_last"].as_u64().unwrap() > 0, "{r}");
        let sources = r["sources"].as_str().unwrap();
        assert!(!sources.is_empty(), "{r}");
        if r["prefetch"] == true && r["cache"] == "cold" && !sources.contains("tiles") {
            assert!(r["prefetch_pages"].as_u64().unwrap() > 0, "{r}");
        }
    }
    assert!(report.contains("## Fields from the mapped pack, cold and warm"));
    let gpu = json["machine"]["vulkan_device"] != "none";
    if gpu {
        assert!(csv_rows(&out.path().join("gpu_levels.csv")).len() >= 3);
        let precision = csv_rows(&out.path().join("gpu_precision.csv"));
        assert_eq!(precision.len(), 9);
    }
    let report = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(report.contains("## Scenes with objects"));
    assert!(report.contains("## Bounding volumes at equal triangle budgets"));
    let mut plots = vec![
        "methods_cast.png",
        "methods_pipelined.png",
        "accuracy_pareto.png",
        "accuracy_texture.png",
        "memory.png",
        "prep.png",
    ];
    if gpu {
        plots.push("gpu_levels.png");
    }
    for p in plots {
        assert!(
            report.contains(&format!("({p})")),
            "report.md does not embed {p}"
        );
        let file = std::fs::File::open(out.path().join(p)).unwrap();
        let mut dec = png::Decoder::new(std::io::BufReader::new(file))
            .read_info()
            .unwrap();
        let mut buf = vec![0; dec.output_buffer_size().unwrap()];
        let info = dec.next_frame(&mut buf).unwrap();
        assert!(info.width >= 400 && info.height >= 300, "{p}");
        // Something was drawn: not a blank page.
        assert!(
            buf.iter().filter(|&&b| b < 128).count() > 1000,
            "{p} is blank"
        );
    }
    // The packs the run wrote are gone (no --keep-packs).
    assert!(!out.path().join("packs").exists());
}

/// A bench stopped by a signal keeps what it finished: it is stopped (SIGTERM, as `timeout`
/// sends) as soon as it starts the accuracy section, after prep and methods; every file of
/// those two is there and parses, the files of an earlier run's other sections are gone,
/// stderr names what is missing, and no scratch or temporary file is left.
#[test]
fn a_stopped_bench_keeps_its_finished_sections() {
    use std::io::BufRead;
    let out = tempfile::tempdir().unwrap();
    // An earlier run's outputs, which this run must not leave to pass for its own.
    std::fs::write(out.path().join("accuracy.csv"), "stale\n").unwrap();
    std::fs::write(out.path().join("scenes.csv"), "stale\n").unwrap();
    let mut child = small_bench("methods,accuracy")
        .arg("--out")
        .arg(out.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    let mut line = String::new();
    loop {
        line.clear();
        if stderr.read_line(&mut line).unwrap() == 0 {
            panic!("bench ended before its accuracy section:\n{seen}");
        }
        seen += &line;
        // Not a terminal: a line a step, printed as the step starts.
        if line.contains("accuracy: ") {
            // SAFETY: kill(2) on our own child's pid; no memory is involved.
            assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
            break;
        }
    }
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(128 + 15), "{seen}{rest}");
    let last = rest.lines().last().unwrap_or_default();
    assert!(
        last.contains("stopped by SIGTERM")
            && last.contains("finished sections (prep, methods)")
            && last.contains("not finished: accuracy"),
        "{rest}"
    );

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("results.json")).unwrap())
            .unwrap();
    assert_eq!(
        json["sections"]["finished"],
        serde_json::json!(["prep", "methods"])
    );
    assert_eq!(json["sections"]["pending"], serde_json::json!(["accuracy"]));
    assert_eq!(
        json["sections"]["not_selected"],
        serde_json::json!([
            "gpu", "memory", "scenes", "bounds", "auto", "frames", "scale"
        ])
    );
    assert!(json["accuracy"].is_null() && json["gpu"].is_null());
    // 1 generated size + 2 real DEMs, 6 methods each.
    assert_eq!(csv_rows(&out.path().join("prep.csv")).len(), 3);
    assert_eq!(csv_rows(&out.path().join("methods.csv")).len(), 18);
    assert_eq!(json["methods"].as_array().unwrap().len(), 18);
    assert_eq!(csv_rows(&out.path().join("targets.csv")).len(), 4);
    let report = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(report.contains("**Incomplete:** accuracy had not finished"));
    assert!(report.contains("Not run: `scenes` was not selected"));
    let mut files: Vec<String> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "methods.csv",
            "methods_cast.png",
            "methods_pipelined.png",
            "prep.csv",
            "prep.png",
            "report.md",
            "results.json",
            "targets.csv"
        ],
        "stale, scratch or temporary files left"
    );
}

/// A path whose eye runs below the ground gets one notice a terrain, on stderr and in the
/// results and the report (issue 17: such frames are one colour and time nothing useful).
#[test]
fn a_bench_path_below_the_ground_is_said() {
    let out = tempfile::tempdir().unwrap();
    let path = out.path().join("under.toml");
    // Below the lowest point of every terrain, looking north.
    std::fs::write(
        &path,
        "units = \"extent\"\nframes = 3\nfov = 45\n[[key]]\nt = 0\neye = [0.5, -0.01, 0.4]\ntarget = [0.5, -0.01, 0.9]\n[[key]]\nt = 1\neye = [0.5, -0.01, 0.6]\ntarget = [0.5, -0.01, 0.9]\n",
    )
    .unwrap();
    let run = small_bench("methods")
        .arg("--path")
        .arg(&path)
        .arg("--out")
        .arg(out.path().join("b"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let said: Vec<&str> = stderr
        .lines()
        .filter(|l| {
            l.starts_with("heightcast: notice: ") && l.contains("the eye is below the ground")
        })
        .collect();
    // fbm 65, Puget Sound and Half Dome, once each however many runs flew the path.
    assert_eq!(said.len(), 3, "{stderr}");
    assert!(
        said[0].contains("fbm_65.hcf: the eye is below the ground in 3 of 3 frames (0-2)"),
        "{stderr}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("b/results.json")).unwrap())
            .unwrap();
    assert_eq!(json["notices"].as_array().unwrap().len(), 3);
    let report = std::fs::read_to_string(out.path().join("b/report.md")).unwrap();
    assert_eq!(report.matches("- Notice: ").count(), 3);
}
