//! The max pyramid of paper section 5, made conservative for the bilinear surface.
//!
//! The paper builds level `k + 1` vertex `(i, j)` as the maximum of the level-`k` samples in
//! the 3x3 block centred on `(2i, 2j)`. That guarantees each level's *triangle* surface lies on
//! or above the finer level's triangle surface (within every finer cell the coarser surface is
//! piecewise linear with the same or no diagonal, and its values at the finer corners are at
//! least the finer ones). It does **not** bound the *bilinear* surface the caster intersects:
//! for a cell with corners `h00, h10, h01, h11` and twist `e = h00 - h10 - h01 + h11`, the
//! bilinear patch exceeds the two triangles split on the (c,r)-(c+1,r+1) diagonal by
//! `-e * y * (1 - x)` (or `-e * x * (1 - y)`), up to `-e / 4` at the cell centre. A plateau at 10
//! with one corner pit at 0 (`h00 = h10 = h01 = 10, h11 = 0`, every coarser corner 10 except the
//! one over the pit) puts the level-1 triangles 0.625 below the bilinear patch at (0.25, 0.25);
//! `tests::plain_paper_pyramid_misses_the_bilinear_surface` keeps that counterexample.
//!
//! The fix is at level 0: before the first reduction each sample is lifted by the largest
//! `max(0, -e) / 4` of its (up to four) cells. The triangles through the lifted samples then
//! cover every bilinear patch (each corner of a cell rises by at least that cell's excess), and
//! the paper's 3x3 recurrence carries the bound up through every level unchanged.

use hc_field::{Grid, GridView, HeightField, MaxPyramid, Quant, Sample, TypedView, pyramid_sizes};
use indicatif::ProgressBar;
use rayon::prelude::{IntoParallelIterator, ParallelIterator};

/// How far the bilinear patch over a cell rises above its two triangles (split on the
/// (c,r)-(c+1,r+1) diagonal), in f64: `max(0, -e) / 4`.
#[inline]
fn twist_excess(h: [f32; 4]) -> f64 {
    let e = f64::from(h[0]) - f64::from(h[1]) - f64::from(h[2]) + f64::from(h[3]);
    (-e).max(0.0) * 0.25
}

/// `v` rounded up to the next f32 at or above it.
#[inline]
fn f32_up(v: f64) -> f32 {
    let x = v as f32;
    if f64::from(x) < v { x.next_up() } else { x }
}

/// Level-0 samples lifted by their cells' twist excess, for level-0 rows `rows`, row-major.
fn lifted_rows<S: Sample>(v: &TypedView<'_, S>, rows: std::ops::Range<u32>, out: &mut Vec<f32>) {
    let (w, d) = (v.width(), v.depth());
    out.clear();
    for r in rows {
        for c in 0..w {
            let mut lift = 0.0f64;
            // Cells (c-1..c, r-1..r) that have this sample as a corner.
            for cr in r.saturating_sub(1)..(r + 1).min(d.saturating_sub(1)) {
                for cc in c.saturating_sub(1)..(c + 1).min(w.saturating_sub(1)) {
                    lift = lift.max(twist_excess(v.cell_corners(cc, cr)));
                }
            }
            out.push(f32_up(f64::from(v.get(c, r)) + lift));
        }
    }
}

