//! `render` refuses bad scenes, options, camera paths and objects with one clear line, a
//! non-zero exit and no output left behind, and says what it noticed about good ones.
#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test on the spot

mod common;

use std::process::Command;

use common::case::{Case, Refused, good_pack};

/// Scenes, effects, levels and profiles `render` refuses, each with its one line.
const BAD_SCENES: &[Refused] = &[
    Refused {
        writes: &[(
            "fx.toml",
            "pack = \"good.hcf\"\neffects = [\"normals\", \"sparkles\"]\n",
        )],
        args: &["render", "fx.toml", "-o", "a.png"],
        says: &["unknown effect 'sparkles'"],
    },
    Refused {
        writes: &[(
            "tex.toml",
            "pack = \"good.hcf\"\neffects = [\"normals\", \"texture\"]\n",
        )],
        args: &["render", "tex.toml", "-o", "a.png"],
        says: &["good.hcf", "has no texture"],
    },
    Refused {
        writes: &[(
            "typo.toml",
            "pack = \"good.hcf\"\neffects = []\ncamera = 3\n",
        )],
        args: &["render", "typo.toml", "-o", "a.png"],
        says: &["typo.toml", "bad scene"],
    },
    Refused {
        writes: &[("gone.toml", "pack = \"nowhere.hcf\"\neffects = []\n")],
        args: &["render", "gone.toml", "-o", "a.png"],
        says: &["nowhere.hcf", "cannot open"],
    },
    Refused {
        writes: &[],
        args: &[
            "render",
            "good.hcf",
            "--effects",
            "normals,baked-shadows",
            "-o",
            "a.png",
        ],
        says: &["good.hcf", "prep --bake-shadows"],
    },
    Refused {
        writes: &[],
        args: &[
            "render", "good.hcf", "--method", "raster", "--bound", "pyramid", "--level", "40",
            "-o", "a.png",
        ],
        says: &["good.hcf", "no pyramid level 40"],
    },
    // Without --bound, --level numbers the default volume's budgets (the chunks' steps).
    Refused {
        writes: &[],
        args: &["render", "good.hcf", "--level", "40", "-o", "a.png"],
        says: &["good.hcf", "no chunk threshold step 40", "steps 1..=16"],
    },
    Refused {
        writes: &[(
            "p.toml",
            "name = 'x'\nlevel = 0\nplane_beyond_px = 1.0\ntile = 16\nmip_bias = 0.0\nmargin_scale = 0.2\n",
        )],
        args: &["render", "good.hcf", "--profile", "p.toml", "-o", "a.png"],
        says: &["margin_scale"],
    },
    Refused {
        writes: &[(
            "baked.toml",
            "name = 'b'\nlevel = 0\nplane_beyond_px = inf\ntile = 16\nmip_bias = 0.0\nmargin_scale = 1.0\nnormals = 'baked'\n",
        )],
        args: &[
            "render",
            "good.hcf",
            "--profile",
            "baked.toml",
            "-o",
            "a.png",
        ],
        says: &["good.hcf", "normals", "prep --normals"],
    },
];

