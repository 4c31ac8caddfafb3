//! Distance stages that run on the CPU: the `cpu` source (exact entry into the closed
//! bounding volume of a pyramid level, the CPU twin of the GPU module's depth pass) and the
//! `exact` source of the `oracle` method.

use hc_cast::distance::{fill_cpu_scaled, margin};
use hc_cast::{
    AnyField, BYPASS, BoundLevel, DistanceBuffer, Effects, Frame, Method, RayStats, RenderParams,
    Shading, with_field,
};
use hc_field::{CellMipmap, HeightField, MaxPyramid};

use crate::stages::{DistanceStage, StageError};
use crate::view::View;

/// The `cpu` distance source over every level of a pyramid; a frame's view picks the level.
/// Levels are opened on first use (opening one reads its highest vertex once).
pub struct CpuDistanceStage<'a> {
    pyramid: &'a MaxPyramid,
    cell: f32,
    h_min: f32,
    margin_scale: f32,
    levels: Vec<Option<BoundLevel<'a>>>,
}

impl<'a> CpuDistanceStage<'a> {
    /// The source for a field with cell size `cell` and lowest height `h_min`, with the
    /// derived margin multiplied by `margin_scale` (at least 1).
    pub fn new(pyramid: &'a MaxPyramid, cell: f32, h_min: f32, margin_scale: f32) -> Self {
        CpuDistanceStage {
            pyramid,
            cell,
            h_min,
            margin_scale: margin_scale.max(1.0),
            levels: (0..=pyramid.len()).map(|_| None).collect(),
        }
    }

    /// The bounding level `level`, opened if needed.
    fn bound(&mut self, level: usize) -> Result<&BoundLevel<'a>, StageError> {
        let slot = self
            .levels
            .get_mut(level)
            .filter(|_| level >= 1)
            .ok_or_else(|| {
                format!(
                    "no pyramid level {level} (levels 1..={} exist)",
                    self.pyramid.len()
                )
            })?;
        if slot.is_none() {
            *slot = BoundLevel::new(self.pyramid, level, self.cell, self.h_min);
        }
        slot.as_ref()
            .ok_or_else(|| format!("no pyramid level {level}").into())
    }
}

impl DistanceStage for CpuDistanceStage<'_> {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn fill(&mut self, view: &View, out: &mut DistanceBuffer) -> Result<(), StageError> {
        let scale = self.margin_scale;
        let bound = self.bound(view.level)?;
        fill_cpu_scaled(out, &view.camera, bound, scale);
        Ok(())
    }
}

/// The `oracle` method's distance buffer: each pixel's exact hit (by a `hybrid` pass from the
/// `cpu` source's buffer, on this thread) less the margin; misses BYPASS. What it costs is the
/// distance stage's, so the cast stage's time is the floor the method measures.
pub struct ExactDistance<'a> {
    inner: CpuDistanceStage<'a>,
    field: AnyField<'a>,
    cell: f32,
    params: RenderParams,
    shading: Shading,
    /// The exact starts of a frame, kept between frames.
    scratch: Vec<f32>,
}

impl<'a> ExactDistance<'a> {
    /// The exact source for `field`, its mipmap and pyramid, casting with `params`'
    /// reconstruction (so that the hit is the one the cast stage will find).
    pub fn new(
        field: &'a HeightField,
        mipmap: &'a CellMipmap,
        pyramid: &'a MaxPyramid,
        params: RenderParams,
    ) -> Self {
        let (h_min, h_max) = field.height_range();
        ExactDistance {
            inner: CpuDistanceStage::new(pyramid, field.cell() as f32, h_min, params.margin_scale),
            field: AnyField::new(field, mipmap),
            cell: field.cell() as f32,
            params,
            shading: Shading::for_range(h_min, h_max),
            scratch: Vec::new(),
        }
    }
}

impl DistanceStage for ExactDistance<'_> {
    fn name(&self) -> &'static str {
        "exact"
    }
    fn fill(&mut self, view: &View, out: &mut DistanceBuffer) -> Result<(), StageError> {
        self.inner.fill(view, out)?;
        let cam = &view.camera;
        let surface = self
            .params
            .recon(view.surface, cam.fov_y, cam.height, self.cell);
        let cell = self.cell;
        with_field!(&self.field, f => {
            let starts = &*out;
            let frame = Frame {
                field: f,
                cam,
                method: Method::Hybrid,
                surface,
                dist: Some(starts),
                shading: self.shading,
                rays: cam.rays(),
                effects: Effects::BASIC,
                drape: None,
                shadow_mask: None,
            };
            let mut work = RayStats::default();
            let exact = &mut self.scratch;
            exact.clear();
            for py in 0..cam.height {
                for px in 0..cam.width {
                    let (hit, _, _) = frame.cast(px, py, &mut work);
                    exact.push(hit.map_or(BYPASS, |h| (h.t - margin(h.t, cell)).max(0.0)));
                }
            }
            out.t.copy_from_slice(exact);
        });
        Ok(())
    }
}
