//! The invariants the renderer relies on, checked on random fields of random sizes (odd ones,
//! 1 x N and 2 x 2 included) and on hard shapes:
//! - every pyramid level's triangle surface lies on or above the full-resolution bilinear
//!   surface (and the full-resolution triangle surface) at every point, checked densely inside
//!   every cell, not only at samples;
//! - every cell-mipmap level bounds every field cell under it.
#![allow(clippy::unwrap_used)] // test code: a failed step should stop the test on the spot

use hc_field::{Grid, HeightField, MaxPyramid, Quant};
use hc_prep::{build_cell_mipmap, build_max_pyramid};
use indicatif::ProgressBar;
use proptest::prelude::*;

/// Bilinear surface of a grid at `(x, z)` in its own cell units.
fn bilinear(g: &Grid, x: f64, z: f64) -> f64 {
    let (w, d) = (g.width(), g.depth());
    let (c, fx) = split(x, w);
    let (r, fz) = split(z, d);
    let h = |dc: u32, dr: u32| f64::from(g.get((c + dc).min(w - 1), (r + dr).min(d - 1)));
    h(0, 0) * (1.0 - fx) * (1.0 - fz)
        + h(1, 0) * fx * (1.0 - fz)
        + h(0, 1) * (1.0 - fx) * fz
        + h(1, 1) * fx * fz
}

/// Two-triangle surface of a grid (diagonal (c,r)-(c+1,r+1)) at `(x, z)` in its cell units.
fn triangles(g: &Grid, x: f64, z: f64) -> f64 {
    let (w, d) = (g.width(), g.depth());
    let (c, fx) = split(x, w);
    let (r, fz) = split(z, d);
    let h = |dc: u32, dr: u32| f64::from(g.get((c + dc).min(w - 1), (r + dr).min(d - 1)));
    if fx >= fz {
        h(0, 0) + (h(1, 0) - h(0, 0)) * fx + (h(1, 1) - h(1, 0)) * fz
    } else {
        h(0, 0) + (h(1, 1) - h(0, 1)) * fx + (h(0, 1) - h(0, 0)) * fz
    }
}

/// Cell index and fraction along one axis of `n` samples (a single sample: cell 0, fraction 0).
fn split(x: f64, n: u32) -> (u32, f64) {
    if n < 2 {
        return (0, 0.0);
    }
    let c = (x.floor().max(0.0) as u32).min(n - 2);
    (c, x - f64::from(c))
}

/// Points inside cell `(c, r)` to test: a 9 x 9 lattice (edges, quarters and centre included)
/// plus the diagonal's quarter points, where the bilinear excess peaks.
fn points(c: u32, r: u32) -> impl Iterator<Item = (f64, f64)> {
    let lattice =
        (0..9).flat_map(move |i| (0..9).map(move |j| (f64::from(i) / 8.0, f64::from(j) / 8.0)));
    let extra = [
        (0.25, 0.25),
        (0.5, 0.5),
        (0.75, 0.75),
        (0.3, 0.2),
        (0.2, 0.3),
        (0.7, 0.6),
        (0.6, 0.7),
    ];
    lattice
        .chain(extra)
        .map(move |(fx, fz)| (f64::from(c) + fx, f64::from(r) + fz))
}

/// Largest amount by which any level falls below the field's bilinear (or triangle) surface.
fn worst_violation(field: &HeightField, pyramid: &MaxPyramid) -> f64 {
    let g0 = field.grid();
    let (w, d) = (g0.width(), g0.depth());
    let (lo, hi) = g0.min_max();
    let tol = 1e-9 * f64::from(lo.abs().max(hi.abs()).max(1.0));
    let mut worst = 0.0f64;
    for (k, level) in pyramid.levels().iter().enumerate() {
        let s = f64::from(1u32 << (k + 1));
        for r in 0..d.saturating_sub(1).max(1) {
            for c in 0..w.saturating_sub(1).max(1) {
                for (x, z) in points(c, r) {
                    let (x, z) = (x.min(f64::from(w - 1)), z.min(f64::from(d - 1)));
                    let top = triangles(level, x / s, z / s);
                    let below = bilinear(g0, x, z).max(triangles(g0, x, z));
                    worst = worst.max(below - top - tol);
                }
            }
        }
    }
    worst
}

