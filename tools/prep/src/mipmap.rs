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
    let (w, d) = (v.width(), v.depth());
    Grid::from_fn(size.0, size.1, shift, quant, |i, j| {
        let (c0, c1) = (2 * i, (2 * i + 2).min(w - 1));
        let (r0, r1) = (2 * j, (2 * j + 2).min(d - 1));
        let mut m = v.raw(c0, r0);
        for r in r0..=r1 {
            for c in c0..=c1 {
                m = max_of(m, v.raw(c, r));
            }
        }
        m
    })
}

fn reduce_2x2<S: Sample>(v: &TypedView<'_, S>, size: (u32, u32), shift: u32, quant: Quant) -> Grid {
    let (w, d) = (v.width(), v.depth());
    Grid::from_fn(size.0, size.1, shift, quant, |i, j| {
        let (c0, c1) = (2 * i, (2 * i + 1).min(w - 1));
        let (r0, r1) = (2 * j, (2 * j + 1).min(d - 1));
        max_of(
            max_of(v.raw(c0, r0), v.raw(c1, r0)),
            max_of(v.raw(c0, r1), v.raw(c1, r1)),
        )
    })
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
