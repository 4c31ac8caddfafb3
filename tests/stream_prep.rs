//! The streamed `prep` (`heightcast prep`, memory bounded by a budget) against the in-memory
//! one: byte-identical packs on every fixture small enough for both, over sizes, band sizes,
//! budgets, tile shifts, sample kinds and formats, with and without voids; and what the band
//! fill does where it cannot be exact (voids deeper than its halo).
#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test on the spot

use std::path::{Path, PathBuf};

use hc_dem::{ImportOptions, RawSpec};
use hc_field::Pack;
use hc_prep::{PrepOptions, prepare, prepare_streamed};
use hc_tests::{TiffSamples, write_asc, write_png, write_tiff_strips};
use proptest::prelude::*;

/// The formats and sample kinds a fixture is written as.
#[derive(Clone, Copy, Debug)]
enum Format {
    Png16,
    RawU16,
    RawI16,
    /// Whole numbers in f32 (stored as u16).
    RawF32Integral,
    /// Fractions (stored as f32).
    RawF32,
    /// u16 near the top of the range with pits: the pyramid's lift overflows 16 bits.
    RawU16Top,
    /// f32 with NaN voids (`--nan-is-nodata`).
    RawF32NanVoids,
    /// An ASCII grid with NODATA voids.
    AscVoids,
    /// An ASCII grid in degrees (resampled to square cells), with voids.
    AscGeographic,
    /// A TIFF of i16 with a GDAL no-data value, several strips.
    TiffI16Voids,
    /// A TIFF of f32, several strips.
    TiffF32,
}

const FORMATS: [Format; 11] = [
    Format::Png16,
    Format::RawU16,
    Format::RawI16,
    Format::RawF32Integral,
    Format::RawF32,
    Format::RawU16Top,
    Format::RawF32NanVoids,
    Format::AscVoids,
    Format::AscGeographic,
    Format::TiffI16Voids,
    Format::TiffF32,
];

/// A small deterministic generator.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Voids: blobs of radius up to 2 around random centres (every void within 2 samples of data,
/// so a band fill with a halo of at least 16 rows is exact).
fn voids(w: u32, d: u32, rng: &mut Rng, density: f64) -> Vec<bool> {
    let mut m = vec![false; (w * d) as usize];
    let n = ((f64::from(w * d) * density) as usize).max(1);
    for _ in 0..n {
        let (c, r) = (
            (rng.next() % u64::from(w)) as i64,
            (rng.next() % u64::from(d)) as i64,
        );
        let rad = (rng.next() % 3) as i64;
        for dr in -rad..=rad {
            for dc in -rad..=rad {
                let (x, z) = (c + dc, r + dr);
                if x >= 0 && z >= 0 && x < i64::from(w) && z < i64::from(d) {
                    m[(z as u32 * w + x as u32) as usize] = true;
                }
            }
        }
    }
    // Keep one valid sample at least.
    m[0] = false;
    m
}