/// Checks that mipmap level m cell (i, j) is at least every corner of every field cell in
/// `[i 2^m, (i+1) 2^m) x [j 2^m, (j+1) 2^m)`, for the implicit level 0 and every stored level.
fn check_mipmap(field: &HeightField) -> Result<(), String> {
    let g = field.grid();
    let mip = build_cell_mipmap(field, &ProgressBar::hidden());
    let (w, d) = (g.width(), g.depth());
    let sizes = hc_field::mipmap_sizes(w, d);
    if mip.len() != sizes.len() {
        return Err(format!("{} levels, expected {}", mip.len(), sizes.len()));
    }
    if w < 2 || d < 2 {
        return Ok(());
    }
    let top = mip
        .levels()
        .last()
        .map_or((w - 1, d - 1), |t| (t.width(), t.depth()));
    if top != (1, 1) {
        return Err(format!("top level is {}x{}", top.0, top.1));
    }
    let level0 = |c: u32, r: u32| match g.view() {
        hc_field::GridView::U16(v) => hc_field::cell_max(&v, c, r),
        hc_field::GridView::F32(v) => hc_field::cell_max(&v, c, r),
    };
    for r in 0..d - 1 {
        for c in 0..w - 1 {
            let corners = [
                g.get(c, r),
                g.get(c + 1, r),
                g.get(c, r + 1),
                g.get(c + 1, r + 1),
            ];
            let hi = corners.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            if level0(c, r) != hi {
                return Err(format!(
                    "level 0 cell ({c}, {r}) = {}, not the corner max {hi}",
                    level0(c, r)
                ));
            }
            for (k, level) in mip.levels().iter().enumerate() {
                let m = k + 1;
                let (i, j) = (c >> m, r >> m);
                if (level.width(), level.depth()) != sizes[k] {
                    return Err(format!("level {m} has the wrong size"));
                }
                let v = level.get(i, j);
                if v < hi {
                    return Err(format!(
                        "level {m} cell ({i}, {j}) = {v} < {hi} at field cell ({c}, {r})"
                    ));
                }
            }
        }
    }
    Ok(())
}

/// A field from row-major heights, as u16 (quantized) or f32, in a given tile layout.
fn make_field(w: u32, d: u32, heights: &[f32], as_u16: Option<Quant>, shift: u32) -> HeightField {
    let grid = match as_u16 {
        Some(quant) => {
            let q: Vec<u16> = heights
                .iter()
                .map(|&h| h.clamp(0.0, 65535.0) as u16)
                .collect();
            Grid::from_row_major_u16(w, d, &q, quant, shift)
        }
        None => Grid::from_row_major_f32(w, d, heights, shift),
    };
    HeightField::new(grid, 1.0)
}

/// Random heights of one of several shapes: noise, integer noise, plateaus with pits,
/// spikes, flat, steps.
fn heights(n: usize) -> impl Strategy<Value = Vec<f32>> {
    prop_oneof![
        prop::collection::vec(-1000.0f32..1000.0, n),
        prop::collection::vec((0u16..60000).prop_map(f32::from), n),
        prop::collection::vec(
            prop::bool::weighted(0.15).prop_map(|pit| if pit { 0.0 } else { 1000.0 }),
            n
        ),
        prop::collection::vec(
            prop::bool::weighted(0.05).prop_map(|spike| if spike { 50000.0 } else { 10.0 }),
            n
        ),
        Just(vec![500.0; n]),
        prop::collection::vec((0u8..4).prop_map(|s| f32::from(s) * 3000.0), n),
    ]
}

fn field_strategy() -> impl Strategy<Value = HeightField> {
    sized_field_strategy(1..34)
}

