//! Running frames for a measurement: one pack, its distance sources (the GPU module when a
//! device opened, the `cpu` source, the exact source of `oracle`), and the pipeline with a
//! null or capturing sink and an observer that keeps per-frame stage times.

use std::sync::Arc;

use anyhow::{Context, Result};
use hc_cast::{Camera, Effects, Method, RenderParams, SurfaceKind};
use hc_field::Pack;
use hc_pipeline::{
    CameraPath, Capture, CpuDistanceStage, DistanceStage, ExactDistance, Extent, FixedSource,
    FrameSource, FrameStats, NullSink, Observer, PathSource, PipelineConfig, Sink, StageError,
    Stages, TileCaster, View, VulkanStage, run_pipelined, run_sequential,
};

/// Where a run's `t_start` comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Dist {
    /// The GPU module (falls back to `Cpu` where no device opened).
    Gpu {
        /// Two-pass (default) or single-pass.
        variant: hc_gpu::Variant,
        /// Paper Eq. 1 with a finite far plane instead of reverse-Z.
        eq1: bool,
    },
    /// The `cpu` source (exact entry into the level's bounding volume, one thread).
    Cpu,
}

impl Dist {
    /// The default GPU configuration.
    pub(crate) const GPU: Dist = Dist::Gpu {
        variant: hc_gpu::Variant::TwoPass,
        eq1: false,
    };
}

/// The cameras of a run.
#[derive(Clone, Copy)]
pub(crate) enum Views<'a> {
    /// Frames along a camera path.
    Path(&'a CameraPath),
    /// One camera, repeated.
    Fixed(&'a Camera),
}

/// One run: what to render and how.
#[derive(Clone)]
pub(crate) struct Job<'a> {
    pub method: Method,
    pub params: RenderParams,
    pub level: usize,
    pub surface: SurfaceKind,
    /// Effects of every frame (the pack's texture is handed to the caster when it has one).
    pub effects: Effects,
    pub dist: Dist,
    pub views: Views<'a>,
    pub size: (u32, u32),
    pub frames: u32,
    pub threads: usize,
    pub pipelined: bool,
    /// Keep the last frame (colour and hit distances).
    pub capture: bool,
}

impl<'a> Job<'a> {
    /// `method` at bounding `level` over `views`, with the benchmark's defaults: the exact
    /// profile, bilinear patches, normals and sky, the GPU module's two-pass buffer, the plan's
    /// image size, frames and threads, sequential, nothing captured.
    pub(crate) fn new(plan: &super::Plan, method: Method, level: usize, views: Views<'a>) -> Self {
        Job {
            method,
            params: RenderParams::exact(),
            level,
            surface: SurfaceKind::Bilinear,
            effects: Effects::BASIC,
            dist: Dist::GPU,
            views,
            size: plan.image,
            frames: plan.frames,
            threads: plan.threads,
            pipelined: false,
            capture: false,
        }
    }
}

/// What a run measured. Medians leave out the first frame when there are three or more (it
/// pays for first-use uploads and cold caches).
#[derive(Clone, Debug, Default)]
pub(crate) struct Outcome {
    pub fps: f64,
    pub cast_ms: f64,
    pub distance_ms: f64,
    /// Median of distance + cast per frame (the work of one frame, stages not overlapped).
    pub frame_ms: f64,
    pub cells_per_ray: f64,
    pub hits: u64,
    /// Which distance source ran.
    pub source: &'static str,
    /// The GPU module's last frame, when it ran.
    pub gpu: Option<hc_gpu::FrameTiming>,
    pub capture: Option<Capture>,
}

/// A pack and its distance sources.
pub(crate) struct Rig<'a> {
    pub pack: &'a Pack,
    vulkan: Option<VulkanStage<'a>>,
    cpu: CpuDistanceStage<'a>,
    near: f64,
    far: f64,
}

impl<'a> Rig<'a> {
    /// The rig for `pack`, with a GPU module on `gpu` if given.
    pub(crate) fn new(pack: &'a Pack, gpu: Option<&Arc<hc_gpu::Gpu>>) -> Result<Self> {
        let field = pack.field();
        let h_min = pack.header().h_min;
        let near = 1e-3 * field.cell();
        let (ex, ez) = field.extent_xz();
        let far = 4.0 * ex.max(ez) + f64::from(pack.header().h_max);
        let vulkan = gpu
            .map(|g| {
                hc_gpu::VulkanDistance::new(
                    g.clone(),
                    pack.pyramid(),
                    field.cell(),
                    h_min,
                    hc_gpu::DepthMode::ReverseZ { near },
                    1.0,
                )
                .map(|module| VulkanStage { module })
            })
            .transpose()
            .context("the GPU module")?;
        Ok(Rig {
            pack,
            vulkan,
            cpu: CpuDistanceStage::new(pack.pyramid(), field.cell() as f32, h_min, 1.0),
            near,
            far,
        })
    }

    /// Whether the GPU module runs here.
    pub(crate) fn has_gpu(&self) -> bool {
        self.vulkan.is_some()
    }

    /// The default bounding level for this pack (the level nearest 512 vertices a side).
    pub(crate) fn default_level(&self) -> usize {
        let f = self.pack.field();
        RenderParams::exact().level_for(f.width().max(f.depth()), self.pack.pyramid().len())
    }

