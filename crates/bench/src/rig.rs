//! Running frames for a measurement: one pack's [`Session`] (the GPU module when a device
//! opened, the `cpu` source, the exact source of `oracle`), run through the pipeline with a
//! null or capturing sink and the session's recorder.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use hc_cast::{Camera, Effects, Method, RenderParams, SurfaceKind};
use hc_field::Pack;
use hc_pipeline::{CameraPath, Capture, FrameSource, NullSink, Sink, View, median};
use hc_session::{
    DepthChoice, DistanceChoice, GpuAccess, GpuChoice, Recorder, RenderConfig, RunMode, Session,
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
        /// Where the two-pass variant's pass 2 runs.
        pass2: hc_gpu::Pass2,
    },
    /// The `cpu` source (exact entry into the level's bounding volume, one thread).
    Cpu,
    /// The `tiles` source (each cast job rasterizes its tile's starts from a pyramid level).
    Tiles,
    /// `--distance auto`: the session's choice (with `auto`, measured frame by frame).
    Auto,
}

impl Dist {
    /// The default GPU configuration.
    pub(crate) const GPU: Dist = Dist::Gpu {
        variant: hc_gpu::Variant::TwoPass,
        eq1: false,
        pass2: hc_gpu::Pass2::Auto,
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
    /// The kind of bounding volume `level` numbers (a pyramid level or a TIN).
    pub bound: hc_cast::BoundKind,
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
    /// `--level auto` from `level` (a fresh controller each run).
    pub auto: bool,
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
            bound: hc_cast::BoundKind::Pyramid,
            surface: SurfaceKind::Bilinear,
            effects: Effects::BASIC,
            dist: Dist::GPU,
            views,
            size: plan.image,
            frames: plan.frames,
            threads: plan.threads,
            pipelined: false,
            capture: false,
            auto: false,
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
    /// Primary rays of the last frame.
    pub rays: u64,
    /// The last frame's pixels on objects, and the BVH work of its primary and shadow rays.
    pub object_hits: u64,
    pub object_work: hc_scene::BvhStats,
    pub object_shadow_work: hc_scene::BvhStats,
    /// Which distance source ran (for auto, the one it started on).
    pub source: &'static str,
    /// Frames each distance source served.
    pub sources: std::collections::BTreeMap<&'static str, u64>,
    /// The `tiles` source's rasterization in the cast jobs, CPU ms over the tiles (median).
    pub tile_starts_ms: f64,
    /// The GPU module's last frame, when it ran.
    pub gpu: Option<hc_gpu::FrameTiming>,
    pub capture: Option<Capture>,
}

/// A pack's session, reconfigured job by job.
pub(crate) struct Rig<'a> {
    session: Session<'a>,
    /// Where the runs' notices go (the eye below the ground), with the pack's name.
    notices: &'a super::Notices,
}

impl<'a> Rig<'a> {
    /// The rig for `pack`, with a GPU module on `gpu` if given.
    pub(crate) fn new(
        plan: &'a super::Plan,
        pack: &'a Pack,
        gpu: Option<&Arc<hc_gpu::Gpu>>,
    ) -> Result<Self> {
        Self::with_objects(plan, pack, gpu, Vec::new(), PathBuf::from("."))
    }

    /// The rig for `pack` with the objects `specs` (paths relative to `base`) placed on it.
    pub(crate) fn with_objects(
        plan: &'a super::Plan,
        pack: &'a Pack,
        gpu: Option<&Arc<hc_gpu::Gpu>>,
        specs: Vec<hc_scene::ObjectSpec>,
        base: PathBuf,
    ) -> Result<Self> {
        let mut cfg = RenderConfig::new(pack.path());
        cfg.objects.specs = specs;
        cfg.objects.base = base;
        cfg.effects = Some(Effects::BASIC.list().collect());
        cfg.distance = if gpu.is_some() {
            DistanceChoice::Vulkan
        } else {
            DistanceChoice::Cpu
        };
        let session = Session::new(&cfg, pack, GpuAccess::Shared(gpu.cloned()))
            .context("the benchmark's session")?;
        Ok(Rig {
            session,
            notices: &plan.notices,
        })
    }

    /// Switches the objects' proxies, budget and search start (see `Session::set_objects`).
    pub(crate) fn set_objects(
        &mut self,
        kind: hc_scene::ProxyKind,
        budget: usize,
        from: hc_cast::ObjectStart,
    ) -> Result<()> {
        Ok(self.session.set_objects(kind, budget, from)?)
    }

