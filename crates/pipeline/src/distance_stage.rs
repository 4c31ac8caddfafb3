//! Distance stages that run on the CPU: the `cpu` source (exact entry into the closed
//! bounding volume of a pyramid level, the CPU twin of the GPU module's depth pass) and the
//! `exact` source of the `oracle` method.

use hc_cast::distance::{fill_cpu_rows, margin};
use hc_cast::{
    AnyField, BYPASS, BoundLevel, DistanceBuffer, Effects, Frame, Method, RayStats, RenderParams,
    Shading, with_field,
};
use hc_field::{CellMipmap, HeightField, MaxPyramid};
use hc_jobs::{JobError, JobLog, JobSystem};

use crate::stages::{DistanceStage, StageError};
use crate::view::View;
use crate::workspace::DistanceDetail;

/// The `cpu` distance source over every level of a pyramid; a frame's view picks the level.
/// Levels are opened on first use (opening one reads its highest vertex once).
///
/// By default it runs on the calling thread — in the pipeline, the GPU/display thread, where
/// the GPU module will run. [`CpuDistanceStage::with_threads`] gives it a pool of its own
/// (`distance-i` threads, bands of rows as jobs), for sequential runs or for machines with
/// cores to spare.
pub struct CpuDistanceStage<'a> {
    pyramid: &'a MaxPyramid,
    cell: f32,
    h_min: f32,
    margin_scale: f32,
    levels: Vec<Option<BoundLevel<'a>>>,
    pool: Option<Pool>,
}

/// The optional thread pool and its reusable bands.
struct Pool {
    jobs: JobSystem,
    log: JobLog,
    bands: Vec<Band>,
    /// The viewport the bands are laid out for.
    size: (u32, u32),
}

/// Rows `y0..y0 + rows` of a frame, computed into the band's own buffer.
struct Band {
    y0: u32,
    t: Vec<f32>,
}

/// Rows per band: small enough to balance two to a few threads, large enough that a band is
/// worth a job.
const BAND_ROWS: u32 = 8;

/// A view asks for a bounding level the pyramid lacks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("no pyramid level {level} (levels 1..={levels} exist)")]
pub struct NoLevel {
    /// The level asked for.
    pub level: usize,
    /// The pyramid's levels.
    pub levels: usize,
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
            pool: None,
        }
    }

    /// Runs the fill on `threads` threads of its own (1: on the calling thread).
    pub fn with_threads(mut self, threads: usize) -> Result<Self, JobError> {
        self.pool = if threads > 1 {
            Some(Pool {
                jobs: JobSystem::new("distance", threads)?,
                log: JobLog::default(),
                bands: Vec::new(),
                size: (0, 0),
            })
        } else {
            None
        };
        Ok(self)
    }

    /// The number of threads the fill runs on.
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.jobs.threads())
    }

    /// The bounding level `level`, opened if needed.
    fn bound(&mut self, level: usize) -> Result<&BoundLevel<'a>, StageError> {
        let slot = self
            .levels
            .get_mut(level)
            .filter(|_| level >= 1)
            .ok_or(NoLevel {
                level,
                levels: self.pyramid.len(),
            })?;
        if slot.is_none() {
            *slot = BoundLevel::new(self.pyramid, level, self.cell, self.h_min);
        }
        slot.as_ref().ok_or_else(|| {
            NoLevel {
                level,
                levels: self.pyramid.len(),
            }
            .into()
        })
    }
}

impl DistanceStage for CpuDistanceStage<'_> {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn fill(&mut self, view: &View, out: &mut DistanceBuffer) -> Result<(), StageError> {
        let scale = self.margin_scale;
        self.bound(view.level)?;
        let (levels, pool) = (&self.levels, &mut self.pool);
        let Some(bound) = levels.get(view.level).and_then(Option::as_ref) else {
            return Err(NoLevel {
                level: view.level,
                levels: self.pyramid.len(),
            }
            .into());
        };
        let cam = &view.camera;
        let Some(pool) = pool else {
            fill_cpu_rows(&mut out.t, 0, cam, bound, scale);
            return Ok(());
        };
        let (w, h) = (cam.width, cam.height);
        if pool.size != (w, h) {
            pool.size = (w, h);
            pool.bands = (0..h.div_ceil(BAND_ROWS))
                .map(|b| {
                    let y0 = b * BAND_ROWS;
                    Band {
                        y0,
                        t: vec![0.0; (w * BAND_ROWS.min(h - y0)) as usize],
                    }
                })
                .collect();
        }
        pool.jobs.run(&mut pool.bands, &mut pool.log, |_, band| {
            fill_cpu_rows(&mut band.t, band.y0, cam, bound, scale);
        })?;
        for band in &pool.bands {
            let i = (band.y0 * w) as usize;
            out.t[i..i + band.t.len()].copy_from_slice(&band.t);
        }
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
                kernel: hc_cast::Kernel::Auto,
                objects: None,
            };
            let mut work = RayStats::default();
            let exact = &mut self.scratch;
            exact.clear();
            let rays = frame.rays.f32();
            for py in 0..cam.height {
                for px in 0..cam.width {
                    let (hit, _, _) = frame.cast_ray(px, py, &rays.ray(px, py), &mut work);
                    exact.push(hit.map_or(BYPASS, |h| (h.t - margin(h.t, cell)).max(0.0)));
                }
            }
            out.t.copy_from_slice(exact);
        });
        Ok(())
    }
}

/// The GPU module as the distance stage (`vulkan`): level and camera from each frame's view.
pub struct VulkanStage<'a> {
    /// The module.
    pub module: hc_gpu::VulkanDistance<'a>,
}

impl DistanceStage for VulkanStage<'_> {
    fn name(&self) -> &'static str {
        "vulkan"
    }
    fn fill(&mut self, view: &View, out: &mut DistanceBuffer) -> Result<(), StageError> {
        self.module.fill(&view.camera, view.level, out)?;
        Ok(())
    }
    fn submit(&mut self, view: &View) -> Result<(), StageError> {
        self.module.submit(&view.camera, view.level)?;
        Ok(())
    }
    fn collect(&mut self, _view: &View, out: &mut DistanceBuffer) -> Result<(), StageError> {
        self.module.collect(out)?;
        Ok(())
    }
    fn detail(&self) -> DistanceDetail {
        // The terrain's frame and the objects' proxies' (zeros without objects).
        let (t, o) = (&self.module.last, &self.module.last_objects);
        DistanceDetail {
            wait_ns: ((t.wait_ms + o.wait_ms) * 1e6) as u64,
            readback_ns: ((t.readback_ms + o.readback_ms) * 1e6) as u64,
            triangles: (t.triangles + o.triangles) as u64,
        }
    }
    fn device(&self) -> Option<(&str, bool)> {
        let gpu = self.module.gpu();
        Some((gpu.name(), gpu.kind() == hc_gpu::DeviceKind::Cpu))
    }
}