/// Camera paths and pipeline options `render` refuses.
const BAD_PATHS: &[Refused] = &[
    Refused {
        writes: &[("nokeys.toml", "frames = 4\n")],
        args: &[
            "render",
            "good.hcf",
            "--path",
            "nokeys.toml",
            "--sink",
            "null",
        ],
        says: &["nokeys.toml", "bad camera path", "no [[key]]"],
    },
    Refused {
        writes: &[(
            "back.toml",
            "[[key]]\nt = 1\neye = [0.5, 0.5, 1.2]\ntarget = [0.5, 0, 0.5]\n[[key]]\nt = 0\neye = [0.5, 0.5, 1.2]\ntarget = [0.5, 0, 0.4]\n",
        )],
        args: &[
            "render",
            "good.hcf",
            "--path",
            "back.toml",
            "--sink",
            "null",
        ],
        says: &["back.toml", "times must increase"],
    },
    Refused {
        writes: &[(
            "fx.toml",
            "[[key]]\nt = 0\neye = [0.5, 0.5, 1.2]\ntarget = [0.5, 0, 0.5]\neffects = ['glow']\n",
        )],
        args: &["render", "good.hcf", "--path", "fx.toml", "--sink", "null"],
        says: &["fx.toml", "unknown effect 'glow'"],
    },
    Refused {
        writes: &[],
        args: &[
            "render",
            "good.hcf",
            "--path",
            "missing.toml",
            "--sink",
            "null",
        ],
        says: &["missing.toml", "cannot read"],
    },
    Refused {
        writes: &[],
        args: &["render", "good.hcf", "--workspaces", "2", "--sink", "null"],
        says: &["--workspaces must be at least 3"],
    },
    Refused {
        writes: &[],
        args: &[
            "render",
            "good.hcf",
            "--out-dir",
            "nowhere",
            "--frames",
            "2",
        ],
        says: &["nowhere", "not a directory"],
    },
    Refused {
        writes: &[],
        args: &[
            "render",
            "good.hcf",
            "--sink",
            "null",
            "--stats-jsonl",
            "no/dir/s.jsonl",
        ],
        says: &["no/dir/s.jsonl", "does not exist"],
    },
    Refused {
        writes: &[],
        args: &["render", "good.hcf", "-o", "no/dir/a.png"],
        says: &["no/dir/a.png", "does not exist"],
    },
];

#[test]
fn render_refuses_bad_scenes_and_options() {
    let c = Case::new();
    good_pack(&c);
    Refused::all(&c, BAD_SCENES);
    assert!(!c.path("a.png").exists(), "no image from a failed render");
    // And a good one writes the image, the distances and the statistics.
    c.ok(&[
        "render",
        "good.hcf",
        "--size",
        "40x30",
        "-o",
        "a.png",
        "--dist-out",
        "a.f32",
        "--stats-json",
        "a.json",
    ]);
    assert_eq!(
        std::fs::metadata(c.path("a.f32")).unwrap().len(),
        40 * 30 * 4
    );
    let json = std::fs::read_to_string(c.path("a.json")).unwrap();
    for key in [
        "\"method\"",
        "\"size\"",
        "\"frames\"",
        "\"threads\"",
        "\"distance_source\"",
        "\"device\"",
        "\"stages\"",
        "\"hit_pixels\"",
        "\"cells_per_ray\"",
        "\"resident_bytes\"",
    ] {
        assert!(json.contains(key), "{key} missing from {json}");
    }
}

#[test]
fn render_refuses_bad_camera_paths_and_pipeline_options() {
    let c = Case::new();
    good_pack(&c);
    Refused::all(&c, BAD_PATHS);
}