/// Writes a `w x d` fixture; returns its path and the import options it needs.
fn write_fixture(dir: &Path, f: Format, w: u32, d: u32, seed: u64) -> (PathBuf, ImportOptions) {
    let mut rng = Rng(seed | 1);
    let mut opts = ImportOptions::default();
    // A rough terrain: ridges plus noise.
    let base: Vec<f64> = (0..w * d)
        .map(|i| {
            let (c, r) = (f64::from(i % w), f64::from(i / w));
            400.0 + 120.0 * (c * 0.21).sin() * (r * 0.13).cos() + 30.0 * rng.unit()
        })
        .collect();
    let raw = |name: &str, bytes: Vec<u8>, ty: &str| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        let spec: RawSpec = format!("{w}x{d}:{ty}").parse().unwrap();
        (p, spec)
    };
    match f {
        Format::Png16 => {
            let q: Vec<u16> = base.iter().map(|&h| (h * 10.0) as u16).collect();
            let p = dir.join("f.png");
            write_png(&p, w, d, &q, true);
            opts.cell = Some(10.0);
            opts.z_scale = 0.1;
            (p, opts)
        }
        Format::RawU16 | Format::RawU16Top => {
            let top = matches!(f, Format::RawU16Top);
            let q: Vec<u16> = base
                .iter()
                .map(|&h| {
                    if top {
                        // Near 65535, with deep pits making twists to lift.
                        if rng.next().is_multiple_of(7) {
                            0
                        } else {
                            65535 - (h as u16 % 40)
                        }
                    } else {
                        (h * 3.0) as u16
                    }
                })
                .collect();
            let (p, spec) = raw(
                "f.r16",
                q.iter().flat_map(|v| v.to_le_bytes()).collect(),
                "u16",
            );
            opts.raw = Some(spec);
            (p, opts)
        }
        Format::RawI16 => {
            let q: Vec<i16> = base.iter().map(|&h| (h - 500.0) as i16).collect();
            let (p, spec) = raw(
                "f.i16",
                q.iter().flat_map(|v| v.to_le_bytes()).collect(),
                "i16",
            );
            opts.raw = Some(spec);
            (p, opts)
        }
        Format::RawF32Integral | Format::RawF32 | Format::RawF32NanVoids => {
            let mask = voids(w, d, &mut rng, 0.02);
            let v: Vec<f32> = base
                .iter()
                .zip(&mask)
                .map(|(&h, &m)| match f {
                    Format::RawF32Integral => h.round() as f32,
                    Format::RawF32NanVoids if m => f32::NAN,
                    // Whole numbers around the voids: the fill's means decide the storage.
                    Format::RawF32NanVoids => h.round() as f32,
                    _ => h as f32,
                })
                .collect();
            let (p, spec) = raw(
                "f.f32",
                v.iter().flat_map(|v| v.to_le_bytes()).collect(),
                "f32",
            );
            opts.raw = Some(spec);
            opts.nan_is_nodata = true;
            (p, opts)
        }
        Format::AscVoids | Format::AscGeographic => {
            let mask = voids(w, d, &mut rng, 0.03);
            let rows: Vec<Vec<f32>> = (0..d)
                .map(|r| {
                    (0..w)
                        .map(|c| {
                            let i = (r * w + c) as usize;
                            if mask[i] {
                                -9999.0
                            } else {
                                (base[i] * 4.0).round() as f32 / 4.0
                            }
                        })
                        .collect()
                })
                .collect();
            let header = if matches!(f, Format::AscGeographic) {
                format!(
                    "ncols {w}\nnrows {d}\nxllcorner 7.5\nyllcorner 46.0\ndx 0.000833333\ndy 0.000277778\nNODATA_value -9999\n"
                )
            } else {
                format!(
                    "ncols {w}\nnrows {d}\nxllcorner 0\nyllcorner 0\ncellsize 25\nNODATA_value -9999\n"
                )
            };
            let p = dir.join("f.asc");
            write_asc(&p, &header, &rows);
            (p, opts)
        }
        Format::TiffI16Voids => {
            let mask = voids(w, d, &mut rng, 0.02);
            let v: Vec<i16> = base
                .iter()
                .zip(&mask)
                .map(|(&h, &m)| if m { -32768 } else { h as i16 })
                .collect();
            let p = dir.join("f.tif");
            let strip = (seed % 7 + 1) as u32;
            write_tiff_strips(&p, w, d, TiffSamples::I16(&v), Some("-32768"), Some(strip));
            (p, opts)
        }
        Format::TiffF32 => {
            let v: Vec<f32> = base.iter().map(|&h| h as f32).collect();
            let p = dir.join("f.tif");
            let strip = (seed % 5 + 1) as u32;
            write_tiff_strips(&p, w, d, TiffSamples::F32(&v), None, Some(strip));
            (p, opts)
        }
    }
}

