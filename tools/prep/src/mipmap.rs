//! The per-cell max mipmap for hierarchical (max-mipmap, quadtree) traversal
//! (Tevs et al. 2008; Cohen & Shaked 1993): level 0 holds, per field cell, the highest of its
//! four corners, which bounds both the bilinear patch and the two triangles over the cell;
//! each further level is the 2x2 max of the one below (clamped at odd edges).

use hc_field::{CellMipmap, Grid, GridView, HeightField, Quant, Sample, TypedView, mipmap_sizes};
use indicatif::ProgressBar;

fn max4<S: Sample>(a: S, b: S, c: S, d: S) -> S {
    let ab = if b > a { b } else { a };
    let cd = if d > c { d } else { c };
    if cd > ab { cd } else { ab }
}

fn corners_max<S: Sample>(v: &TypedView<'_, S>, size: (u32, u32), shift: u32, quant: Quant) -> Grid {
    Grid::from_fn(size.0, size.1, shift, quant, |c, r| {
        max4(v.raw(c, r), v.raw(c + 1, r), v.raw(c, r + 1), v.raw(c + 1, r + 1))
    })
}

fn reduce_2x2<S: Sample>(v: &TypedView<'_, S>, size: (u32, u32), shift: u32, quant: Quant) -> Grid {
    let (w, d) = (v.width(), v.depth());
    Grid::from_fn(size.0, size.1, shift, quant, |i, j| {
        let (c0, c1) = (2 * i, (2 * i + 1).min(w - 1));
        let (r0, r1) = (2 * j, (2 * j + 1).min(d - 1));
        max4(v.raw(c0, r0), v.raw(c1, r0), v.raw(c0, r1), v.raw(c1, r1))
    })
}

/// Builds the cell mipmap of `field`, stored as the field is (max of stored values is exact).
/// `bar` advances by one per level.
pub fn build_cell_mipmap(field: &HeightField, bar: &ProgressBar) -> CellMipmap {
    let grid = field.grid();
    let sizes = mipmap_sizes(grid.width(), grid.depth());
    let Some(&first) = sizes.first() else {
        return CellMipmap::default();
    };
    let (shift, quant) = (grid.layout().shift(), grid.quant());
    let mut levels = vec![match grid.view() {
        GridView::U16(v) => corners_max(&v, first, shift, quant),
        GridView::F32(v) => corners_max(&v, first, shift, quant),
    }];
    bar.inc(1);
    for &size in &sizes[1..] {
        let prev = levels.last().unwrap_or_else(|| unreachable!("level 0 exists"));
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