/// Level 1 (3x3 max of the lifted level 0), row-major f32.
fn level_one<S: Sample>(v: &TypedView<'_, S>, size: (u32, u32), bar: &ProgressBar) -> Vec<f32> {
    const CHUNK: u32 = 16;
    let (w0, d0) = (v.width(), v.depth());
    let (w1, d1) = size;
    let chunks: Vec<Vec<f32>> = (0..d1.div_ceil(CHUNK))
        .into_par_iter()
        .map(|ci| {
            let j0 = ci * CHUNK;
            let j1 = ((ci + 1) * CHUNK).min(d1);
            let r_lo = (2 * j0).saturating_sub(1).min(d0 - 1);
            let r_hi = (2 * (j1 - 1) + 1).min(d0 - 1);
            let mut lifted = Vec::new();
            lifted_rows(v, r_lo..r_hi + 1, &mut lifted);
            let at = |c: u32, r: u32| lifted[(r - r_lo) as usize * w0 as usize + c as usize];
            let mut out = Vec::with_capacity(((j1 - j0) * w1) as usize);
            for j in j0..j1 {
                let (ra, rb) = ((2 * j).saturating_sub(1).min(d0 - 1), (2 * j + 1).min(d0 - 1));
                for i in 0..w1 {
                    let (ca, cb) = ((2 * i).saturating_sub(1).min(w0 - 1), (2 * i + 1).min(w0 - 1));
                    let mut m = f32::NEG_INFINITY;
                    for r in ra..=rb {
                        for c in ca..=cb {
                            m = m.max(at(c, r));
                        }
                    }
                    out.push(m);
                }
            }
            bar.inc(u64::from(j1 - j0));
            out
        })
        .collect();
    chunks.concat()
}

/// The next level by the paper's 3x3 max, in the storage type of `v` (max of stored values
/// is exact: the quantization is monotonic).
fn reduce_3x3<S: Sample>(v: &TypedView<'_, S>, size: (u32, u32), shift: u32, quant: Quant) -> Grid {
    let (w, d) = (v.width(), v.depth());
    let f = |i: u32, j: u32| -> S {
        let (ca, cb) = ((2 * i).saturating_sub(1).min(w - 1), (2 * i + 1).min(w - 1));
        let (ra, rb) = ((2 * j).saturating_sub(1).min(d - 1), (2 * j + 1).min(d - 1));
        let mut m = v.raw(ca, ra);
        for r in ra..=rb {
            for c in ca..=cb {
                let x = v.raw(c, r);
                if x > m {
                    m = x;
                }
            }
        }
        m
    };
    Grid::from_fn(size.0, size.1, shift, quant, f)
}

/// Builds the max pyramid of `field` (levels 1 up to one cell), conservative for both the
/// bilinear and the triangle surface. Levels are stored as the field is (16-bit with the same
/// quantization, rounded up) unless a lifted value does not fit, then as f32.
///
/// `bar` advances by one per row of level 1 (the bulk of the work) and one per further level.
pub fn build_max_pyramid(field: &HeightField, bar: &ProgressBar) -> MaxPyramid {
    let grid = field.grid();
    let sizes = pyramid_sizes(grid.width(), grid.depth());
    let Some(&first) = sizes.first() else {
        return MaxPyramid::default();
    };
    let shift = grid.layout().shift();
    let one = match grid.view() {
        GridView::U16(v) => level_one(&v, first, bar),
        GridView::F32(v) => level_one(&v, first, bar),
    };
    let quant = grid.quant();
    let as_u16: Option<Vec<u16>> = match grid.kind() {
        hc_field::SampleKind::U16 => one.iter().map(|&h| quant.encode_up(h)).collect(),
        hc_field::SampleKind::F32 => None,
    };
    let mut levels = vec![match as_u16 {
        Some(q) => Grid::from_row_major_u16(first.0, first.1, &q, quant, shift),
        None => Grid::from_row_major_f32(first.0, first.1, &one, shift),
    }];
    drop(one);
    for &size in &sizes[1..] {
        let prev = levels.last().unwrap_or_else(|| unreachable!("level 1 exists"));
        let next = match prev.view() {
            GridView::U16(v) => reduce_3x3(&v, size, shift, prev.quant()),
            GridView::F32(v) => reduce_3x3(&v, size, shift, Quant::IDENTITY),
        };
        levels.push(next);
        bar.inc(1);
    }
    MaxPyramid::new(levels)
}

/// Progress units [`build_max_pyramid`] reports for a `width x depth` field.
pub fn pyramid_work(width: u32, depth: u32) -> u64 {
    let sizes = pyramid_sizes(width, depth);
    sizes.first().map_or(0, |s| u64::from(s.1) + sizes.len() as u64 - 1)
}
