//! `naive`: a cell-by-cell 2D DDA (Amanatides & Woo 1987) over the whole grid from where the
//! ray enters the field's bounding box, with an exact surface test in every cell whose corner
//! maximum the ray segment does not clear. Also the inner loop of `raster`, which starts it
//! at the distance buffer's `t_start` instead (paper section 6.4, Eq. 2).

use hc_field::Sample;

use crate::params::Recon;
use crate::surface::{hit_cell, hit_plane};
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
        stats.cells += 1;
        let h = f.h.cell_corners(c, r);
        let top = h[0].max(h[1]).max(h[2].max(h[3]));
        let (ya, yb) = (g.o[1] + g.d[1] * ta, g.o[1] + g.d[1] * tb);
        if ya.min(yb) > top {
            continue;
        }
        stats.tests += 1;
        let seg = g.in_cell(c, r, ta, tb);
        let s = if ta >= recon.plane_beyond {
            hit_plane(h, &seg)
        } else {
            hit_cell(recon.kind, h, &seg)
        };
        if let Some(s) = s {
            return Some(Hit { t: ta + s, c, r });
        }
    }
    None
}
