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
pub(crate) fn f32_up(v: f64) -> f32 {
    let x = v as f32;
    if f64::from(x) < v { x.next_up() } else { x }
}

/// Level-1 rows `j0..j1` as f32: the 3x3 max of the lifted level 0. Works row-wise on a
/// private window of the field (decoded heights, per-cell excess with a zero border, lifted
/// rows), so each sample and cell is decoded and evaluated a small, constant number of times.
///
/// `read_row(r, out)` decodes field row `r` (of `w0 x d0`) into `out`.
pub(crate) fn level_one_rows(
    read_row: &dyn Fn(u32, &mut [f32]),
    (w0, d0): (u32, u32),
    j0: u32,
    j1: u32,
    w1: u32,
) -> Vec<f32> {
    let (wu, w1u, last_row) = (w0 as usize, w1 as usize, d0 - 1);
    // Lifted rows needed (ra..=rb) and the sample rows around them (sa..=sb).
    let (ra, rb) = (
        (2 * j0).saturating_sub(1).min(last_row),
        (2 * (j1 - 1) + 1).min(last_row),
    );
    let (sa, sb) = (ra.saturating_sub(1), (rb + 1).min(last_row));
    let nrows = (sb - sa + 1) as usize;
    let mut heights = vec![0f32; nrows * wu];
    for (k, row) in heights.chunks_exact_mut(wu).enumerate() {
        read_row(sa + k as u32, row);
    }
    // excess[y][x] = twist excess of cell (x - 1, sa + y - 1); zero where there is no cell.
    let ew = wu + 1;
    let mut excess = vec![0f64; (nrows + 1) * ew];
    if w0 >= 2 && d0 >= 2 {
        for cr in sa..sb {
            let (top, bot) = ((cr - sa) as usize * wu, (cr - sa + 1) as usize * wu);
            let y = (cr - sa + 1) as usize * ew;
            for c in 0..wu - 1 {
                let h = [
                    heights[top + c],
                    heights[top + c + 1],
                    heights[bot + c],
                    heights[bot + c + 1],
                ];
                excess[y + c + 1] = twist_excess(h);
            }
        }
    }
    // Lifted rows, each max-reduced along x at stride 2 to w1 values.
    let mut lifted = vec![0f32; wu];
    let mut reduced = vec![0f32; (rb - ra + 1) as usize * w1u];
    for (k, r) in (ra..=rb).enumerate() {
        let hrow = &heights[(r - sa) as usize * wu..][..wu];
        let (ea, eb) = (
            &excess[(r - sa) as usize * ew..][..ew],
            &excess[(r - sa + 1) as usize * ew..][..ew],
        );
        for c in 0..wu {
            let lift = ea[c].max(ea[c + 1]).max(eb[c].max(eb[c + 1]));
            lifted[c] = if lift > 0.0 {
                f32_up(f64::from(hrow[c]) + lift)
            } else {
                hrow[c]
            };
        }
        let out = &mut reduced[k * w1u..][..w1u];
        for (i, o) in out.iter_mut().enumerate() {
            let (ca, cb) = (
                (2 * i).saturating_sub(1).min(wu - 1),
                (2 * i + 1).min(wu - 1),
            );
            let mut m = lifted[ca];
            for &x in &lifted[ca + 1..=cb] {
                m = m.max(x);
            }
            *o = m;
        }
    }
    let mut out = Vec::with_capacity(((j1 - j0) * w1) as usize);
    for j in j0..j1 {
        let (ya, yb) = (
            (2 * j).saturating_sub(1).min(last_row),
            (2 * j + 1).min(last_row),
        );
        let first = &reduced[(ya - ra) as usize * w1u..][..w1u];
        let start = out.len();
        out.extend_from_slice(first);
        for y in ya + 1..=yb {
            let row = &reduced[(y - ra) as usize * w1u..][..w1u];
            for (o, &x) in out[start..].iter_mut().zip(row) {
                *o = o.max(x);
            }
        }
    }
    out
}

/// Level-1 rows stored as `u16` (rounded up) when they fit, else as f32.
pub(crate) enum Rows {
    U16(Vec<u16>),
    F32(Vec<f32>),
}

/// Level 1 (3x3 max of the lifted level 0) in chunks of rows, in parallel.
fn level_one<S: Sample>(
    v: &TypedView<'_, S>,
    size: (u32, u32),
    quant: Option<Quant>,
    bar: &ProgressBar,
) -> Vec<Rows> {
    let read_row = |r: u32, out: &mut [f32]| v.read_row(r, out);
    let dims = (v.width(), v.depth());
    (0..size.1.div_ceil(LEVEL_ONE_CHUNK))
        .into_par_iter()
        .map(|ci| level_one_chunk(&read_row, dims, size, ci, quant, bar))
        .collect()
}

