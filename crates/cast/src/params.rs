//! Render profiles: how to trade accuracy for time, as named presets from `exact` to `fast`
//! (mirrored by `profiles/*.toml`, which a test keeps equal to these).

use serde::{Deserialize, Serialize};

use crate::surface::SurfaceKind;

/// Parameters of a render that change its cost and, for some, its accuracy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderParams {
    /// Name of the preset.
    pub name: String,
    /// Pyramid level of the bounding volume (`0` = choose from the field size:
    /// [`RenderParams::level_for`]). Finer levels start rays closer to their hits but cost the
    /// distance stage more; never changes the image.
    pub level: usize,
    /// Reconstruction level of detail (paper section 6.4): cells farther than this many times
    /// the distance at which one cell covers one pixel are intersected as flat height planes
    /// instead of bilinear patches. Infinite = always exact. Changes the image (measured, see
    /// `crates/cast/tests/lod_error.rs`); below 1 the error becomes visible.
    pub plane_beyond_px: f32,
    /// Tile size in pixels (the unit of work and of statistics). Never changes the image.
    pub tile: u32,
    /// Added to the texture mip level chosen from a pixel's footprint (log2 units): positive
    /// is blurrier and reads fewer texels, negative sharper and aliased.
    pub mip_bias: f32,
    /// Multiplier (at least 1) of the distance source's derived safety margin: larger starts
    /// rays a little earlier. Never changes the image.
    pub margin_scale: f32,
    /// Casting threads (`0` = one per core; `render --threads` overrides). Never changes the
    /// image.
    #[serde(default)]
    pub threads: usize,
    /// Shading normals (with the `normals` effect): `smooth`, the exact option (gradients at
    /// the hit cell's four samples by central differences, 12 samples, blended), or `cell`,
    /// the bilinear patch's own normal from the hit cell's four corners (a third of the reads;
    /// facets show up close), or `baked`, `smooth` from gradients `prep --normals` stored as
    /// half floats (four reads). Changes the image (measured by `heightcast bench`).
    #[serde(default)]
    pub normals: NormalSource,
}

/// Where shading normals come from (see [`RenderParams::normals`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NormalSource {
    /// Central-difference gradients at the cell's samples, interpolated: smooth across cells.
    #[default]
    Smooth,
    /// The hit cell's bilinear patch normal.
    Cell,
    /// `smooth`'s blend from gradients baked by `prep --normals` (half floats: one fetch a
    /// corner instead of four); `smooth` itself where the field has none.
    Baked,
}