    /// Triangles and device bytes of level `level`'s bounding mesh (uploading it if needed).
    pub(crate) fn mesh_size(&mut self, level: usize) -> Option<(usize, usize)> {
        self.vulkan
            .as_mut()
            .and_then(|v| v.module.mesh_size(level).ok())
    }

    /// Renders `job`.
    pub(crate) fn run(&mut self, job: &Job<'_>) -> Result<Outcome> {
        let pack = self.pack;
        let field = pack.field();
        let (w, h) = job.size;
        let base_cam = match job.views {
            Views::Fixed(c) => *c,
            Views::Path(_) => Camera::look_at(
                glam::DVec3::new(0.0, 1.0, 0.0),
                glam::DVec3::new(0.0, 0.0, 1.0),
                45.0,
                w,
                h,
            )
            .context("placeholder camera")?,
        };
        let view = View {
            camera: base_cam,
            method: job.method,
            level: job.level,
            effects: job.effects,
            surface: job.surface,
        };
        let mut source: Box<dyn FrameSource> = match job.views {
            Views::Path(p) => Box::new(
                PathSource::new(p.clone(), Some(job.frames), view, Extent::of(field), 1e5)
                    .map_err(|e| anyhow::anyhow!("camera path: {e}"))?,
            ),
            Views::Fixed(_) => Box::new(FixedSource {
                view,
                frames: u64::from(job.frames),
            }),
        };
        let mut params = job.params.clone();
        params.level = job.level;
        let mut caster = TileCaster::new(field, pack.mipmap(), params.clone(), job.threads)
            .context("cannot start the casting threads")?;
        if let Some(t) = pack.texture() {
            caster = caster.with_texture(t);
        }
        let mut exact;
        let mut cpu_scaled;
        let distance: &mut dyn DistanceStage = match (job.method, job.dist, &mut self.vulkan) {
            (Method::Oracle, _, _) => {
                exact = ExactDistance::new(field, pack.mipmap(), pack.pyramid(), params.clone());
                &mut exact
            }
            (_, Dist::Gpu { variant, eq1 }, Some(v)) => {
                v.module.set_variant(variant);
                v.module.set_mode(if eq1 {
                    hc_gpu::DepthMode::Eq1 {
                        near: self.near,
                        far: self.far,
                    }
                } else {
                    hc_gpu::DepthMode::ReverseZ { near: self.near }
                });
                v.module.set_margin_scale(f64::from(params.margin_scale));
                v
            }
            _ if params.margin_scale != 1.0 => {
                cpu_scaled = CpuDistanceStage::new(
                    pack.pyramid(),
                    field.cell() as f32,
                    pack.header().h_min,
                    params.margin_scale,
                );
                &mut cpu_scaled
            }
            _ => &mut self.cpu,
        };
        let source_name = if job.method.needs_distance() {
            distance.name()
        } else {
            "none"
        };
        let mut capture = Capture::default();
        let mut null = NullSink;
        let sink: &mut dyn Sink = if job.capture { &mut capture } else { &mut null };
        let mut rec = Recorder::default();
        let mut observers: Vec<&mut dyn Observer> = vec![&mut rec];
        let stages = Stages {
            source: source.as_mut(),
            distance,
            cast: &mut caster,
            sink,
            observers: &mut observers,
        };
        let summary = if job.pipelined {
            run_pipelined(&PipelineConfig::default(), stages)
        } else {
            run_sequential(stages)
        }
        .map_err(|e| anyhow::anyhow!("{e}"))?;
        let gpu = match (&self.vulkan, job.dist, source_name) {
            (Some(v), Dist::Gpu { .. }, "vulkan") => Some(v.module.last),
            _ => None,
        };
        let skip = usize::from(rec.cast.len() >= 3);
        let frame: Vec<f64> = rec
            .cast
            .iter()
            .zip(&rec.distance)
            .map(|(c, d)| c + d)
            .collect();
        Ok(Outcome {
            fps: summary.fps(),
            cast_ms: median(&rec.cast[skip..]),
            distance_ms: median(&rec.distance[skip..]),
            frame_ms: median(&frame[skip..]),
            cells_per_ray: if rec.rays > 0 {
                rec.cells as f64 / rec.rays as f64
            } else {
                0.0
            },
            hits: rec.hits,
            source: source_name,
            gpu,
            capture: job.capture.then_some(capture),
        })
    }
}

/// The median of `v` (0 when empty).
pub(crate) fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => 0.0,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// Per-frame stage times and the last frame's ray counts.
#[derive(Default)]
struct Recorder {
    distance: Vec<f64>,
    cast: Vec<f64>,
    rays: u64,
    hits: u64,
    cells: u64,
}

impl Observer for Recorder {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        self.distance.push(st.timings.distance.ms());
        self.cast.push(st.timings.cast.ms());
        (self.rays, self.hits, self.cells) = (0, 0, 0);
        for tb in st.tiles {
            self.rays += tb.stats.rays;
            self.hits += tb.stats.hits;
            self.cells += tb.stats.work.cells;
        }
        Ok(())
    }
}
