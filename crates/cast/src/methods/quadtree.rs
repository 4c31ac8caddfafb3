//! `quadtree`: hierarchical traversal of the per-cell max mipmap — maximum mipmaps (Tevs,
//! Ihrke & Seidel 2008), the height-field quadtree of Cohen & Shaked (1993).
//!
//! The walk keeps the current cell `(c, r)` as integers and a level `m`; the node at level `m`
//! is `(c >> m, r >> m)`. If the ray's lowest point over the node's span is above the node's
//! maximum, the node is skipped: `t` moves to where the ray leaves it, the cell becomes the
//! neighbour across the exit face, and the walk goes up a level. Otherwise it goes down a
//! level, and at level 0 it runs the exact surface test on the cell. Tracking integer cells
//! (rather than re-deriving them from positions) means a rounding error can only ever put the
//! walk in a cell that is exited at once through the face already behind it, never skip one.

use hc_field::{Sample, cell_max};

use crate::params::Recon;
use crate::surface::{hit_cell, hit_plane};
use crate::traverse::{CastField, GridRay, Hit, RayStats};

/// First hit of `g` from `t_from`, by max-mipmap traversal.
#[inline]
pub fn cast_quadtree<S: Sample>(
    f: &CastField<'_, S>,
    recon: impl Into<Recon>,
    g: &GridRay<f32>,
    t_from: f32,
    stats: &mut RayStats,
) -> Option<Hit> {
    let recon: Recon = recon.into();
    let (t0, t_end) = f.clip(g, t_from)?;
    let (w, d) = (f.h.width(), f.h.depth());
    let (cells_x, cells_z) = (i64::from(w - 1), i64::from(d - 1));
    let p = g.at(t0);
    let mut c = (p[0].floor() as i64).clamp(0, cells_x - 1);
    let mut r = (p[2].floor() as i64).clamp(0, cells_z - 1);
    let top = f.mips.len();
    let mut m = top;
    let mut t = t0;
    let step_x: i64 = if g.d[0] > 0.0 { 1 } else { -1 };
    let step_z: i64 = if g.d[2] > 0.0 { 1 } else { -1 };
    let inv_x = if g.d[0] != 0.0 { 1.0 / g.d[0] } else { 0.0 };
    let inv_z = if g.d[2] != 0.0 { 1.0 / g.d[2] } else { 0.0 };
    loop {
        if c < 0 || r < 0 || c >= cells_x || r >= cells_z || t > t_end {
            return None;
        }
        stats.cells += 1;
        let (nc, nr) = (c >> m, r >> m);
        // Where the ray leaves the node (planes of its far faces), never before `t`.
        let t_x = if g.d[0] != 0.0 {
            let x = if g.d[0] > 0.0 { (nc + 1) << m } else { nc << m };
            (x as f32 - g.o[0]) * inv_x
        } else {
            f32::INFINITY
        };
        let t_z = if g.d[2] != 0.0 {
            let z = if g.d[2] > 0.0 { (nr + 1) << m } else { nr << m };
            (z as f32 - g.o[2]) * inv_z
        } else {
            f32::INFINITY
        };
        let t_exit = t_x.min(t_z).min(t_end).max(t);
        let node_max = if m == 0 {
            cell_max(&f.h, c as u32, r as u32)
        } else {
            f.mips[m - 1].get(nc as u32, nr as u32)
        };
        let y_low = (g.o[1] + g.d[1] * t).min(g.o[1] + g.d[1] * t_exit);
        if y_low <= node_max {
            if m > 0 {
                m -= 1;
                continue;
            }
            stats.tests += 1;
            let (cu, ru) = (c as u32, r as u32);
            let (h, seg) = (f.h.cell_corners(cu, ru), g.in_cell(cu, ru, t, t_exit));
            let s = if t >= recon.plane_beyond {
                hit_plane(h, &seg)
            } else {
                hit_cell(recon.kind, h, &seg)
            };
            if let Some(s) = s {
                return Some(Hit {
                    t: t + s,
                    c: cu,
                    r: ru,
                });
            }
        }
        if t_exit >= t_end {
            return None;
        }
        // Skip the node: into the neighbour across the exit face, staying within the node's
        // span on the other axis.
        let span = (1i64 << m) - 1;
        let p = g.at(t_exit);
        if t_x <= t_z {
            c = if step_x > 0 {
                (nc + 1) << m
            } else {
                (nc << m) - 1
            };
            r = (p[2].floor() as i64)
                .clamp(nr << m, (nr << m) + span)
                .min(cells_z - 1);
        } else {
            r = if step_z > 0 {
                (nr + 1) << m
            } else {
                (nr << m) - 1
            };
            c = (p[0].floor() as i64)
                .clamp(nc << m, (nc << m) + span)
                .min(cells_x - 1);
        }
        t = t_exit;
        m = (m + 1).min(top);
    }
}