fn sized_field_strategy(sides: std::ops::Range<u32>) -> impl Strategy<Value = HeightField> {
    (
        sides.clone(),
        sides,
        0u32..4,
        prop::bool::ANY,
        0.01f32..10.0,
        -100.0f32..100.0,
    )
        .prop_flat_map(|(w, d, shift, quantized, scale, offset)| {
            heights((w * d) as usize).prop_map(move |h| {
                let quant = quantized.then_some(Quant { scale, offset });
                make_field(w, d, &h, quant, shift)
            })
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// Larger fields: the builder works in chunks of 16 level-1 rows, so these cross chunks.
    #[test]
    fn larger_fields_bound_too(field in sized_field_strategy(40..90)) {
        let pyramid = build_max_pyramid(&field, &ProgressBar::hidden());
        prop_assert!(worst_violation(&field, &pyramid) <= 0.0);
        prop_assert_eq!(check_mipmap(&field), Ok(()));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn every_level_bounds_the_full_resolution_surface(field in field_strategy()) {
        let pyramid = build_max_pyramid(&field, &ProgressBar::hidden());
        let sizes = hc_field::pyramid_sizes(field.width(), field.depth());
        prop_assert_eq!(pyramid.len(), sizes.len());
        for (level, size) in pyramid.levels().iter().zip(&sizes) {
            prop_assert_eq!((level.width(), level.depth()), *size);
        }
        let worst = worst_violation(&field, &pyramid);
        prop_assert!(worst <= 0.0, "a level dips {} below the surface", worst);
    }

    #[test]
    fn every_mipmap_level_bounds_the_cells_under_it(field in field_strategy()) {
        prop_assert_eq!(check_mipmap(&field), Ok(()));
    }
}

#[test]
fn named_sizes_bound_too() {
    // Odd, not a power of two, 1 x N, N x 1, 2 x 2, 1 x 1, and a power of two plus one.
    for &(w, d) in &[
        (1, 1),
        (2, 2),
        (1, 17),
        (17, 1),
        (3, 2),
        (1023, 5),
        (129, 129),
        (100, 37),
    ] {
        let t = hc_gen::generate(hc_gen::Kind::Cliffs, w, d, 11);
        let h: Vec<f32> = t.decimetres.iter().map(|&v| f32::from(v)).collect();
        let field = make_field(
            w,
            d,
            &h,
            Some(Quant {
                scale: 0.1,
                offset: 0.0,
            }),
            3,
        );
        let pyramid = build_max_pyramid(&field, &ProgressBar::hidden());
        assert!(worst_violation(&field, &pyramid) <= 0.0, "{w}x{d}");
        assert_eq!(check_mipmap(&field), Ok(()), "{w}x{d}");
    }
}

/// The paper's 3x3 max alone (no lift) on the plateau-with-a-pit field of the module docs:
/// its level-1 triangles fall below the bilinear surface, which is why the builder lifts.
#[test]
fn plain_paper_pyramid_misses_the_bilinear_surface() {
    // 5 x 5 plateau at 10 with a pit of 0 at (1,1) and everything from (1,1) towards (2,2) low.
    let mut h = vec![10.0f32; 25];
    for (c, r) in [
        (1, 1),
        (2, 1),
        (1, 2),
        (2, 2),
        (3, 1),
        (3, 2),
        (3, 3),
        (1, 3),
        (2, 3),
    ] {
        h[r * 5 + c] = 0.0;
    }
    h[5 + 1] = 0.0;
    let field = make_field(5, 5, &h, None, 0);
    let g0 = field.grid();
    let plain = Grid::from_fn_f32(3, 3, 0, |i, j| {
        let mut m = f32::NEG_INFINITY;
        for r in (2 * j).saturating_sub(1)..=(2 * j + 1).min(4) {
            for c in (2 * i).saturating_sub(1)..=(2 * i + 1).min(4) {
                m = m.max(g0.get(c, r));
            }
        }
        m
    });
    let plain_worst = worst_violation(&field, &MaxPyramid::new(vec![plain]));
    assert!(
        plain_worst > 0.1,
        "expected the plain pyramid to dip below, worst {plain_worst}"
    );
    let lifted = build_max_pyramid(&field, &ProgressBar::hidden());
    assert!(worst_violation(&field, &lifted) <= 0.0);
}

/// The definitions, written the slow and obvious way.
mod reference {
    use hc_field::{Grid, HeightField, SampleKind};

    fn excess(g: &Grid, c: u32, r: u32) -> f64 {
        let h = |c, r| f64::from(g.get(c, r));
        (-(h(c, r) - h(c + 1, r) - h(c, r + 1) + h(c + 1, r + 1))).max(0.0) / 4.0
    }

    /// Level 0 lifted by the largest twist excess of its cells, rounded up to f32.
    pub fn lifted(g: &Grid, c: u32, r: u32) -> f32 {
        let (w, d) = (g.width(), g.depth());
        let mut lift = 0.0f64;
        for cr in r.saturating_sub(1)..=r {
            for cc in c.saturating_sub(1)..=c {
                if cc + 1 < w && cr + 1 < d {
                    lift = lift.max(excess(g, cc, cr));
                }
            }
        }
        let v = f64::from(g.get(c, r)) + lift;
        let x = v as f32;
        if f64::from(x) < v { x.next_up() } else { x }
    }

    /// 3x3 max around (2i, 2j) of `f`, clamped to a `w x d` grid.
    pub fn max3x3(w: u32, d: u32, i: u32, j: u32, f: impl Fn(u32, u32) -> f32) -> f32 {
        let mut m = f32::NEG_INFINITY;
        for r in (2 * j).saturating_sub(1)..=(2 * j + 1).min(d - 1) {
            for c in (2 * i).saturating_sub(1)..=(2 * i + 1).min(w - 1) {
                m = m.max(f(c, r));
            }
        }
        m
    }

    /// Levels 1.. by definition, quantized as the builder stores them (u16 rounded up).
    pub fn pyramid(field: &HeightField, quantize: bool) -> Vec<Vec<f32>> {
        let g = field.grid();
        let q = g.quant();
        let store = |h: f32| match g.kind() {
            SampleKind::U16 if quantize => q.encode_up(h).map_or(h, |x| q.decode(x)),
            _ => h,
        };
        let mut out: Vec<Vec<f32>> = Vec::new();
        let (mut w, mut d) = (g.width(), g.depth());
        for (k, &(nw, nd)) in hc_field::pyramid_sizes(w, d).iter().enumerate() {
            let mut level = Vec::new();
            for j in 0..nd {
                for i in 0..nw {
                    let v = if k == 0 {
                        store(max3x3(w, d, i, j, |c, r| lifted(g, c, r)))
                    } else {
                        let prev = &out[k - 1];
                        max3x3(w, d, i, j, |c, r| prev[(r * w + c) as usize])
                    };
                    level.push(v);
                }
            }
            out.push(level);
            (w, d) = (nw, nd);
        }
        out
    }

    /// Mipmap levels 1.. by definition: the max of all corners of the field cells beneath.
    pub fn mipmap(field: &HeightField) -> Vec<Vec<f32>> {
        let g = field.grid();
        let (w, d) = (g.width(), g.depth());
        hc_field::mipmap_sizes(w, d)
            .iter()
            .enumerate()
            .map(|(k, &(mw, md))| {
                let s = 1u32 << (k + 1);
                let mut level = Vec::new();
                for j in 0..md {
                    for i in 0..mw {
                        let mut m = f32::NEG_INFINITY;
                        for r in (j * s)..=((j + 1) * s).min(d - 1) {
                            for c in (i * s)..=((i + 1) * s).min(w - 1) {
                                m = m.max(g.get(c, r));
                            }
                        }
                        level.push(m);
                    }
                }
                level
            })
            .collect()
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// The builders compute exactly the definitions (not merely some bound), so a level made
    /// needlessly high, or a chunking error, cannot hide behind the bound tests.
    #[test]
    fn builders_match_the_definitions(field in sized_field_strategy(1..60)) {
        let pyramid = build_max_pyramid(&field, &ProgressBar::hidden());
        let want = reference::pyramid(&field, true);
        let unquantized = reference::pyramid(&field, false);
        prop_assert_eq!(pyramid.len(), want.len());
        for (k, (level, w)) in pyramid.levels().iter().zip(&want).enumerate() {
            if level.kind() == hc_field::SampleKind::F32 && field.grid().kind() == hc_field::SampleKind::U16 {
                // A lifted value overflowed 16 bits: the level is f32, each value the exact
                // lifted max or that max rounded up to a 16-bit step.
                let got = level.to_row_major_f32();
                prop_assert!(got.iter().zip(w).zip(&unquantized[k]).all(|((a, q), u)| a == q || a == u));
            } else {
                prop_assert_eq!(&level.to_row_major_f32(), w, "pyramid level {}", k + 1);
            }
        }
        let mip = build_cell_mipmap(&field, &ProgressBar::hidden());
        let want = reference::mipmap(&field);
        prop_assert_eq!(mip.len(), want.len());
        for (k, (level, w)) in mip.levels().iter().zip(&want).enumerate() {
            prop_assert_eq!(&level.to_row_major_f32(), w, "mipmap level {}", k + 1);
        }
    }
}