fn prep_both(
    dir: &Path,
    src: &Path,
    import: ImportOptions,
    budget: u64,
    band: Option<u32>,
) -> (Vec<u8>, Vec<u8>) {
    let opts = PrepOptions {
        import,
        ..Default::default()
    };
    let (a, b) = (dir.join("mem.hcf"), dir.join("stream.hcf"));
    prepare(src, &a, &opts).unwrap();
    prepare_streamed(src, &b, &opts, budget, band).unwrap();
    // Both are packs that open, and their bounds check out.
    Pack::open(&b).unwrap().verify().unwrap();
    (std::fs::read(a).unwrap(), std::fs::read(b).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn streamed_and_in_memory_packs_are_identical(
        format in 0..FORMATS.len(),
        w in 2u32..70,
        d in 2u32..90,
        shift in 0u32..=5,
        band in prop::option::of(1u32..80),
        small_budget in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let f = FORMATS[format];
        let dir = tempfile::tempdir().unwrap();
        let (src, mut import) = write_fixture(dir.path(), f, w, d, seed);
        import.tile_shift = shift;
        // A small budget gives the band fill windows of a few bands (halo at least 16 rows).
        let budget = if small_budget { 1 } else { 1 << 30 };
        let (a, b) = prep_both(dir.path(), &src, import, budget, band);
        prop_assert_eq!(a.len(), b.len(), "{:?} {}x{} shift {} band {:?}", f, w, d, shift, band);
        prop_assert!(a == b, "{:?} {}x{} shift {} band {:?}: packs differ at byte {:?}",
            f, w, d, shift, band, a.iter().zip(&b).position(|(x, y)| x != y));
    }
}

/// Every format at once, at sizes past a band of every stage, with tiny bands.
#[test]
fn every_format_over_many_bands() {
    for (k, &f) in FORMATS.iter().enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let (src, import) = write_fixture(dir.path(), f, 157, 203, 77 + k as u64);
        let (a, b) = prep_both(dir.path(), &src, import, 1, Some(16));
        assert!(a == b, "{f:?}: packs differ");
        if matches!(f, Format::RawU16Top) {
            // The fixture is meant to push the lift past 16 bits: the fallback ran.
            let pack = Pack::open(&dir.path().join("stream.hcf")).unwrap();
            let kind = pack.pyramid().level(1).unwrap().kind();
            assert_eq!(kind, hc_field::SampleKind::F32);
        }
    }
}

/// Wholly void rows deeper than the halo: not the in-memory fill, but every sample filled
/// from the nearest data, the pack whole, and the rows above the first data repeat it.
#[test]
fn voids_deeper_than_the_halo_are_filled_from_the_nearest_rows() {
    let dir = tempfile::tempdir().unwrap();
    let (w, d) = (40u32, 400u32);
    // Rows 0..150 void, data 150..200, void 200..330, data below.
    let void = |r: u32| r < 150 || (200..330).contains(&r);
    let v: Vec<f32> = (0..w * d)
        .map(|i| {
            let (c, r) = (i % w, i / w);
            if void(r) {
                f32::NAN
            } else {
                100.0 + c as f32 * 0.5 + r as f32 * 0.25
            }
        })
        .collect();
    let p = dir.path().join("v.f32");
    std::fs::write(
        &p,
        v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>(),
    )
    .unwrap();
    let import = ImportOptions {
        raw: Some(format!("{w}x{d}:f32").parse().unwrap()),
        nan_is_nodata: true,
        tile_shift: 0,
        ..Default::default()
    };
    let opts = PrepOptions {
        import,
        ..Default::default()
    };
    let out = dir.path().join("s.hcf");
    // A budget for windows of 48 rows: bands and halos of 16.
    let r = prepare_streamed(&p, &out, &opts, 1, None).unwrap();
    assert_eq!(r.import.as_ref().unwrap().nodata_filled, u64::from(w) * 280);
    let pack = Pack::open(&out).unwrap();
    let g = pack.field().grid();
    let (lo, hi) = (100.0f32, 100.0 + 39.0 * 0.5 + 399.0 * 0.25);
    for r in 0..d {
        for c in 0..w {
            let h = g.get(c, r);
            assert!(h.is_finite() && h >= lo && h <= hi, "({c}, {r}) = {h}");
        }
    }
    // Above the first data the rows repeat one row; in the void below row 200 as well, away
    // from the data by more than the halo.
    for c in 0..w {
        assert_eq!(g.get(c, 0), g.get(c, 100), "column {c}");
        assert_eq!(g.get(c, 250), g.get(c, 270), "column {c}");
    }
    // With a budget for one window the fill is the in-memory one.
    let (a, b) = prep_both(dir.path(), &p, opts.import.clone(), 1 << 30, None);
    assert!(a == b);
}

