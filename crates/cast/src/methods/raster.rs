//! `raster` (the paper) and `hybrid`: start each primary ray at the distance buffer's
//! `t_start` (paper section 6.4, Eq. 2: `origin = camera + direction * dist`), then walk the
//! rest cell by cell (`raster`; through the max mipmap after [`CELLS_BEFORE_MIPMAP`] cells,
//! past the paper) or through the max mipmap from the start (`hybrid`). [`BYPASS`] pixels are not
//! cast at all; [`INSIDE`] pixels start at 0.

use hc_field::Sample;

use crate::distance::{BYPASS, INSIDE};
use crate::methods::naive::test_cell;
use crate::methods::quadtree::walk_from;
use crate::params::Recon;
use crate::traverse::{CastField, Dda, GridRay, Hit, RayStats};

/// `t` to start from for a distance-buffer value, or `None` for BYPASS.
#[inline(always)]
pub fn start_of(v: f32) -> Option<f32> {
    if v == BYPASS {
        None
    } else if v == INSIDE {
        Some(0.0)
    } else {
        Some(v)
    }
}

/// Cells `raster` walks one by one from `t_start` before the rest of a ray that has not hit
/// goes through the max mipmap: most rays hit within a few cells of their start (the distance
/// buffer's point), where the DDA is the cheapest walk, but rays that graze the bounding
/// volume walk tens of cells, where the mipmap skips whole nodes (measured: see
/// docs/casting.md, "Kernels").
pub const CELLS_BEFORE_MIPMAP: u32 = 16;

/// The mipmap level the rest of such a ray's walk begins at: its own cell, climbing a level
/// with every node skipped (the ray is still close to the surface).
pub const MIPMAP_FROM_LEVEL: usize = 0;

/// The mipmap level `hybrid`'s walk begins at for a ray that starts past the eye: a start from
/// a distance buffer lies on the bounding volume, just above the surface, where the walk from
/// the root would descend through every node above the start's (the ray is below each one's
/// maximum there) to reach one it can skip. Begun at this level it climbs a level with every
/// node it skips instead. Measured on the 4096^2 race camera (tiles source, 800x600): cells
/// visited a ray from the root / from level 0, 2, 4, 6: at bound level 3 23.3 / 13.4, 13.5,
/// 15.3, 17.3; level 6 30.0 / 24.6, 23.1, 22.7, 24.0; level 9 34.6 / 33.2, 31.3, 29.8, 29.3.
/// The hit is the same from any level (the walk is exact); only the path to it changes.
pub const HYBRID_FROM_LEVEL: usize = 4;

/// The level `hybrid`'s walk from `t_start` begins at, for a field of `top` mipmap levels:
/// [`HYBRID_FROM_LEVEL`] past the eye, the root from the eye (where the ray may be far above
/// everything). The packets' walk begins at the same level (`packet::kernel`).
#[inline(always)]
pub fn hybrid_from_level(t_start: f32, top: usize) -> usize {
    if t_start > 0.0 {
        HYBRID_FROM_LEVEL.min(top)
    } else {
        top
    }
}

/// `raster`: DDA from `t_start` (paper section 6.4), through the max mipmap after
/// [`CELLS_BEFORE_MIPMAP`] cells.
#[inline]
pub fn cast_raster<S: Sample>(
    f: &CastField<'_, S>,
    recon: impl Into<Recon>,
    g: &GridRay<f32>,
    dist: f32,
    stats: &mut RayStats,
) -> Option<Hit> {
    let recon: Recon = recon.into();
    let (t0, t1) = f.clip(g, start_of(dist)?)?;
    let mut dda = Dda::new(g, t0, t1, f.h.width() - 1, f.h.depth() - 1);
    for _ in 0..CELLS_BEFORE_MIPMAP {
        let (c, r, ta, tb) = dda.next()?;
        if let Some(hit) = test_cell(f, recon, g, c, r, ta, tb, stats) {
            return Some(hit);
        }
    }
    walk_from(f, recon, g, dda.next_start()?, MIPMAP_FROM_LEVEL, stats)
}

/// `hybrid`: max-mipmap traversal from `t_start`, begun at [`hybrid_from_level`].
#[inline]
pub fn cast_hybrid<S: Sample>(
    f: &CastField<'_, S>,
    recon: impl Into<Recon>,
    g: &GridRay<f32>,
    dist: f32,
    stats: &mut RayStats,
) -> Option<Hit> {
    let t = start_of(dist)?;
    walk_from(
        f,
        recon.into(),
        g,
        t,
        hybrid_from_level(t, f.mips.len()),
        stats,
    )
}
