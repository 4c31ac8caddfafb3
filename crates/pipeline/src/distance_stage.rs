//! Distance stages that run on the CPU: the `cpu` source (exact entry into the closed
//! bounding volume of a pyramid level, the CPU twin of the GPU module's depth pass) and the
//! `exact` source of the `oracle` method.

use hc_cast::distance::{fill_cpu_rows, margin};
use hc_cast::{
    AnyField, BYPASS, Bounds, DistanceBuffer, Effects, Frame, Method, RayStats, RenderParams,
    Shading, with_field,
};
use hc_field::{CellMipmap, HeightField, MaxPyramid, Tin};
use hc_jobs::{JobError, JobLog, JobSystem};

use crate::stages::{DistanceStage, StageError};
use crate::view::View;
use crate::workspace::DistanceDetail;

/// The `cpu` distance source over every level of a pyramid and every TIN of the pack; a
/// frame's view picks the volume ([`View::bound`] and [`View::level`]). Volumes are opened on
/// first use ([`Bounds`]).
///
/// By default it runs on the calling thread — in the pipeline, the GPU/display thread, where
/// the GPU module will run. [`CpuDistanceStage::with_threads`] gives it a pool of its own
/// (`distance-i` threads, bands of rows as jobs), for sequential runs or for machines with
/// cores to spare.
pub struct CpuDistanceStage<'a> {
    margin_scale: f32,
    bounds: Bounds<'a>,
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

impl<'a> CpuDistanceStage<'a> {
    /// The source for a field with cell size `cell` and lowest height `h_min`, with the
    /// derived margin multiplied by `margin_scale` (at least 1).
    pub fn new(pyramid: &'a MaxPyramid, cell: f32, h_min: f32, margin_scale: f32) -> Self {
        Self::with_tins(pyramid, &[], cell, h_min, margin_scale)
    }

    /// [`CpuDistanceStage::new`] with the pack's conservative TINs too.
    pub fn with_tins(
        pyramid: &'a MaxPyramid,
        tins: &'a [Tin],
        cell: f32,
        h_min: f32,
        margin_scale: f32,
    ) -> Self {
        CpuDistanceStage {
            margin_scale: margin_scale.max(1.0),
            bounds: Bounds::new(pyramid, tins, cell, h_min),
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
}

impl DistanceStage for CpuDistanceStage<'_> {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn fill(&mut self, view: &View, out: &mut DistanceBuffer) -> Result<(), StageError> {
        let scale = self.margin_scale;
        let bound = self.bounds.get(view.bound_sel(), &view.camera)?;
        let pool = &mut self.pool;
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
        tins: &'a [Tin],
        params: RenderParams,
    ) -> Self {
        let (h_min, h_max) = field.height_range();
        ExactDistance {
            inner: CpuDistanceStage::with_tins(
                pyramid,
                tins,
                field.cell() as f32,
                h_min,
                params.margin_scale,
            ),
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
            let eye = frame.eye(&rays);
            for py in 0..cam.height {
                for px in 0..cam.width {
                    let g = eye.toward(glam::Vec3::from_array(rays.dir(px, py)), f.cell);
                    let (hit, _, _) = frame.cast_ray(px, py, g, &mut work);
                    exact.push(hit.map_or(BYPASS, |h| (h.t - margin(h.t, cell)).max(0.0)));
                }
            }
            out.t.copy_from_slice(exact);
        });
        Ok(())
    }
}

/// The `tiles` source as the distance stage: nothing to do before the casts — it marks the
/// buffer (`DistanceBuffer::in_tiles`) with the frame's pyramid level, and each casting job
/// rasterizes its tile's starts from it ([`hc_cast::TileRaster`], `TileCaster::with_pyramid`).
/// Frames over another kind of volume take another source.
#[derive(Clone, Copy, Debug, Default)]
pub struct TilesStage;

impl DistanceStage for TilesStage {
    fn name(&self) -> &'static str {
        "tiles"
    }
    fn fill(&mut self, view: &View, out: &mut DistanceBuffer) -> Result<(), StageError> {
        let sel = view.bound_sel();
        if sel.kind != hc_cast::BoundKind::Pyramid {
            return Err(format!("the tiles source draws pyramid levels, not {sel}").into());
        }
        out.in_tiles = Some(sel.level);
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
        self.module.fill(&view.camera, view.bound_sel(), out)?;
        Ok(())
    }
    fn submit(&mut self, view: &View) -> Result<(), StageError> {
        self.module.submit(&view.camera, view.bound_sel())?;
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
            ..DistanceDetail::default()
        }
    }
    fn device(&self) -> Option<(&str, bool)> {
        let gpu = self.module.gpu();
        Some((gpu.name(), gpu.kind() == hc_gpu::DeviceKind::Cpu))
    }
}
