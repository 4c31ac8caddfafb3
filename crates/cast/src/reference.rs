//! `reference`: the test oracle. f64 throughout, no acceleration structure, and exhaustive
//! around the ray: every cell the ray's footprint crosses is tested together with its eight
//! neighbours, each clipped to its own footprint, so a cell the f64 walk steps past at a
//! vertex or along an edge is still tested. Slow on purpose.

use crate::camera::RayD;
use crate::surface::{SurfaceKind, hit_cell};
use crate::traverse::{CastField, Dda, GridRay, clip_box, y_slack};
use hc_field::Sample;

/// The exact first hit `t` of `ray` with the field's surface, or `None`.
pub fn cast_reference<S: Sample>(
    f: &CastField<'_, S>,
    kind: SurfaceKind,
    ray: &RayD,
) -> Option<f64> {
    let (w, d) = (f.h.width(), f.h.depth());
    if w < 2 || d < 2 {
        return None; // no cell, no area: nothing to hit
    }
    let g = GridRay::new_f64(ray, f64::from(f.cell));
    let slack = y_slack(f64::from(f.h_min), f64::from(f.h_max));
    let lo = [0.0, f64::from(f.h_min) - slack, 0.0];
    let hi = [
        f64::from(w - 1),
        f64::from(f.h_max) + slack,
        f64::from(d - 1),
    ];
    let (t0, t1) = clip_box(&g, lo, hi, 0.0)?;
    let corners = |c: u32, r: u32| f.h.cell_corners(c, r).map(f64::from);
    let mut best: Option<f64> = None;
    for (c, r, ta, _) in Dda::new(&g, t0, t1, w - 1, d - 1) {
        if best.is_some_and(|b| ta > b) {
            break;
        }
        for rr in r.saturating_sub(1)..=(r + 1).min(d - 2) {
            for cc in c.saturating_sub(1)..=(c + 1).min(w - 2) {
                let cell_lo = [f64::from(cc), lo[1], f64::from(rr)];
                let cell_hi = [f64::from(cc + 1), hi[1], f64::from(rr + 1)];
                let Some((a, b)) = clip_box(&g, cell_lo, cell_hi, t0) else {
                    continue;
                };
                if let Some(s) = hit_cell(kind, corners(cc, rr), &g.in_cell(cc, rr, a, b.min(t1))) {
                    let t = a + s;
                    if best.is_none_or(|x| t < x) {
                        best = Some(t);
                    }
                }
            }
        }
    }
    best
}
