//! `naive`: a cell-by-cell 2D DDA (Amanatides & Woo 1987) over the whole grid from where the
//! ray enters the field's bounding box, with an exact surface test in every cell whose corner
//! maximum the ray segment does not clear. `test_cell` is also `raster`'s first cells, which
//! it walks from the distance buffer's `t_start` instead (paper section 6.4, Eq. 2).

use hc_field::Sample;

use crate::params::Recon;
use crate::surface::{CellRay, hit_cell, hit_plane};
use crate::traverse::{CastField, Dda, GridRay, Hit, RayStats};

/// Walks cells from `t_from` (clamped into the field's box) to the far side; first hit.
#[inline]
pub fn cast_dda<S: Sample>(
    f: &CastField<'_, S>,
    recon: impl Into<Recon>,
    g: &GridRay<f32>,
    t_from: f32,
    stats: &mut RayStats,
) -> Option<Hit> {
    let recon: Recon = recon.into();
    let (t0, t1) = f.clip(g, t_from)?;
    let (w, d) = (f.h.width(), f.h.depth());
    for (c, r, ta, tb) in Dda::new(g, t0, t1, w - 1, d - 1) {
        if let Some(hit) = test_cell(f, recon, g, c, r, ta, tb, stats) {
            return Some(hit);
        }
    }
    None
}

/// One DDA cell: the ray over `[ta, tb]` in cell `(c, r)`, skipped when it clears the cell's
/// corner maximum, else the exact surface test (a height plane from `recon.plane_beyond`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn test_cell<S: Sample>(
    f: &CastField<'_, S>,
    recon: Recon,
    g: &GridRay<f32>,
    c: u32,
    r: u32,
    ta: f32,
    tb: f32,
    stats: &mut RayStats,
) -> Option<Hit> {
    stats.cells += 1;
    let h = f.h.cell_corners(c, r);
    let top = h[0].max(h[1]).max(h[2].max(h[3]));
    let (ya, yb) = (g.o[1] + g.d[1] * ta, g.o[1] + g.d[1] * tb);
    if ya.min(yb) > top {
        return None;
    }
    stats.tests += 1;
    surface_hit(recon, h, &g.in_cell(c, r, ta, tb), ta).map(|s| Hit { t: ta + s, c, r })
}

/// The exact test of a cell with corners `h` for the segment `seg` that begins at `ta`: the
/// surface `recon.kind`, or a height plane from `recon.plane_beyond` on.
#[inline(always)]
pub(crate) fn surface_hit(recon: Recon, h: [f32; 4], seg: &CellRay<f32>, ta: f32) -> Option<f32> {
    if ta >= recon.plane_beyond {
        hit_plane(h, seg)
    } else {
        hit_cell(recon.kind, h, seg)
    }
}
