//! The per-cell max mipmap for hierarchical (max-mipmap, quadtree) traversal
//! (Tevs et al. 2008; Cohen & Shaked 1993). Level 0 — per field cell, the highest of its four
//! corners — is implicit ([`hc_field::cell_max`]); level 1 is built straight from the heights
//! (the max of the 3x3 samples spanning 2x2 cells), each further level as the 2x2 max of the
//! one below, clamped at odd edges.

use hc_field::{CellMipmap, Grid, GridView, HeightField, Quant, Sample, TypedView, mipmap_sizes};
use indicatif::ProgressBar;

fn max_of<S: Sample>(a: S, b: S) -> S {
    if b > a { b } else { a }
}

/// Level 1 from the heights: cell `(i, j)` covers field cells `(2i..2i+1, 2j..2j+1)` (those that
/// exist), i.e. samples `(2i..2i+2, 2j..2j+2)` clamped to the field.
fn level_one<S: Sample>(v: &TypedView<'_, S>, size: (u32, u32), shift: u32, quant: Quant) -> Grid {
    let dims = (v.width(), v.depth());
    Grid::from_fn(size.0, size.1, shift, quant, |i, j| {
        mip_cell(&|c, r| v.raw(c, r), dims, true, i, j)
    })
}

fn reduce_2x2<S: Sample>(v: &TypedView<'_, S>, size: (u32, u32), shift: u32, quant: Quant) -> Grid {
    let dims = (v.width(), v.depth());
    Grid::from_fn(size.0, size.1, shift, quant, |i, j| {
        mip_cell(&|c, r| v.raw(c, r), dims, false, i, j)
    })
}

/// Rows of the level below that row `j` reads: samples `2j ..= 2j + 2` for level 1 (from the
/// heights), cells `2j ..= 2j + 1` above, clamped to `d`.
pub(crate) fn mip_rows(d: u32, from_heights: bool, j: u32) -> (u32, u32) {
    (2 * j, (2 * j + 1 + u32::from(from_heights)).min(d - 1))
}

/// Cell `(i, j)` of the next level from the `w x d` level below (`from_heights`: level 1 from
/// the samples).
#[inline]
pub(crate) fn mip_cell<S: Sample>(
    get: &impl Fn(u32, u32) -> S,
    (w, d): (u32, u32),
    from_heights: bool,
    i: u32,
    j: u32,
) -> S {
    let (c0, c1) = (2 * i, (2 * i + 1 + u32::from(from_heights)).min(w - 1));
    let (r0, r1) = mip_rows(d, from_heights, j);
    let mut m = get(c0, r0);
    for r in r0..=r1 {
        for c in c0..=c1 {
            m = max_of(m, get(c, r));
        }
    }
    m
}

/// Builds the stored levels (1..) of the cell mipmap of `field`, stored as the field is (the
/// max of stored values is exact). `bar` advances by one per level.
pub fn build_cell_mipmap(field: &HeightField, bar: &ProgressBar) -> CellMipmap {
    let grid = field.grid();
    let sizes = mipmap_sizes(grid.width(), grid.depth());
    let Some(&first) = sizes.first() else {
        return CellMipmap::default();
    };
    let (shift, quant) = (grid.layout().shift(), grid.quant());
    let mut levels = vec![match grid.view() {
        GridView::U16(v) => level_one(&v, first, shift, quant),
        GridView::F32(v) => level_one(&v, first, shift, quant),
    }];
    bar.inc(1);
    for &size in &sizes[1..] {
        let prev = levels
            .last()
            .unwrap_or_else(|| unreachable!("level 1 exists"));
        let next = match prev.view() {
            GridView::U16(v) => reduce_2x2(&v, size, shift, quant),
            GridView::F32(v) => reduce_2x2(&v, size, shift, quant),
        };
        levels.push(next);
        bar.inc(1);
    }
    CellMipmap::new(levels)
}

/// Progress units [`build_cell_mipmap`] reports.
pub fn mipmap_work(width: u32, depth: u32) -> u64 {
    mipmap_sizes(width, depth).len() as u64
}
