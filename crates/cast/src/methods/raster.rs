//! `raster` (the paper) and `hybrid`: start each primary ray at the distance buffer's
//! `t_start` (paper section 6.4, Eq. 2: `origin = camera + direction * dist`), then walk the
//! rest cell by cell (`raster`) or through the max mipmap (`hybrid`). [`BYPASS`] pixels are not
//! cast at all; [`INSIDE`] pixels start at 0.

use hc_field::Sample;

use crate::distance::{BYPASS, INSIDE};
use crate::methods::{naive::cast_dda, quadtree::cast_quadtree};
use crate::params::Recon;
use crate::traverse::{CastField, GridRay, Hit, RayStats};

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

/// `raster`: DDA from `t_start`.
#[inline]
pub fn cast_raster<S: Sample>(
    f: &CastField<'_, S>,
    recon: impl Into<Recon>,
    g: &GridRay<f32>,
    dist: f32,
    stats: &mut RayStats,
) -> Option<Hit> {
    cast_dda(f, recon, g, start_of(dist)?, stats)
}

/// `hybrid`: max-mipmap traversal from `t_start`.
#[inline]
pub fn cast_hybrid<S: Sample>(
    f: &CastField<'_, S>,
    recon: impl Into<Recon>,
    g: &GridRay<f32>,
    dist: f32,
    stats: &mut RayStats,
) -> Option<Hit> {
    cast_quadtree(f, recon, g, start_of(dist)?, stats)
}
