//! Import -> pack -> open gives the same heights: bit for bit, and exactly the source's
//! integers for integer sources. One case per format and sample type.
#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test on the spot

use std::path::Path;

use hc_dem::{ImportOptions, RawSpec, import_heights};
use hc_field::{HeightField, Pack, SampleKind};
use hc_tests::{TiffSamples, write_asc, write_hgt, write_png, write_tiff};

/// Imports `path`, writes a pack, reopens it, checks the pack's heights equal the import's
/// bit for bit and returns the imported field.
fn round_trip(path: &Path, opts: &ImportOptions) -> HeightField {
    let (field, _report) = import_heights(path, opts).unwrap();
    let out = path.with_extension("hcf");
    hc_prep::build_and_write(
        &field,
        None,
        &hc_prep::Bake::default(),
        "test".into(),
        &out,
        false,
    )
    .unwrap();
    let pack = Pack::open(&out).unwrap();
    pack.verify().unwrap();
    let f2 = pack.field();
    assert_eq!(
        (f2.width(), f2.depth(), f2.cell()),
        (field.width(), field.depth(), field.cell())
    );
    assert_eq!(f2.grid().kind(), field.grid().kind());
    for r in 0..field.depth() {
        for c in 0..field.width() {
            assert_eq!(
                f2.grid().get(c, r).to_bits(),
                field.grid().get(c, r).to_bits(),
                "({c}, {r})"
            );
        }
    }
    let rebuilt = hc_prep::build_max_pyramid(&field, &indicatif::ProgressBar::hidden());
    assert_eq!(pack.pyramid().len(), rebuilt.len());
    for (a, b) in pack.pyramid().levels().iter().zip(rebuilt.levels()) {
        assert_eq!(a.to_row_major_f32(), b.to_row_major_f32());
    }
    field
}

fn assert_heights(field: &HeightField, expected: impl Fn(u32, u32) -> f32) {
    for r in 0..field.depth() {
        for c in 0..field.width() {
            assert_eq!(field.grid().get(c, r), expected(c, r), "({c}, {r})");
        }
    }
}

fn int_pattern(c: u32, r: u32) -> u32 {
    (c * 7919 + r * 104_729) % 65536
}

#[test]
fn png16_and_png8_are_exact() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (37u32, 23u32);
    let v16: Vec<u16> = (0..w * h)
        .map(|i| int_pattern(i % w, i / w) as u16)
        .collect();
    let p = dir.path().join("h16.png");
    write_png(&p, w, h, &v16, true);
    let f = round_trip(&p, &ImportOptions::default());
    assert_eq!(f.grid().kind(), SampleKind::U16);
    assert_heights(&f, |c, r| int_pattern(c, r) as f32);

    let v8: Vec<u16> = v16.iter().map(|&v| v % 256).collect();
    let p = dir.path().join("h8.png");
    write_png(&p, w, h, &v8, false);
    let f = round_trip(&p, &ImportOptions::default());
    assert_heights(&f, |c, r| (int_pattern(c, r) % 256) as f32);
}

#[test]
fn tiff_of_every_sample_type() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (19u32, 11u32);
    let n = (w * h) as usize;
    let pat = |i: usize| int_pattern(i as u32 % w, i as u32 / w);

    let u8s: Vec<u8> = (0..n).map(|i| pat(i) as u8).collect();
    let p = dir.path().join("u8.tif");
    write_tiff(&p, w, h, TiffSamples::U8(&u8s), None);
    assert_heights(&round_trip(&p, &ImportOptions::default()), |c, r| {
        f32::from(u8s[(r * w + c) as usize])
    });

    let u16s: Vec<u16> = (0..n).map(|i| pat(i) as u16).collect();
    let p = dir.path().join("u16.tif");
    write_tiff(&p, w, h, TiffSamples::U16(&u16s), None);
    assert_heights(&round_trip(&p, &ImportOptions::default()), |c, r| {
        f32::from(u16s[(r * w + c) as usize])
    });

    let i16s: Vec<i16> = (0..n).map(|i| (pat(i) as i32 - 32768) as i16).collect();
    let p = dir.path().join("i16.tif");
    write_tiff(&p, w, h, TiffSamples::I16(&i16s), None);
    let f = round_trip(&p, &ImportOptions::default());
    assert_eq!(f.grid().kind(), SampleKind::U16);
    assert_heights(&f, |c, r| f32::from(i16s[(r * w + c) as usize]));

    let f32s: Vec<f32> = (0..n).map(|i| pat(i) as f32 * 0.37 - 1234.5).collect();
    let p = dir.path().join("f32.tif");
    write_tiff(&p, w, h, TiffSamples::F32(&f32s), None);
    let f = round_trip(&p, &ImportOptions::default());
    assert_eq!(f.grid().kind(), SampleKind::F32);
    assert_heights(&f, |c, r| f32s[(r * w + c) as usize]);
}

