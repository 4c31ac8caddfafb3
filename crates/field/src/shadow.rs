//! Baked shadows: one byte per sample, 255 where the sun is seen and 0 where terrain hides it,
//! for one sun direction fixed at preprocessing (paper section 6.4: "shadows may also be
//! pre-processed"). Built by `hc_prep::bake_shadows`, stored in the pack, sampled bilinearly.

use std::sync::Arc;

use crate::grid::Store;

/// Sun direction of a baked shadow mask: compass azimuth (0 = north = -z, 90 = east = +x)
/// and elevation above the horizon, both in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sun {
    /// Degrees clockwise from north.
    pub azimuth_deg: f32,
    /// Degrees above the horizon, in (0, 90].
    pub elevation_deg: f32,
}

impl Sun {
    /// Unit vector towards the sun in world space (x east, y up, z south).
    pub fn dir(self) -> [f32; 3] {
        let (sa, ca) = self.azimuth_deg.to_radians().sin_cos();
        let (se, ce) = self.elevation_deg.to_radians().sin_cos();
        [sa * ce, se, -ca * ce]
    }
}

/// A `W x D` mask of sun visibility (255 lit .. 0 shadowed), row-major, for one [`Sun`].
#[derive(Clone)]
pub struct ShadowMask {
    width: u32,
    depth: u32,
    sun: Sun,
    lit: Store<u8>,
}

impl ShadowMask {
    /// A mask from row-major bytes.
    ///
    /// # Panics
    /// If `lit.len() != width * depth`.
    pub fn new(width: u32, depth: u32, sun: Sun, lit: Vec<u8>) -> Self {
        assert_eq!(lit.len(), width as usize * depth as usize);
        ShadowMask {
            width,
            depth,
            sun,
            lit: Store::Owned(Arc::new(lit)),
        }
    }
    pub(crate) fn from_store(width: u32, depth: u32, sun: Sun, lit: Store<u8>) -> Self {
        ShadowMask {
            width,
            depth,
            sun,
            lit,
        }
    }
    /// Columns.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Rows.
    pub fn depth(&self) -> u32 {
        self.depth
    }
    /// The sun it was baked for.
    pub fn sun(&self) -> Sun {
        self.sun
    }
    /// The bytes, row-major.
    pub fn as_bytes(&self) -> &[u8] {
        self.lit.as_slice()
    }
    /// Visibility at sample `(col, row)`.
    #[inline]
    pub fn at(&self, col: u32, row: u32) -> u8 {
        self.as_bytes()[row as usize * self.width as usize + col as usize]
    }
    /// Visibility (0..1) at grid position `(x, z)`, bilinear between samples.
    pub fn sample(&self, x: f32, z: f32) -> f32 {
        let (w, d) = (self.width, self.depth);
        let x = x.clamp(0.0, (w - 1) as f32);
        let z = z.clamp(0.0, (d - 1) as f32);
        let (c, r) = (
            (x as u32).min(w.saturating_sub(2)),
            (z as u32).min(d.saturating_sub(2)),
        );
        let (fx, fz) = (x - c as f32, z - r as f32);
        let g = |c: u32, r: u32| f32::from(self.at(c.min(w - 1), r.min(d - 1))) / 255.0;
        let top = g(c, r) + (g(c + 1, r) - g(c, r)) * fx;
        let bot = g(c, r + 1) + (g(c + 1, r + 1) - g(c, r + 1)) * fx;
        top + (bot - top) * fz
    }
}