/// ASCII-grid tiles placed by their corners (sharing edges, one missing: a gap of voids), and
/// PNG tiles placed by a list: the mosaic's samples are the tiles', streamed and in-memory
/// packs identical.
#[test]
fn mosaics_place_tiles_and_match_in_memory() {
    use hc_dem::MosaicTile;
    use hc_prep::{prepare_streamed_tiles, prepare_tiles};
    let dir = tempfile::tempdir().unwrap();
    let (w, d, cs) = (30u32, 20u32, 25.0);
    let value = |gc: u32, gr: u32| (1000 + gc * 3 + gr * 7) as f32;
    // A 2 x 2 layout of tiles sharing their edge samples; the south-east one is missing.
    let mut tiles = Vec::new();
    for (tx, ty) in [(0u32, 0u32), (1, 0), (0, 1)] {
        let (c0, r0) = (tx * (w - 1), ty * (d - 1));
        let rows: Vec<Vec<f32>> = (0..d)
            .map(|r| (0..w).map(|c| value(c0 + c, r0 + r)).collect())
            .collect();
        // The mosaic's row 0 is at the north: y of the lower-left corner from the top.
        let total_rows = 2 * (d - 1) + 1;
        let yll = f64::from(total_rows - (r0 + d)) * cs;
        let header = format!(
            "ncols {w}\nnrows {d}\nxllcenter {}\nyllcenter {yll}\ncellsize {cs}\n",
            f64::from(c0) * cs
        );
        let p = dir.path().join(format!("t{tx}{ty}.asc"));
        write_asc(&p, &header, &rows);
        tiles.push(MosaicTile { path: p, at: None });
    }
    let opts = PrepOptions::default();
    let (a, b) = (dir.path().join("m.hcf"), dir.path().join("s.hcf"));
    let r = prepare_tiles(&tiles, &a, &opts).unwrap();
    prepare_streamed_tiles(&tiles, &b, &opts, 1, Some(16)).unwrap();
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());
    let imp = r.import.unwrap();
    assert_eq!(imp.source_size, (2 * w - 1, 2 * d - 1));
    // The missing quarter is void, filled.
    assert_eq!(imp.nodata_found, u64::from((w - 1) * (d - 1)));
    let pack = Pack::open(&b).unwrap();
    let g = pack.field().grid();
    for (c, r) in [
        (0, 0),
        (29, 0),
        (30, 5),
        (58, 19),
        (3, 38),
        (29, 19),
        (28, 37),
    ] {
        assert_eq!(g.get(c, r), value(c, r), "({c}, {r})");
    }

    // PNG tiles record no place: a list gives it.
    let list = dir.path().join("tiles.txt");
    let mut text = String::from("# tile col row\n");
    for (k, (c0, r0)) in [(0u32, 0u32), (10, 0), (0, 12), (10, 12)]
        .iter()
        .enumerate()
    {
        let q: Vec<u16> = (0..12 * 10)
            .map(|i| value(c0 + i % 10, r0 + i / 10) as u16)
            .collect();
        write_png(&dir.path().join(format!("p{k}.png")), 10, 12, &q, true);
        text.push_str(&format!("p{k}.png {c0} {r0}\n"));
    }
    std::fs::write(&list, text).unwrap();
    let tiles = hc_dem::read_tile_list(&list).unwrap();
    prepare_tiles(&tiles, &a, &opts).unwrap();
    prepare_streamed_tiles(&tiles, &b, &opts, 1 << 30, None).unwrap();
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());
    let pack = Pack::open(&b).unwrap();
    assert_eq!((pack.field().width(), pack.field().depth()), (20, 24));
    assert_eq!(pack.field().grid().get(15, 20), value(15, 20));

    // Tiles on different grids are refused, naming the tile.
    let odd = dir.path().join("odd.asc");
    write_asc(
        &odd,
        "ncols 4\nnrows 4\nxllcorner 3\nyllcorner 0\ncellsize 25\n",
        &vec![vec![1.0; 4]; 4],
    );
    let mut bad = hc_dem::read_tile_list(&list).unwrap();
    bad.truncate(0);
    bad.push(MosaicTile {
        path: dir.path().join("t00.asc"),
        at: None,
    });
    bad.push(MosaicTile {
        path: odd.clone(),
        at: None,
    });
    let e = prepare_streamed_tiles(&bad, &b, &opts, 1 << 30, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("odd.asc") && e.contains("not on its grid"),
        "{e}"
    );
}
