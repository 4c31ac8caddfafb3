//! The safety margin subtracted from a rasterized distance, derived (not guessed).

use crate::twin::DepthMode;

/// The safety margin subtracted from a rasterized distance: `rel * t + abs + quad * t^2`.
///
/// Derivation (f32 everywhere on the device; `u = 2^-24`, the unit roundoff):
/// - the entry of a ray into the mesh's triangles, computed exactly, is what the `cpu` source
///   computes; its own rounding is covered by the `cpu` margin `1e-5 t + 0.01 cell`, kept;
/// - vertex positions are stored relative to the mesh's origin, rounded once: `|dp| <= u R`
///   with `R` the largest coordinate magnitude of the mesh;
/// - `clip = clip_from_mesh * p` sums four products of magnitude up to `R + E` (`E` the eye's
///   distance from the origin, which the matrix's translation carries): view depth is off by
///   at most about `4 u (R + E)`, absolute;
/// - the rasterizer interpolates `z/w` over the triangle in f32 and stores it in D32_SFLOAT:
///   a few `u` relative to the depth (reverse-Z keeps the relative precision of a float at
///   every distance, since `depth = near / z`); inverting (one division) and scaling by the
///   ray's length add three more roundings: `8 u` relative in all, rounded up to `16 u`;
/// - Eq. 1 stores `far (z - near) / (z (far - near))`: near 1 a step of `u` in depth is a step
///   of `u z^2 / near` in `z`. The stored depth is off by the same few `u` as above (the
///   vertex's `z/w` rounded once, the rasterizer's plane evaluation near 1 a few more), so its
///   margin needs `quad = 16 u / near`, the same 16-`u` budget — the precision loss the paper's
///   conversion suffers, measured by `bench`. (A budget of 4 `u` was tried first: `bench`
///   found 65 pixels past their hit at far/near 1e7 on the Puget Sound DEM, grazing surfaces
///   11 km away starting 60 m late, about 4.5 `u` of depth.)
///
/// Sum: `rel = 1e-5 + 16 u`, `abs = 0.01 cell + 8 u (R + E)` (twice the estimate), and `quad`
/// as above for Eq. 1, 0 for reverse-Z; `margin_scale` multiplies all three. Tested at far /
/// near ratios up to 1e7 (`tests/precision.rs`, on a generated terrain and the Puget Sound
/// DEM).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margin {
    /// Relative to the distance.
    pub rel: f32,
    /// Absolute (world units).
    pub abs: f32,
    /// Quadratic in the distance (Eq. 1 only).
    pub quad: f32,
}

const U: f64 = 1.0 / 16_777_216.0;

impl Margin {
    /// The derived margin for a field of cell size `cell`, a mesh whose coordinates reach
    /// `r_mesh`, an eye `e_eye` from the mesh's origin, depth `mode`, times `scale` (>= 1).
    pub fn derive(cell: f64, r_mesh: f64, e_eye: f64, mode: DepthMode, scale: f64) -> Margin {
        let s = scale.max(1.0);
        let quad = match mode {
            DepthMode::ReverseZ { .. } => 0.0,
            DepthMode::Eq1 { near, .. } => 16.0 * U / near,
        };
        Margin {
            rel: (s * (1e-5 + 16.0 * U)) as f32,
            abs: (s * (0.01 * cell + 8.0 * U * (r_mesh + e_eye))) as f32,
            quad: (s * quad) as f32,
        }
    }
}
