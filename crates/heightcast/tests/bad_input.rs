//! Every kind of bad input gets one clear line on stderr naming the file and the problem, a
//! non-zero exit code, and leaves no output (nor temporary file) behind: the files `prep`,
//! `info` and the pack reader take (`bad_render.rs` has `render`'s scenes, options, paths and
//! objects; `common/case.rs` the case and its checks).
#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test on the spot

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::case::{Case, good_pack};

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