#[test]
fn tiff_nodata_tag_is_filled_or_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (9u32, 7u32);
    let mut v: Vec<i16> = (0..w * h).map(|i| (i % 50) as i16 + 100).collect();
    v[20] = -9999;
    v[21] = -9999;
    let p = dir.path().join("nd.tif");
    write_tiff(&p, w, h, TiffSamples::I16(&v), Some("-9999"));
    let (f, rep) = import_heights(&p, &ImportOptions::default()).unwrap();
    assert_eq!((rep.nodata_found, rep.nodata_filled), (2, 2));
    let filled = f.grid().get(20 % w, 20 / w);
    assert!((100.0..150.0).contains(&filled), "{filled}");
    let reject = ImportOptions {
        nodata: hc_dem::NoDataPolicy::Reject,
        ..Default::default()
    };
    let err = import_heights(&p, &reject).unwrap_err().to_string();
    assert!(err.contains("nd.tif") && err.contains("2 no-data"), "{err}");
}

#[test]
fn hgt_is_exact_with_a_given_cell_and_square_without() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("N37W120.hgt");
    let val = |c: usize, r: usize| ((c * 31 + r * 17) % 4000) as i16 - 200;
    write_hgt(&p, 1201, |c, r| {
        if (c, r) == (600, 600) {
            -32768
        } else {
            val(c, r)
        }
    });
    let opts = ImportOptions {
        cell: Some(90.0),
        ..Default::default()
    };
    let f = round_trip(&p, &opts);
    assert_eq!(f.grid().kind(), SampleKind::U16);
    assert_heights(&f, |c, r| {
        if (c, r) == (600, 600) {
            f.grid().get(600, 600)
        } else {
            f32::from(val(c as usize, r as usize))
        }
    });

    // Without --cell: 3 arc-seconds at latitude 37.5 are ~73.6 m east-west by ~92.5 m
    // north-south, so rows are resampled for square cells.
    let (f, rep) = import_heights(&p, &ImportOptions::default()).unwrap();
    assert_eq!(rep.nodata_filled, 1);
    assert!(rep.resampled.is_some());
    assert_eq!(f.width(), 1201);
    assert!((1500..1520).contains(&f.depth()), "{}", f.depth());
    assert!((f.cell() - 73.6).abs() < 0.5, "{}", f.cell());
}

#[test]
fn asc_floats_are_exact() {
    let dir = tempfile::tempdir().unwrap();
    let rows: Vec<Vec<f32>> = (0..5)
        .map(|r| (0..6).map(|c| (r * 6 + c) as f32 * 1.25 + 0.01).collect())
        .collect();
    let p = dir.path().join("g.asc");
    write_asc(
        &p,
        "ncols 6\nnrows 5\nxllcorner 500000\nyllcorner 4000000\ncellsize 30\nNODATA_value -9999\n",
        &rows,
    );
    let f = round_trip(&p, &ImportOptions::default());
    assert_eq!(f.cell(), 30.0);
    assert_heights(&f, |c, r| rows[r as usize][c as usize]);
}

#[test]
fn raw_of_every_type_with_a_header() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (13u32, 9u32);
    let n = (w * h) as usize;
    let header = [0xAB_u8; 16];
    type Case = (&'static str, Vec<u8>, Box<dyn Fn(usize) -> f32>);
    let cases: [Case; 3] = [
        (
            "u16",
            (0..n)
                .flat_map(|i| (i as u16 * 300).to_le_bytes())
                .collect(),
            Box::new(|i| (i as u16 * 300) as f32),
        ),
        (
            "i16",
            (0..n)
                .flat_map(|i| (i as i16 * 250 - 9000).to_le_bytes())
                .collect(),
            Box::new(|i| (i as i16 * 250 - 9000) as f32),
        ),
        (
            "f32",
            (0..n)
                .flat_map(|i| (i as f32 * 0.1 - 3.0).to_le_bytes())
                .collect(),
            Box::new(|i| i as f32 * 0.1 - 3.0),
        ),
    ];
    for (ty, body, expected) in cases {
        let p = dir.path().join(format!("h.{ty}.raw"));
        std::fs::write(&p, [header.as_slice(), &body].concat()).unwrap();
        let spec: RawSpec = format!("{w}x{h}:{ty}:16").parse().unwrap();
        let f = round_trip(
            &p,
            &ImportOptions {
                raw: Some(spec),
                ..Default::default()
            },
        );
        assert_heights(&f, |c, r| expected((r * w + c) as usize));
    }
}