impl RenderParams {
    /// Every pixel exact: bilinear patches at any distance.
    pub fn exact() -> Self {
        RenderParams {
            name: "exact".into(),
            level: 0,
            plane_beyond_px: f32::INFINITY,
            tile: 16,
            mip_bias: 0.0,
            margin_scale: 1.0,
            threads: 0,
            normals: NormalSource::Smooth,
        }
    }
    /// Height planes where a cell is a quarter of a pixel or smaller, cell normals.
    pub fn balanced() -> Self {
        RenderParams {
            name: "balanced".into(),
            level: 0,
            plane_beyond_px: 4.0,
            tile: 16,
            mip_bias: 0.0,
            margin_scale: 1.0,
            threads: 0,
            normals: NormalSource::Cell,
        }
    }
    /// Height planes from where a cell is a pixel, textures one mip level blurrier, bigger
    /// tiles, cell normals.
    pub fn fast() -> Self {
        RenderParams {
            name: "fast".into(),
            level: 0,
            plane_beyond_px: 1.0,
            tile: 32,
            mip_bias: 1.0,
            margin_scale: 1.0,
            threads: 0,
            normals: NormalSource::Cell,
        }
    }
    /// The presets, exact first.
    pub fn presets() -> [RenderParams; 3] {
        [Self::exact(), Self::balanced(), Self::fast()]
    }
    /// A preset by name.
    pub fn preset(name: &str) -> Option<Self> {
        Self::presets().into_iter().find(|p| p.name == name)
    }
    /// Checks values a file may get wrong.
    pub fn validate(&self) -> Result<(), ParamsError> {
        if self.plane_beyond_px.is_nan() || self.plane_beyond_px <= 0.0 {
            return Err(ParamsError::PlaneBeyond(self.plane_beyond_px));
        }
        if !(self.margin_scale >= 1.0 && self.margin_scale.is_finite()) {
            return Err(ParamsError::MarginScale(self.margin_scale));
        }
        if !self.mip_bias.is_finite() {
            return Err(ParamsError::MipBias(self.mip_bias));
        }
        if self.threads > 256 {
            return Err(ParamsError::Threads(self.threads));
        }
        if self.tile == 0 || self.tile > 1024 {
            return Err(ParamsError::Tile(self.tile));
        }
        Ok(())
    }
    /// The bounding level for a field of `side` samples along its longer side, with
    /// `levels` pyramid levels: the profile's own when it names one, else the level whose
    /// mesh has about 64 vertices a side (1024 -> level 4, 4096 -> 6, 8192 -> 7, 16384 -> 8),
    /// at least 1 and at most the top. Chosen from the pipelined frame rate with lavapipe on a
    /// 2-core machine with pass 2 on the host (docs/casting.md, "Default bounding level"):
    /// lavapipe's pass 1 costs about its triangles, the cast in SIMD packets pays little for a
    /// longer walk, and the frame rate is flat from about 128 vertices a side down to 32.
    pub fn level_for(&self, side: u32, levels: usize) -> usize {
        if self.level > 0 {
            return self.level; // as asked: a level the pyramid lacks is the caller's error to report
        }
        let l = f64::from(side.max(1)).log2();
        let level = (l - 6.0).round().max(1.0);
        (level as usize).min(levels.max(1))
    }
    /// The reconstruction for a frame: world distance beyond which planes are used, from the
    /// camera's vertical field of view, image height and the field's cell size.
    pub fn recon(&self, kind: SurfaceKind, fov_y: f64, height: u32, cell: f32) -> Recon {
        // One cell covers one pixel at t = cell / (2 tan(fov/2) / height).
        let one_px = f64::from(cell) * f64::from(height) / (2.0 * (fov_y * 0.5).tan());
        Recon {
            kind,
            plane_beyond: (f64::from(self.plane_beyond_px) * one_px) as f32,
        }
    }
}

/// A render profile value out of its range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ParamsError {
    /// `plane_beyond_px` not positive.
    #[error("plane_beyond_px must be positive (or inf), got {0}")]
    PlaneBeyond(f32),
    /// `margin_scale` below 1 or not finite.
    #[error("margin_scale must be at least 1 (a smaller margin could lose pixels), got {0}")]
    MarginScale(f32),
    /// `mip_bias` not finite.
    #[error("mip_bias must be finite, got {0}")]
    MipBias(f32),
    /// `threads` over 256.
    #[error("threads must be 0..256, got {0}")]
    Threads(usize),
    /// `tile` outside 1..1024.
    #[error("tile must be 1..1024, got {0}")]
    Tile(u32),
}

/// How cells are intersected along a ray: the surface, and the distance beyond which the
/// height-plane test replaces it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Recon {
    /// The surface near the camera.
    pub kind: SurfaceKind,
    /// Distance along the ray from which cells are flat planes (infinite: never).
    pub plane_beyond: f32,
}

impl From<SurfaceKind> for Recon {
    fn from(kind: SurfaceKind) -> Self {
        Recon {
            kind,
            plane_beyond: f32::INFINITY,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_levels_follow_the_measured_rule() {
        let p = RenderParams::exact();
        let got: Vec<usize> = [2, 64, 512, 1024, 2048, 4096, 8192, 16384, 65536]
            .into_iter()
            .map(|side| p.level_for(side, 20))
            .collect();
        assert_eq!(got, [1, 1, 3, 4, 5, 6, 7, 8, 10]);
        assert_eq!(p.level_for(16384, 4), 4, "at most the top level");
        assert_eq!(
            p.level_for(1000, 20),
            4,
            "rounded in log2: 1000 is about 1024"
        );
        let named = RenderParams {
            level: 2,
            ..RenderParams::exact()
        };
        assert_eq!(named.level_for(16384, 20), 2, "a profile's own level wins");
    }
}
