//! `coherence`: vertical ray coherence along image columns (Lee & Shin 1997; the Comanche
//! voxel-space renderers). Rays of a column are cast bottom to top; each starts where the ray
//! below it stopped, at the same horizontal (footprint) distance, and once a ray misses, the
//! rays above it are taken to miss too.
//!
//! Both shortcuts are exact only when a column's rays share one vertical plane, i.e. when the
//! camera is level (pitch 0): then a higher ray meets the terrain no nearer (in footprint
//! distance) than the ray below. With a pitched camera the planes tilt and the method can
//! start past a hit or give up too early — its known error, kept as it is and measured against
//! the reference (`crates/cast/tests/coherence_error.rs`), never hidden.

use hc_field::Sample;

use crate::methods::naive::cast_dda;
use crate::params::Recon;
use crate::traverse::{CastField, GridRay, Hit, RayStats};

/// State carried up one image column.
#[derive(Clone, Copy, Debug, Default)]
pub struct Column {
    /// Footprint distance (world units, horizontal) of the last hit, or `None` before any.
    footprint: Option<f32>,
    /// A ray below missed: everything above is sky.
    gave_up: bool,
}

/// Casts the next ray up a column (`g` is the ray of the pixel above the previous one).
#[inline]
pub fn cast_coherent<S: Sample>(
    f: &CastField<'_, S>,
    recon: impl Into<Recon>,
    g: &GridRay<f32>,
    col: &mut Column,
    stats: &mut RayStats,
) -> Option<Hit> {
    if col.gave_up {
        return None;
    }
    // Horizontal speed of the ray in world units per unit t.
    let horiz = ((g.d[0] * f.cell).powi(2) + (g.d[2] * f.cell).powi(2)).sqrt();
    let t_from = match col.footprint {
        Some(fp) if horiz > 0.0 => fp / horiz,
        _ => 0.0,
    };
    let hit = cast_dda(f, recon, g, t_from, stats);
    match &hit {
        Some(h) => col.footprint = Some(h.t * horiz),
        None => col.gave_up = true,
    }
    hit
}