/// Rows of level 1 computed (and stored) together: a level falls back to f32 when one chunk's
/// lifted values do not fit 16 bits, and which rows go together decides what the others hold.
pub(crate) const LEVEL_ONE_CHUNK: u32 = 16;

/// Chunk `ci` of level 1 (rows `16 ci ..`), as `u16` rounded up when `quant` is given and every
/// value fits, else as f32.
pub(crate) fn level_one_chunk(
    read_row: &dyn Fn(u32, &mut [f32]),
    dims: (u32, u32),
    (w1, d1): (u32, u32),
    ci: u32,
    quant: Option<Quant>,
    bar: &ProgressBar,
) -> Rows {
    let (j0, j1) = (ci * LEVEL_ONE_CHUNK, ((ci + 1) * LEVEL_ONE_CHUNK).min(d1));
    let rows = level_one_rows(read_row, dims, j0, j1, w1);
    bar.inc(u64::from(j1 - j0));
    match quant.and_then(|q| {
        rows.iter()
            .map(|&h| q.encode_up(h))
            .collect::<Option<Vec<u16>>>()
    }) {
        Some(q) => Rows::U16(q),
        None => Rows::F32(rows),
    }
}

/// The next level by the paper's 3x3 max, in the storage type of `v` (max of stored values
/// is exact: the quantization is monotonic).
fn reduce_3x3<S: Sample>(v: &TypedView<'_, S>, size: (u32, u32), shift: u32, quant: Quant) -> Grid {
    let dims = (v.width(), v.depth());
    Grid::from_fn(size.0, size.1, shift, quant, |i, j| {
        max_3x3(&|c, r| v.raw(c, r), dims, i, j)
    })
}

/// Rows of the finer level that vertex row `j` of the next level reads (paper section 5: the
/// 3x3 block centred on `2j`, clamped).
pub(crate) fn rows_3x3(d: u32, j: u32) -> (u32, u32) {
    ((2 * j).saturating_sub(1).min(d - 1), (2 * j + 1).min(d - 1))
}

/// Vertex `(i, j)` of the next level: the highest of the finer level's 3x3 block centred on
/// `(2i, 2j)`, clamped to its `w x d` (max of stored values is exact: the quantization is
/// monotonic).
#[inline]
pub(crate) fn max_3x3<S: Sample>(
    get: &impl Fn(u32, u32) -> S,
    (w, d): (u32, u32),
    i: u32,
    j: u32,
) -> S {
    let (ca, cb) = ((2 * i).saturating_sub(1).min(w - 1), (2 * i + 1).min(w - 1));
    let (ra, rb) = rows_3x3(d, j);
    let mut m = get(ca, ra);
    for r in ra..=rb {
        for c in ca..=cb {
            let x = get(c, r);
            if x > m {
                m = x;
            }
        }
    }
    m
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
    let quant = grid.quant();
    let q16 = (grid.kind() == hc_field::SampleKind::U16).then_some(quant);
    let chunks = match grid.view() {
        GridView::U16(v) => level_one(&v, first, q16, bar),
        GridView::F32(v) => level_one(&v, first, q16, bar),
    };
    let cap = hc_field::padded_capacity(first.0, first.1);
    let first_level = if chunks.iter().all(|c| matches!(c, Rows::U16(_))) {
        let mut q = Vec::with_capacity(cap);
        chunks.iter().for_each(|c| {
            if let Rows::U16(v) = c {
                q.extend_from_slice(v)
            }
        });
        Grid::from_row_major_vec(first.0, first.1, q, quant, shift)
    } else {
        // Some lifted value does not fit 16 bits: f32 for the level (decoding a rounded-up
        // u16 chunk keeps it a bound).
        let mut h = Vec::with_capacity(cap);
        for c in &chunks {
            match c {
                Rows::U16(v) => h.extend(v.iter().map(|&x| quant.decode(x))),
                Rows::F32(v) => h.extend_from_slice(v),
            }
        }
        Grid::from_row_major_vec(first.0, first.1, h, Quant::IDENTITY, shift)
    };
    drop(chunks);
    let mut levels = vec![first_level];
    for &size in &sizes[1..] {
        let prev = levels
            .last()
            .unwrap_or_else(|| unreachable!("level 1 exists"));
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
    sizes
        .first()
        .map_or(0, |s| u64::from(s.1) + sizes.len() as u64 - 1)
}
