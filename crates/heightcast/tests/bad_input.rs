//! Every kind of bad input gets one clear line on stderr naming the file and the problem, a
//! non-zero exit code, and leaves no output (nor temporary file) behind.
#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test on the spot

use std::path::{Path, PathBuf};
use std::process::Command;

struct Case {
    dir: tempfile::TempDir,
}

impl Case {
    fn new() -> Self {
        Case {
            dir: tempfile::tempdir().unwrap(),
        }
    }
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }
    fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(self.dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
    /// Runs heightcast, expects failure with one stderr line containing every `needle`, and
    /// checks the directory holds exactly the files it held before.
    fn fails(&self, args: &[&str], needles: &[&str]) {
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
    fn ok(&self, args: &[&str]) -> String {
        self.ok_both(args).0
    }
    /// Runs heightcast, expects success; its stdout and stderr.
    fn ok_both(&self, args: &[&str]) -> (String, String) {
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

fn good_pack(c: &Case) -> PathBuf {
    c.ok(&[
        "gen", "--size", "33x17", "--kind", "cliffs", "-o", "good.hcf",
    ]);
    c.path("good.hcf")
}

/// [`good_pack`]'s terrain with two conservative TINs (`tin[1]`, `tin[2]`).
fn tin_pack(c: &Case) -> PathBuf {
    c.ok(&[
        "gen", "--size", "33x17", "--kind", "cliffs", "-o", "tin.png",
    ]);
    c.ok(&[
        "prep",
        "tin.png",
        "--z-scale",
        "0.1",
        "--tin",
        "60,12",
        "-q",
        "-o",
        "tin.hcf",
    ]);
    c.path("tin.hcf")
}

fn png_u16(path: &Path, w: u32, h: u32) {
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(file, w, h);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Sixteen);
    enc.write_header()
        .unwrap()
        .write_image_data(&vec![7u8; (w * h * 2) as usize])
        .unwrap();
}

#[test]
fn truncated_files() {
    let c = Case::new();
    let pack = std::fs::read(good_pack(&c)).unwrap();
    c.write("cut.hcf", &pack[..pack.len() - 5000]);
    c.fails(&["info", "cut.hcf"], &["cut.hcf", "truncated"]);
    c.write("stub.hcf", &pack[..100]);
    c.fails(&["info", "stub.hcf"], &["stub.hcf", "truncated"]);

    png_u16(&c.path("full.png"), 64, 64);
    let png = std::fs::read(c.path("full.png")).unwrap();
    c.write("cut.png", &png[..png.len() / 2]);
    c.fails(&["prep", "cut.png", "-o", "out.hcf"], &["cut.png"]);

    c.write("short.raw", &[0u8; 100]);
    c.fails(
        &["prep", "short.raw", "--raw", "10x10:u16", "-o", "out.hcf"],
        &["short.raw", "truncated", "200"],
    );
}

#[test]
fn wrong_magic_and_unsupported_version() {
    let c = Case::new();
    let mut pack = std::fs::read(good_pack(&c)).unwrap();
    let mut bad = pack.clone();
    bad[0..4].copy_from_slice(b"JUNK");
    c.write("magic.hcf", &bad);
    c.fails(&["info", "magic.hcf"], &["magic.hcf", "wrong magic"]);
    pack[8..12].copy_from_slice(&99u32.to_le_bytes());
    c.write("v99.hcf", &pack);
    c.fails(
        &["info", "v99.hcf"],
        &["v99.hcf", "version 99 is not supported"],
    );
    c.write("notpng.png", b"this is not a png at all, just text");
    c.fails(&["prep", "notpng.png", "-o", "out.hcf"], &["notpng.png"]);
}

/// The section table of a pack: `(kind code, level, offset, length)` an entry.
fn sections(pack: &[u8]) -> Vec<(u16, u16, usize, usize)> {
    let u = |o: usize, n: usize| {
        let mut v = 0u64;
        for (i, b) in pack[o..o + n].iter().enumerate() {
            v |= u64::from(*b) << (8 * i);
        }
        v
    };
    (0..u(20, 4) as usize)
        .map(|i| {
            let e = 512 + 64 * i;
            (
                u(e, 2) as u16,
                u(e + 2, 2) as u16,
                u(e + 24, 8) as usize,
                u(e + 32, 8) as usize,
            )
        })
        .collect()
}

/// A damaged bound could hide real hits: every pyramid and cell-mipmap level and every TIN
/// with one bit changed (at a random place) is refused by `render` and by `info`, naming the
/// section;
/// damage in the heights only changes the picture, so it renders and `info --verify` finds it.
#[test]
fn damaged_bounds_are_refused_and_damaged_heights_render() {
    let c = Case::new();
    let good = std::fs::read(tin_pack(&c)).unwrap();
    let seed = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(7, |d| d.as_nanos() as u64);
    println!("seed {seed}");
    let table = sections(&good);
    assert_eq!(table.iter().filter(|s| s.0 == 7).count(), 2, "{table:?}");
    let mut bounds = 0;
    for (i, &(kind, level, offset, length)) in table.iter().enumerate() {
        let mut bad = good.clone();
        // A place and a bit of the section, mixed from the seed and the section's index.
        let h = (seed ^ (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
            .wrapping_mul(0xBF58_476D_1CE4_E5B9);
        let at = offset + ((h >> 24) % length as u64) as usize;
        bad[at] ^= 1 << (h >> 61);
        c.write("damaged.hcf", &bad);
        let render = ["render", "damaged.hcf", "--size", "32x24", "-o", "a.png"];
        match kind {
            2 | 3 | 7 => {
                bounds += 1;
                let name = match kind {
                    2 => "pyramid",
                    3 => "cell-mipmap",
                    _ => "tin",
                };
                let label = format!("{name}[{level}]");
                c.fails(
                    &render,
                    &["damaged.hcf", &label, "corrupt", "heightcast prep"],
                );
                c.fails(
                    &["info", "damaged.hcf"],
                    &["damaged.hcf", &label, "corrupt"],
                );
            }
            1 => {
                c.ok(&render);
                std::fs::remove_file(c.path("a.png")).unwrap();
                c.fails(
                    &["info", "damaged.hcf", "--verify"],
                    &["damaged.hcf", "heights[0]", "corrupt"],
                );
            }
            _ => {}
        }
        std::fs::remove_file(c.path("damaged.hcf")).unwrap();
    }
    // 33x17: pyramid and mipmap levels down to one cell, and the TINs.
    assert!(bounds >= 10, "{table:?}");
    c.write("good2.hcf", &good);
    let info = c.ok(&["info", "good2.hcf", "--verify"]);
    assert!(info.contains("match their checksums"), "{info}");
}

#[test]
fn zero_and_overflowing_dimensions() {
    let c = Case::new();
    c.write("x.raw", &[0u8; 64]);
    c.fails(
        &["prep", "x.raw", "--raw", "0x16:u16", "-o", "out.hcf"],
        &["x.raw", "zero"],
    );
    c.fails(
        &[
            "prep",
            "x.raw",
            "--raw",
            "2000000000x2000000000:f32",
            "-o",
            "out.hcf",
        ],
        &["x.raw", "overflow"],
    );
    c.write(
        "zero.asc",
        b"ncols 0\nnrows 5\nxllcorner 0\nyllcorner 0\ncellsize 1\n",
    );
    c.fails(
        &["prep", "zero.asc", "-o", "out.hcf"],
        &["zero.asc", "zero"],
    );
    c.write(
        "huge.asc",
        b"ncols 3000000000\nnrows 3000000000\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n",
    );
    c.fails(
        &["prep", "huge.asc", "-o", "out.hcf"],
        &["huge.asc", "dimensions"],
    );
    // A pack header claiming an absurd field.
    let mut pack = std::fs::read(good_pack(&c)).unwrap();
    pack[24..28].copy_from_slice(&u32::MAX.to_le_bytes());
    pack[28..32].copy_from_slice(&u32::MAX.to_le_bytes());
    pack[16..20].fill(0);
    let crc = crc(&pack);
    pack[16..20].copy_from_slice(&crc.to_le_bytes());
    c.write("huge.hcf", &pack);
    c.fails(&["info", "huge.hcf"], &["huge.hcf", "dimensions"]);
}

/// crc32 of the header with its checksum field zeroed (the pack's header rule).
fn crc(pack: &[u8]) -> u32 {
    let len = u32::from_le_bytes([pack[12], pack[13], pack[14], pack[15]]) as usize;
    let mut h = pack[..len].to_vec();
    h[16..20].fill(0);
    crc32(&h)
}

/// A TIN whose checksums are right but whose triangles are not a tiling of the field (an
/// index past the vertices; a triangle turned over; a triangle dropped, as a writer with a
/// bug would) is refused before anything indexes it, naming the section and the problem; a
/// TIN the pack lacks is named; the good pack's TINs give the pyramid's picture.
#[test]
fn a_tin_that_does_not_tile_the_field_is_refused() {
    let c = Case::new();
    let good = std::fs::read(tin_pack(&c)).unwrap();
    good_pack(&c);
    let table = sections(&good);
    let &(_, level, offset, length) = table.iter().find(|s| s.0 == 7).unwrap();
    let entry = 512 + 64 * table.iter().position(|s| s.0 == 7).unwrap();
    let u32_at = |b: &[u8], o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    let vertices = u32_at(&good, entry + 8) as usize;
    let triangles = u32_at(&good, entry + 12) as usize;
    assert_eq!(length, 12 * (vertices + triangles));
    let first_index = offset + 12 * vertices;
    // Rewrites the section's data by `edit`, its entry's counts by `counts`, and the
    // checksums after them, as a writer would have.
    let write = |name: &str, edit: &dyn Fn(&mut Vec<u8>)| {
        let mut bad = good.clone();
        edit(&mut bad);
        let len = u32_at(&bad, entry + 32) as usize;
        let sum = crc32(&bad[offset..offset + len]);
        bad[entry + 40..entry + 44].copy_from_slice(&sum.to_le_bytes());
        let head = crc(&bad);
        bad[16..20].copy_from_slice(&head.to_le_bytes());
        c.write(name, &bad);
    };
    let label = format!("tin[{level}]");
    write("past.hcf", &|b| {
        b[first_index..first_index + 4].copy_from_slice(&(vertices as u32 + 5).to_le_bytes());
    });
    let render = |name: &'static str| ["render", name, "--size", "32x24", "-o", "a.png"];
    c.fails(&render("past.hcf"), &["past.hcf", &label, "indexes past"]);
    write("turned.hcf", &|b| {
        let t = first_index;
        let (i1, i2) = (b[t + 4..t + 8].to_vec(), b[t + 8..t + 12].to_vec());
        b[t + 4..t + 8].copy_from_slice(&i2);
        b[t + 8..t + 12].copy_from_slice(&i1);
    });
    c.fails(&render("turned.hcf"), &["turned.hcf", &label, "winding"]);
    write("dropped.hcf", &|b| {
        let n = (triangles - 1) as u32;
        b[entry + 12..entry + 16].copy_from_slice(&n.to_le_bytes());
        let len = (12 * (vertices + triangles - 1)) as u64;
        b[entry + 32..entry + 40].copy_from_slice(&len.to_le_bytes());
    });
    c.fails(&render("dropped.hcf"), &["dropped.hcf", &label, "cover"]);
    assert!(!c.path("a.png").exists(), "a refused pack wrote an image");
    // The good pack renders the same picture from either TIN as from the pyramid: the bound
    // only moves where rays start (on whichever source this machine has, and on the cpu one).
    let shot = |name: &str, extra: &[&str]| {
        let mut args = vec!["render", "tin.hcf", "--size", "48x32", "-o", name];
        args.extend_from_slice(extra);
        c.ok(&args);
        std::fs::read(c.path(name)).unwrap()
    };
    let pyramid = shot("p.png", &[]);
    for extra in [
        &["--bound", "tin"][..],
        &["--bound", "tin", "--level", "2"],
        &["--bound", "tin", "--level", "1", "--distance", "cpu"],
    ] {
        assert!(
            shot("t.png", extra) == pyramid,
            "{extra:?}: another picture"
        );
    }
    c.fails(
        &[
            "render", "tin.hcf", "--bound", "tin", "--level", "3", "-o", "x.png",
        ],
        &["tin.hcf", "no TIN 3", "has 2", "prep --tin"],
    );
    c.fails(
        &["render", "good.hcf", "--bound", "tin", "-o", "x.png"],
        &["good.hcf", "no TIN", "has 0", "prep --tin"],
    );
    let info = c.ok(&["info", "tin.hcf"]);
    assert!(
        info.contains("tin[1]    59 triangles") && info.contains("tin[2]    12 triangles"),
        "{info}"
    );
}

/// Plain bitwise crc32 (IEEE), independent of the implementation under test.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn colour_png_where_heights_were_expected() {
    let c = Case::new();
    let file = std::fs::File::create(c.path("rgb.png")).unwrap();
    let mut enc = png::Encoder::new(file, 8, 8);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()
        .unwrap()
        .write_image_data(&[50u8; 8 * 8 * 3])
        .unwrap();
    c.fails(
        &["prep", "rgb.png", "-o", "out.hcf"],
        &["rgb.png", "RGB colour", "greyscale"],
    );
}

#[test]
fn nan_and_inf_in_float_data() {
    let c = Case::new();
    let mut v = [1.0f32; 16];
    v[5] = f32::NAN;
    c.write(
        "nan.f32",
        &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>(),
    );
    c.fails(
        &["prep", "nan.f32", "--raw", "4x4:f32", "-o", "out.hcf"],
        &["nan.f32", "NaN", "col 1, row 1"],
    );
    v[5] = 1.0;
    v[9] = f32::INFINITY;
    c.write(
        "inf.f32",
        &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>(),
    );
    c.fails(
        &["prep", "inf.f32", "--raw", "4x4:f32", "-o", "out.hcf"],
        &["inf.f32", "infinite"],
    );
    // Declared as voids, NaN is filled.
    v[9] = f32::NAN;
    c.write(
        "nan2.f32",
        &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>(),
    );
    let out = c.ok(&[
        "prep",
        "nan2.f32",
        "--raw",
        "4x4:f32",
        "--nan-is-nodata",
        "-o",
        "ok.hcf",
    ]);
    assert!(out.contains("1 samples found, 1 filled"), "{out}");
}

#[test]
fn asc_with_a_short_row() {
    let c = Case::new();
    c.write(
        "short.asc",
        b"ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 5\n1 2 3\n4 5\n7 8 9\n",
    );
    c.fails(
        &["prep", "short.asc", "-o", "out.hcf"],
        &["short.asc", "line 7 (row 1) has 2 values, ncols says 3"],
    );
    c.write(
        "few.asc",
        b"ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 5\n1 2 3\n",
    );
    c.fails(
        &["prep", "few.asc", "-o", "out.hcf"],
        &["few.asc", "truncated"],
    );
    c.write(
        "word.asc",
        b"ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 5\n1 x\n",
    );
    c.fails(
        &["prep", "word.asc", "-o", "out.hcf"],
        &["word.asc", "'x' is not a number"],
    );
}

#[test]
fn hgt_of_the_wrong_size() {
    let c = Case::new();
    c.write("N10E010.hgt", &vec![0u8; 1201 * 1200 * 2]);
    c.fails(
        &["prep", "N10E010.hgt", "-o", "out.hcf"],
        &["N10E010.hgt", "not an SRTM tile"],
    );
}

#[test]
fn texture_that_does_not_decode_or_does_not_fit() {
    let c = Case::new();
    png_u16(&c.path("dem.png"), 16, 16);
    c.write("tex.png", b"\x89PNG\r\n\x1a\nbut then garbage");
    c.fails(
        &["prep", "dem.png", "--texture", "tex.png", "-o", "out.hcf"],
        &["tex.png", "cannot decode"],
    );
    let file = std::fs::File::create(c.path("wide.png")).unwrap();
    let mut enc = png::Encoder::new(file, 64, 16);
    enc.set_color(png::ColorType::Rgb);
    enc.write_header()
        .unwrap()
        .write_image_data(&[9u8; 64 * 16 * 3])
        .unwrap();
    c.fails(
        &["prep", "dem.png", "--texture", "wide.png", "-o", "out.hcf"],
        &["wide.png", "aspect"],
    );
}

#[test]
fn output_in_a_missing_directory() {
    let c = Case::new();
    png_u16(&c.path("dem.png"), 16, 16);
    c.fails(
        &["prep", "dem.png", "-o", "no/such/dir/out.hcf"],
        &["no/such/dir/out.hcf", "does not exist"],
    );
    c.fails(
        &["gen", "--size", "8", "-o", "missing/t.png"],
        &["missing/t.png", "does not exist"],
    );
}

#[test]
fn a_failed_prep_leaves_an_existing_pack_alone() {
    let c = Case::new();
    let good = std::fs::read(good_pack(&c)).unwrap();
    c.write("rgb.png", &[0u8; 10]);
    c.fails(&["prep", "rgb.png", "-o", "good.hcf"], &["rgb.png"]);
    assert_eq!(std::fs::read(c.path("good.hcf")).unwrap(), good);
}

#[test]
fn prep_and_info_report_what_they_did() {
    let c = Case::new();
    png_u16(&c.path("dem.png"), 40, 30);
    let file = std::fs::File::create(c.path("tex.png")).unwrap();
    let mut enc = png::Encoder::new(file, 78, 58);
    enc.set_color(png::ColorType::Rgb);
    enc.write_header()
        .unwrap()
        .write_image_data(&[9u8; 78 * 58 * 3])
        .unwrap();
    let out = c.ok(&[
        "prep",
        "dem.png",
        "--texture",
        "tex.png",
        "--cell",
        "2",
        "-o",
        "p.hcf",
    ]);
    assert!(
        out.contains("16-bit greyscale PNG, 40 x 30") && out.contains("texture  kept at 78 x 58"),
        "{out}"
    );
    let info = c.ok(&["info", "p.hcf", "--verify"]);
    for needle in [
        "40 x 30 samples",
        "texture[0]",
        "pyramid[1]",
        "cell-mipmap[1]",
        "checksums match",
    ] {
        assert!(info.contains(needle), "'{needle}' not in {info}");
    }
}

#[test]
fn prep_refuses_bad_budgets_tile_lists_and_mosaics() {
    let c = Case::new();
    png_u16(&c.path("dem.png"), 40, 30);
    // An argument error (clap's, with its usage hint).
    let out = Command::new(env!("CARGO_BIN_EXE_heightcast"))
        .args(["prep", "dem.png", "--memory", "lots", "-o", "p.hcf"])
        .current_dir(c.dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad size 'lots'"));
    c.write("tiles.txt", b"dem.png 0 0\nmissing.png 40 0\n");
    c.fails(
        &["prep", "--list", "tiles.txt", "-o", "p.hcf"],
        &["missing.png", "cannot open"],
    );
    c.write("bad.txt", b"dem.png 0\n");
    c.fails(
        &["prep", "--list", "bad.txt", "-o", "p.hcf"],
        &["bad.txt", "line 1", "path col row"],
    );
    // PNG tiles record no place: two of them without a list cannot be placed.
    png_u16(&c.path("dem2.png"), 40, 30);
    c.fails(
        &["prep", "dem.png", "dem2.png", "-o", "p.hcf"],
        &["dem.png", "records no place"],
    );
    // Placed by a list they make one field; the in-memory twin writes the same pack.
    c.write(
        "ok.txt",
        b"# two PNG tiles side by side\ndem.png 0 0\ndem2.png 40 0\n",
    );
    let out = c.ok(&[
        "prep", "--list", "ok.txt", "--memory", "64MiB", "-o", "m.hcf",
    ]);
    assert!(
        out.contains("and 1 more tiles") && out.contains("80 x 30"),
        "{out}"
    );
    assert!(out.contains("budget 64.0 MiB"), "{out}");
    c.ok(&["prep", "--list", "ok.txt", "--in-memory", "-o", "n.hcf"]);
    assert!(std::fs::read(c.path("m.hcf")).unwrap() == std::fs::read(c.path("n.hcf")).unwrap());
}

#[test]
fn render_refuses_bad_scenes_and_options() {
    let c = Case::new();
    good_pack(&c);
    c.write(
        "fx.toml",
        b"pack = \"good.hcf\"\neffects = [\"normals\", \"sparkles\"]\n",
    );
    c.fails(
        &["render", "fx.toml", "-o", "a.png"],
        &["unknown effect 'sparkles'"],
    );
    c.write(
        "tex.toml",
        b"pack = \"good.hcf\"\neffects = [\"normals\", \"texture\"]\n",
    );
    c.fails(
        &["render", "tex.toml", "-o", "a.png"],
        &["good.hcf", "has no texture"],
    );
    c.write(
        "typo.toml",
        b"pack = \"good.hcf\"\neffects = []\ncamera = 3\n",
    );
    c.fails(
        &["render", "typo.toml", "-o", "a.png"],
        &["typo.toml", "bad scene"],
    );
    c.write("gone.toml", b"pack = \"nowhere.hcf\"\neffects = []\n");
    c.fails(
        &["render", "gone.toml", "-o", "a.png"],
        &["nowhere.hcf", "cannot open"],
    );
    c.fails(
        &[
            "render",
            "good.hcf",
            "--effects",
            "normals,baked-shadows",
            "-o",
            "a.png",
        ],
        &["good.hcf", "prep --bake-shadows"],
    );
    c.fails(
        &[
            "render", "good.hcf", "--method", "raster", "--bound", "pyramid", "--level", "40",
            "-o", "a.png",
        ],
        &["good.hcf", "no pyramid level 40"],
    );
    // Without --bound, --level numbers the default volume's budgets (the chunks' steps).
    c.fails(
        &["render", "good.hcf", "--level", "40", "-o", "a.png"],
        &["good.hcf", "no chunk threshold step 40", "steps 1..=16"],
    );
    c.write("p.toml", b"name = 'x'\nlevel = 0\nplane_beyond_px = 1.0\ntile = 16\nmip_bias = 0.0\nmargin_scale = 0.2\n");
    c.fails(
        &["render", "good.hcf", "--profile", "p.toml", "-o", "a.png"],
        &["margin_scale"],
    );
    c.write("baked.toml", b"name = 'b'\nlevel = 0\nplane_beyond_px = inf\ntile = 16\nmip_bias = 0.0\nmargin_scale = 1.0\nnormals = 'baked'\n");
    c.fails(
        &[
            "render",
            "good.hcf",
            "--profile",
            "baked.toml",
            "-o",
            "a.png",
        ],
        &["good.hcf", "normals", "prep --normals"],
    );
    assert!(!c.path("a.png").exists(), "no image from a failed render");
    c.fails(
        &["render", "good.hcf", "-o", "no/dir/a.png"],
        &["no/dir/a.png", "does not exist"],
    );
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
    c.write("nokeys.toml", b"frames = 4\n");
    c.fails(
        &[
            "render",
            "good.hcf",
            "--path",
            "nokeys.toml",
            "--sink",
            "null",
        ],
        &["nokeys.toml", "bad camera path", "no [[key]]"],
    );
    c.write(
        "back.toml",
        b"[[key]]\nt = 1\neye = [0.5, 0.5, 1.2]\ntarget = [0.5, 0, 0.5]\n[[key]]\nt = 0\neye = [0.5, 0.5, 1.2]\ntarget = [0.5, 0, 0.4]\n",
    );
    c.fails(
        &[
            "render",
            "good.hcf",
            "--path",
            "back.toml",
            "--sink",
            "null",
        ],
        &["back.toml", "times must increase"],
    );
    c.write(
        "fx.toml",
        b"[[key]]\nt = 0\neye = [0.5, 0.5, 1.2]\ntarget = [0.5, 0, 0.5]\neffects = ['glow']\n",
    );
    c.fails(
        &["render", "good.hcf", "--path", "fx.toml", "--sink", "null"],
        &["fx.toml", "unknown effect 'glow'"],
    );
    c.fails(
        &[
            "render",
            "good.hcf",
            "--path",
            "missing.toml",
            "--sink",
            "null",
        ],
        &["missing.toml", "cannot read"],
    );
    c.fails(
        &["render", "good.hcf", "--workspaces", "2", "--sink", "null"],
        &["--workspaces must be at least 3"],
    );
    c.fails(
        &[
            "render",
            "good.hcf",
            "--out-dir",
            "nowhere",
            "--frames",
            "2",
        ],
        &["nowhere", "not a directory"],
    );
    c.fails(
        &[
            "render",
            "good.hcf",
            "--sink",
            "null",
            "--stats-jsonl",
            "no/dir/s.jsonl",
        ],
        &["no/dir/s.jsonl", "does not exist"],
    );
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