    /// Boxes of the objects' proxies in use.
    pub(crate) fn proxy_count(&self) -> usize {
        self.session.proxy_count()
    }

    /// Copies and triangles of the objects.
    pub(crate) fn object_size(&self) -> (usize, usize) {
        self.session.object_size()
    }

    /// Whether the GPU module runs here.
    pub(crate) fn has_gpu(&self) -> bool {
        self.session.has_gpu()
    }

    /// The default bounding level for this pack (`RenderParams::level_for`).
    pub(crate) fn default_level(&self) -> usize {
        self.session.default_level()
    }

    /// Triangles and device bytes of level `level`'s bounding mesh (uploading it if needed).
    pub(crate) fn mesh_size(
        &mut self,
        bound: impl Into<hc_cast::BoundSel>,
    ) -> Option<(usize, usize)> {
        self.session.mesh_size(bound)
    }

    /// `--level auto`'s state after the last run (`None` without a controller).
    pub(crate) fn auto_summary(&self) -> Option<String> {
        self.session.auto().map(|a| a.summary())
    }

    /// Renders `job`.
    pub(crate) fn run(&mut self, job: &Job<'_>) -> Result<Outcome> {
        let (w, h) = job.size;
        let s = &mut self.session;
        let mut params = job.params.clone();
        params.level = job.level;
        s.set_params(params, job.threads)?;
        match job.dist {
            Dist::Gpu {
                variant,
                eq1,
                pass2,
            } => {
                s.set_distance(DistanceChoice::Vulkan);
                s.set_gpu(&GpuChoice {
                    variant,
                    depth: if eq1 {
                        DepthChoice::Eq1
                    } else {
                        DepthChoice::ReverseZ
                    },
                    pass2,
                    device: None,
                });
            }
            Dist::Cpu => s.set_distance(DistanceChoice::Cpu),
            Dist::Tiles => s.set_distance(DistanceChoice::Tiles),
            Dist::Auto => s.set_distance(DistanceChoice::Auto),
        }
        let camera = match job.views {
            Views::Fixed(c) => *c,
            // The path sets every frame's camera; this one only carries the viewport.
            Views::Path(_) => Camera {
                width: w,
                height: h,
                ..s.view().camera
            },
        };
        s.set_view(View {
            camera,
            method: job.method,
            bound: job.bound,
            level: job.level,
            effects: job.effects,
            surface: job.surface,
            profile: 0,
            supersample: 1,
            auto: job.auto,
            source: None,
        });
        if job.auto {
            s.reset_auto();
        }
        let mut source: Box<dyn FrameSource> = match job.views {
            Views::Path(p) => Box::new(s.path_source(p, Some(job.frames))?),
            Views::Fixed(_) => Box::new(s.fixed_source(u64::from(job.frames))),
        };
        let source_name = s.distance_name(job.method);
        let mut capture = Capture::default();
        let mut null = NullSink;
        let sink: &mut dyn Sink = if job.capture { &mut capture } else { &mut null };
        let mut rec = Recorder::default();
        let mode = if job.pipelined {
            RunMode::Pipelined { workspaces: 3 }
        } else {
            RunMode::Sequential
        };
        let summary = s.run(source.as_mut(), sink, &mut [&mut rec], mode)?;
        if let Some(n) = s.underground().notice() {
            let name = s
                .pack()
                .path()
                .file_name()
                .unwrap_or_default()
                .to_string_lossy();
            self.notices.add(format!("{name}: {n}"));
        }
        let gpu = match (s.gpu_module(), job.dist, source_name) {
            (Some(m), Dist::Gpu { .. }, "vulkan") => Some(m.last),
            _ => None,
        };
        let steady = rec.steady();
        let frame: Vec<f64> = rec
            .cast
            .iter()
            .zip(&rec.distance)
            .map(|(c, d)| c + d)
            .collect();
        Ok(Outcome {
            fps: summary.fps(),
            cast_ms: median(&rec.cast[steady.clone()]),
            distance_ms: median(&rec.distance[steady.clone()]),
            frame_ms: median(&frame[steady.clone()]),
            sources: rec.source_counts(),
            tile_starts_ms: median(&rec.tile_starts[steady]),
            cells_per_ray: rec.cells_per_ray(),
            hits: rec.hits,
            rays: rec.rays,
            object_hits: rec.object_hits,
            object_work: rec.object_work,
            object_shadow_work: rec.object_shadow_work,
            source: source_name,
            gpu,
            capture: job.capture.then_some(capture),
        })
    }
}