#[test]
fn generated_terrains_round_trip_through_png() {
    let dir = tempfile::tempdir().unwrap();
    for kind in hc_gen::Kind::ALL {
        let t = hc_gen::generate(kind, 65, 40, 9);
        let p = dir.path().join(format!("{}.png", kind.name()));
        hc_gen::write_png16(&p, t.width, t.depth, &t.decimetres).unwrap();
        let opts = ImportOptions {
            z_scale: hc_gen::Z_SCALE,
            cell: Some(hc_gen::CELL_METRES),
            ..Default::default()
        };
        let f = round_trip(&p, &opts);
        let lo = t.decimetres.iter().copied().min().unwrap();
        for r in 0..40 {
            for c in 0..65 {
                assert_eq!(
                    f.grid().get_u16(c, r),
                    Some(t.decimetres[(r * 65 + c) as usize] - lo)
                );
            }
        }
    }
}

#[test]
fn textures_round_trip_with_their_mips() {
    let dir = tempfile::tempdir().unwrap();
    let (fw, fd) = (65u32, 33u32);
    let dem = dir.path().join("dem.png");
    write_png(&dem, fw, fd, &vec![100u16; (fw * fd) as usize], true);
    // A JPEG of the field's aspect (2:1), odd-sized to exercise clamped mips.
    let (tw, th) = (129u32, 65u32);
    let img = image::RgbImage::from_fn(tw, th, |x, y| {
        image::Rgb([(x * 2) as u8, (y * 3) as u8, 128])
    });
    let tex = dir.path().join("tex.jpg");
    img.save(&tex).unwrap();
    let out = dir.path().join("t.hcf");
    let opts = hc_prep::PrepOptions {
        texture: Some(tex.clone()),
        ..Default::default()
    };
    let report = hc_prep::prepare(&dem, &out, &opts).unwrap();
    assert_eq!(report.texture.as_ref().unwrap().action, "kept at 129 x 65");
    let pack = Pack::open(&out).unwrap();
    pack.verify().unwrap();
    let t = pack.texture().unwrap();
    let dims: Vec<_> = t.levels().iter().map(|l| (l.width(), l.height())).collect();
    assert_eq!(
        dims,
        vec![
            (129, 65),
            (65, 33),
            (33, 17),
            (17, 9),
            (9, 5),
            (5, 3),
            (3, 2),
            (2, 1),
            (1, 1)
        ]
    );
    // Level 0 is the decoded image, texel for texel.
    let decoded = image::open(&tex).unwrap().into_rgba8();
    assert_eq!(t.levels()[0].as_bytes(), decoded.as_raw().as_slice());

    // A side over the limit drops whole mip levels, and says so.
    let opts = hc_prep::PrepOptions {
        texture: Some(tex),
        max_texture_side: Some(65),
        ..Default::default()
    };
    let report = hc_prep::prepare(&dem, &out, &opts).unwrap();
    assert_eq!(report.texture.unwrap().stored_size, (65, 33));
    assert_eq!(
        Pack::open(&out).unwrap().texture().unwrap().levels()[0].width(),
        65
    );
}

#[test]
fn baked_shadows_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let t = hc_gen::generate(hc_gen::Kind::Ridged, 70, 50, 3);
    let p = dir.path().join("r.png");
    hc_gen::write_png16(&p, t.width, t.depth, &t.decimetres).unwrap();
    let out = dir.path().join("r.hcf");
    let sun = hc_field::Sun {
        azimuth_deg: 135.0,
        elevation_deg: 20.0,
    };
    let opts = hc_prep::PrepOptions {
        bake_shadows: Some(sun),
        ..Default::default()
    };
    hc_prep::prepare(&p, &out, &opts).unwrap();
    let pack = Pack::open(&out).unwrap();
    pack.verify().unwrap();
    let m = pack.shadows().unwrap();
    assert_eq!(m.sun(), sun);
    let again = hc_prep::bake_shadows(pack.field(), sun);
    assert_eq!(m.as_bytes(), again.as_bytes());
    assert!(m.as_bytes().contains(&0) && m.as_bytes().contains(&255));
}
