//! `quadtree`: hierarchical traversal of the per-cell max mipmap — maximum mipmaps (Tevs,
//! Ihrke & Seidel 2008), the height-field quadtree of Cohen & Shaked (1993).
//!
//! The walk (`traverse::NodeWalk`) keeps the current cell `(c, r)` as integers and a level
//! `m`; the node at level `m` is `(c >> m, r >> m)`. If the ray's lowest point over the node's
//! span is above the node's maximum, the node is skipped: `t` moves to where the ray leaves it,
//! the cell becomes the neighbour across the exit face, and the walk goes up a level.
//! Otherwise it goes down a level, and at level 0 it runs the exact surface test on the cell.

use hc_field::{Sample, cell_max};

use crate::methods::naive::surface_hit;
use crate::params::Recon;
use crate::traverse::{CastField, GridRay, Hit, NodeWalk, RayStats};

/// First hit of `g` from `t_from`, by max-mipmap traversal.
#[inline]
pub fn cast_quadtree<S: Sample>(
    f: &CastField<'_, S>,
    recon: impl Into<Recon>,
    g: &GridRay<f32>,
    t_from: f32,
    stats: &mut RayStats,
) -> Option<Hit> {
    walk_from(f, recon.into(), g, t_from, f.mips.len(), stats)
}

/// Whether anything hides the end of `g` — a shadow ray's origin just above the surface: the
/// same walk as [`cast_quadtree`], begun in the origin's own cell (level 0) instead of the
/// root. A ray that starts on the surface is inside every node above its cell, so a walk from
/// the root would descend the whole pyramid only to reach the cell it started in; from the
/// cell it climbs a level with every node it skips. The verdict is exact either way (every
/// cell the ray dips into is tested); only rounding of where the segments begin can differ.
#[inline]
pub fn occluded<S: Sample>(
    f: &CastField<'_, S>,
    recon: Recon,
    g: &GridRay<f32>,
    stats: &mut RayStats,
) -> bool {
    walk_from(f, recon, g, 0.0, 0, stats).is_some()
}

/// The max-mipmap walk from `t_from`, begun at level `start`.
#[inline(always)]
pub(crate) fn walk_from<S: Sample>(
    f: &CastField<'_, S>,
    recon: Recon,
    g: &GridRay<f32>,
    t_from: f32,
    start: usize,
    stats: &mut RayStats,
) -> Option<Hit> {
    let (t0, t_end) = f.clip(g, t_from)?;
    let (w, d) = (f.h.width(), f.h.depth());
    let mut walk = NodeWalk::new(g, t0, i64::from(w - 1), i64::from(d - 1), f.mips.len());
    walk.m = start.min(f.mips.len());
    loop {
        if walk.done(t_end) {
            return None;
        }
        stats.cells += 1;
        let node = walk.node(g, t_end);
        let (m, t, t_exit) = (walk.m, walk.t, node.t_exit);
        let node_max = if m == 0 {
            cell_max(&f.h, walk.c as u32, walk.r as u32)
        } else {
            f.mips[m - 1].get(node.nc as u32, node.nr as u32)
        };
        let y_low = (g.o[1] + g.d[1] * t).min(g.o[1] + g.d[1] * t_exit);
        if y_low <= node_max {
            if m > 0 {
                walk.m -= 1;
                continue;
            }
            stats.tests += 1;
            let (cu, ru) = (walk.c as u32, walk.r as u32);
            let (h, seg) = (f.h.cell_corners(cu, ru), g.in_cell(cu, ru, t, t_exit));
            if let Some(s) = surface_hit(recon, h, &seg, t) {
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
        walk.skip(g, &node);
    }
}