#[test]
fn render_along_a_path_writes_a_sequence_and_a_stats_stream() {
    let c = Case::new();
    good_pack(&c);
    c.write(
        "p.toml",
        b"frames = 3\n[[key]]\nt = 0\neye = [0.5, 0.6, 1.4]\ntarget = [0.5, 0, 0.5]\n[[key]]\nt = 1\neye = [0.6, 0.5, 1.2]\ntarget = [0.4, 0, 0.5]\nlevel = 2\n",
    );
    std::fs::create_dir(c.path("seq")).unwrap();
    let out = c.ok(&[
        "render",
        "good.hcf",
        "--path",
        "p.toml",
        "--out-dir",
        "seq",
        "--size",
        "32x24",
        "--method",
        "raster",
        "--stats-jsonl",
        "s.jsonl",
        "--threads",
        "2",
    ]);
    assert!(out.contains("3 frames into seq"), "{out}");
    let mut names: Vec<String> = std::fs::read_dir(c.path("seq"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    );
    let text = std::fs::read_to_string(c.path("s.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    for (k, l) in lines.iter().enumerate() {
        assert_eq!(l["frame"], k);
        assert_eq!(l["pipelined"], true);
        assert_eq!(l["size"], serde_json::json!([32, 24]));
        for key in [
            "distance_ms",
            "cast_ms",
            "display_ms",
            "interval_ms",
            "cast_idle_ms",
            "gpu_thread_idle_ms",
        ] {
            assert!(l[key].as_f64().unwrap() >= 0.0, "{key}");
        }
        assert!(["distance", "cast", "display"].contains(&l["bound"].as_str().unwrap()));
        let tiles = l["tiles"].as_array().unwrap();
        assert_eq!(tiles.len(), 4); // 32x24 in 16-pixel tiles
        let area: u64 = tiles
            .iter()
            .map(|t| t[2].as_u64().unwrap() * t[3].as_u64().unwrap())
            .sum();
        assert_eq!(area, 32 * 24);
        assert_eq!(l["workers"].as_array().unwrap().len(), 2);
    }
    // The level change of the second key reached the frames after it, and was reported.
    assert_eq!(lines[0]["level"], 1);
    assert_eq!(lines[2]["level"], 2);
    assert!(
        lines[2]["changes"]
            .as_array()
            .unwrap()
            .contains(&serde_json::json!("level"))
    );
    // No partial statistics file is left behind (the atomic writer's temporary is gone).
    let left: Vec<_> = std::fs::read_dir(c.dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-") || n.ends_with(".partial"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn output_into_a_closed_pipe_ends_quietly() {
    // `heightcast info PACK | head -1`: the reader goes away after one line.
    let c = Case::new();
    let pack = good_pack(&c);
    let mut child = Command::new(env!("CARGO_BIN_EXE_heightcast"))
        .args(["info", pack.to_str().unwrap(), "--verify"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.trim().is_empty(), "said something: {stderr}");
}

#[test]
fn coordinates_west_of_the_field_are_numbers_not_flags() {
    let c = Case::new();
    let pack = good_pack(&c);
    c.ok(&[
        "render",
        pack.to_str().unwrap(),
        "--eye",
        "-76.8,362.8,192",
        "--target",
        "30,0,30",
        "--size",
        "32x24",
        "--distance",
        "cpu",
        "-o",
        "west.png",
    ]);
    assert!(c.path("west.png").is_file());
}

/// A scene's `[[objects]]`: a bad model, a missing one, a position off the field and a bad
/// value are one line naming the scene, the entry and the file; a good scene renders its
/// object (the pixels it covers differ from the terrain alone).
#[test]
fn render_refuses_bad_objects_and_draws_good_ones() {
    let c = Case::new();
    good_pack(&c);
    let cube = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
        f 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\n\
        f 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\n";
    c.write("cube.obj", cube.as_bytes());
    c.write("bad.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 9\n");
    let scene = |name: &str, entry: &str| {
        let text = format!(
            "pack = \"good.hcf\"\neffects = [\"normals\", \"sky\"]\n\
             [camera]\neye = [160.0, 120.0, -150.0]\ntarget = [160.0, 20.0, 80.0]\nfov = 50.0\n\
             [[objects]]\n{entry}\n"
        );
        c.write(name, text.as_bytes());
    };
    scene(
        "gone.toml",
        "model = \"nowhere.obj\"\nposition = [100.0, 80.0]",
    );
    c.fails(
        &["render", "gone.toml", "-o", "a.png"],
        &["gone.toml", "object 1", "nowhere.obj"],
    );
    scene(
        "badobj.toml",
        "model = \"bad.obj\"\nposition = [100.0, 80.0]",
    );
    c.fails(
        &["render", "badobj.toml", "-o", "a.png"],
        &["badobj.toml", "object 1", "bad.obj"],
    );
    scene(
        "off.toml",
        "model = \"cube.obj\"\nposition = [5000.0, 80.0]",
    );
    c.fails(
        &["render", "off.toml", "-o", "a.png"],
        &["off.toml", "object 1"],
    );
    scene(
        "scale.toml",
        "model = \"cube.obj\"\nscale = -2.0\nposition = [100.0, 80.0]",
    );
    c.fails(
        &["render", "scale.toml", "-o", "a.png"],
        &["scale.toml", "object 1", "scale"],
    );
    assert!(!c.path("a.png").exists(), "no image from a failed render");
    // A good one: a 90 m cube in the middle of the field, seen from the south.
    scene(
        "cube.toml",
        "model = \"cube.obj\"\nscale = 90.0\nposition = [120.0, 40.0]",
    );
    c.ok(&["render", "cube.toml", "--size", "64x48", "-o", "with.png"]);
    scene(
        "none.toml",
        "model = \"cube.obj\"\nscale = 90.0\nposition = [120.0, 40.0]\nlift = -1000.0",
    );
    c.ok(&[
        "render",
        "none.toml",
        "--size",
        "64x48",
        "-o",
        "without.png",
    ]);
    let pixels = |name: &str| {
        let dec = png::Decoder::new(std::io::BufReader::new(
            std::fs::File::open(c.path(name)).unwrap(),
        ));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0u8; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        let n = info.color_type.samples();
        buf.truncate(info.buffer_size());
        buf.chunks(n).map(<[u8]>::to_vec).collect::<Vec<_>>()
    };
    let (a, b) = (pixels("with.png"), pixels("without.png"));
    assert_eq!(a.len(), 64 * 48);
    let differ = a.iter().zip(&b).filter(|(p, q)| p != q).count();
    assert!(
        differ > 200,
        "the cube changed only {differ} of {} pixels",
        64 * 48
    );
}

/// Runs heightcast expecting success; returns its stderr.
fn stderr_of(c: &Case, args: &[&str]) -> String {
    c.ok_both(args).1
}

/// A frame whose eye is below the ground is one colour: `render` says so in one line, and
/// `prep` says when a 16-bit PNG read as metres looks like decimetres (issue 17: `gen -o X.png`
/// then `prep X.png` without `--cell 10 --z-scale 0.1`).
#[test]
fn an_eye_below_the_ground_and_decimetres_read_as_metres_are_said() {
    let c = Case::new();
    good_pack(&c);
    let notices = |s: &str| {
        s.lines()
            .filter(|l| l.contains("notice: the eye is below the ground"))
            .count()
    };
    // The field spans 320 x 160 with heights above 0: at -50 the eye is under it.
    let below = stderr_of(
        &c,
        &[
            "render",
            "good.hcf",
            "--pos",
            "160,-50,80",
            "--yaw",
            "0",
            "--pitch",
            "0",
            "--size",
            "32x24",
            "--frames",
            "3",
            "-o",
            "a.png",
        ],
    );
    assert_eq!(notices(&below), 1, "{below}");
    assert!(
        below.contains("in 3 of 3 frames (0-2)") && below.contains("height -50.0"),
        "{below}"
    );
    let above = stderr_of(
        &c,
        &[
            "render",
            "good.hcf",
            "--pos",
            "160,9000,80",
            "--yaw",
            "0",
            "--pitch",
            "-60",
            "--size",
            "32x24",
            "-o",
            "a.png",
        ],
    );
    assert_eq!(notices(&above), 0, "{above}");
    // West of the field there is no ground to be under.
    let outside = stderr_of(
        &c,
        &[
            "render",
            "good.hcf",
            "--pos",
            "-500,-50,80",
            "--yaw",
            "90",
            "--pitch",
            "0",
            "--size",
            "32x24",
            "-o",
            "a.png",
        ],
    );
    assert_eq!(notices(&outside), 0, "{outside}");

    c.ok(&["gen", "--size", "65", "--kind", "fbm", "-o", "g.png"]);
    let metres = stderr_of(&c, &["prep", "g.png", "-o", "m.hcf"]);
    assert!(
        metres.contains("g.png")
            && metres.contains("beyond any real terrain")
            && metres.contains("--cell 10 --z-scale 0.1"),
        "{metres}"
    );
    let decimetres = stderr_of(
        &c,
        &[
            "prep",
            "g.png",
            "--cell",
            "10",
            "--z-scale",
            "0.1",
            "-o",
            "d.hcf",
        ],
    );
    assert!(!decimetres.contains("notice"), "{decimetres}");
}
