//! Shading: surface normals from the bilinear patch, a sun, an elevation colour ramp, and a
//! sky gradient for rays that hit nothing. Only what a frame asks for is computed.

use glam::Vec3;
use hc_field::Sample;

use crate::traverse::{CastField, GridRay, Hit};

/// How to colour a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Unit vector towards the sun.
    pub sun: Vec3,
    /// Light that reaches faces turned away from the sun (0..1).
    pub ambient: f32,
    /// Heights mapped to the bottom and top of the colour ramp.
    pub ramp: (f32, f32),
    /// Heights at or below this are water (when the field reaches sea level).
    pub sea_level: Option<f32>,
}

impl Shading {
    /// Sun from the south-east (+x, +z) and 37 degrees up, ramp over the field's height range,
    /// water at sea level when the field has any.
    pub fn for_range(h_min: f32, h_max: f32) -> Self {
        Shading {
            sun: Vec3::new(0.45, 0.6, 0.66).normalize(),
            ambient: 0.25,
            ramp: (h_min.max(0.0).min(h_max), h_max.max(h_min + 1.0)),
            sea_level: (h_min <= 0.0 && h_max > 0.0).then_some(0.0),
        }
    }
}

/// Linear-light colour ramp: water-level greens, through browns and greys, to snow.
fn ramp(x: f32) -> Vec3 {
    const STOPS: [(f32, [f32; 3]); 5] = [
        (0.0, [0.10, 0.22, 0.08]),
        (0.3, [0.22, 0.30, 0.10]),
        (0.6, [0.30, 0.22, 0.14]),
        (0.85, [0.35, 0.33, 0.32]),
        (1.0, [0.85, 0.87, 0.90]),
    ];
    let x = x.clamp(0.0, 1.0);
    for w in STOPS.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if x <= b {
            let k = (x - a) / (b - a);
            return Vec3::from(ca).lerp(Vec3::from(cb), k);
        }
    }
    Vec3::from(STOPS[4].1)
}

/// Sky colour for a ray direction (linear light).
pub fn sky(d: Vec3) -> Vec3 {
    let k = d.y.clamp(0.0, 1.0).sqrt();
    Vec3::new(0.60, 0.72, 0.85).lerp(Vec3::new(0.18, 0.32, 0.62), k)
}

/// World-space unit normal of the bilinear patch of the hit's cell at the hit point.
pub fn normal<S: Sample>(f: &CastField<'_, S>, g: &GridRay<f32>, hit: &Hit) -> Vec3 {
    let h = f.h.cell_corners(hit.c, hit.r);
    let p = g.at(hit.t);
    let (u, v) = ((p[0] - hit.c as f32).clamp(0.0, 1.0), (p[2] - hit.r as f32).clamp(0.0, 1.0));
    let (b, c, e) = (h[1] - h[0], h[2] - h[0], h[0] - h[1] - h[2] + h[3]);
    // dy/dx and dy/dz in world units (grid units are cells).
    let (dx, dz) = ((b + e * v) / f.cell, (c + e * u) / f.cell);
    Vec3::new(-dx, 1.0, -dz).normalize()
}

/// Colour of a hit (linear light).
pub fn shade_hit<S: Sample>(f: &CastField<'_, S>, s: &Shading, g: &GridRay<f32>, hit: &Hit) -> Vec3 {
    let n = normal(f, g, hit);
    let y = g.o[1] + g.d[1] * hit.t;
    if s.sea_level.is_some_and(|sea| y <= sea + 0.05) {
        return Vec3::new(0.03, 0.09, 0.16) * (0.6 + 0.4 * s.sun.y);
    }
    let albedo = ramp((y - s.ramp.0) / (s.ramp.1 - s.ramp.0));
    albedo * (s.ambient + (1.0 - s.ambient) * n.dot(s.sun).max(0.0))
}

/// Linear light to an 8-bit sRGB channel, exactly (slow: `powf`).
pub fn to_srgb8_exact(x: f32) -> u8 {
    let x = x.clamp(0.0, 1.0);
    let c = if x <= 0.003_130_8 { x * 12.92 } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 };
    (c * 255.0 + 0.5) as u8
}

const SRGB_LUT_BITS: u32 = 12;

/// Linear light to an 8-bit sRGB channel through a 4096-entry table (three `powf` a pixel
/// cost as much as casting a short ray). Within one step of [`to_srgb8_exact`].
#[inline]
pub fn to_srgb8(x: f32) -> u8 {
    static LUT: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    let lut = LUT.get_or_init(|| {
        let n = 1usize << SRGB_LUT_BITS;
        (0..n).map(|i| to_srgb8_exact((i as f32 + 0.5) / n as f32)).collect()
    });
    let i = (x.clamp(0.0, 1.0) * ((1u32 << SRGB_LUT_BITS) as f32 - 1.0)) as usize;
    lut[i]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_table_is_within_one_step() {
        for i in 0..=10000 {
            let x = i as f32 / 10000.0;
            assert!(to_srgb8(x).abs_diff(to_srgb8_exact(x)) <= 1, "{x}");
        }
    }
}
