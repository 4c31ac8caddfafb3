//! The session: one pack, its caster and distance stages, built once from a [`RenderConfig`]
//! and run through the pipeline by every command.

mod auto;
mod distance;
mod recorder;
mod resolve;

use auto::{AutoObserver, AutoSource};
use distance::open_gpu;
pub use distance::{DistanceSwitch, SessionDistance};
pub use recorder::{Recorder, variant_name};
use resolve::profile_table;
pub use resolve::{Resolved, chunk_step_for};

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use glam::DVec3;
use hc_cast::BoundKind;
use hc_cast::{Camera, Effect, Effects, Method, RenderParams};
use hc_field::Pack;
use hc_gpu::{DepthMode, Gpu, GpuOptions, Variant, VulkanDistance};
use hc_pipeline::{
    CameraPath, CpuDistanceStage, DistanceDetail, DistanceStage, ExactDistance, Extent,
    FixedSource, FrameStats, Observer, PathSource, PipelineConfig, RunSummary, Sink, Source,
    StageError, Stages, TileCaster, TilesStage, View, VulkanStage, run_pipelined, run_sequential,
};

use crate::auto_source::AutoChoice;
use crate::config::{CameraSpec, DepthChoice, DistanceChoice, GpuChoice, RenderConfig};

use crate::error::SessionError;

/// How a session gets its Vulkan device.
pub enum GpuAccess {
    /// Open one as the configuration's distance choice says (`auto`: try, else say so and use
    /// the `cpu` source; `vulkan`: must open; `cpu`: never).
    Open,
    /// Use this one (or none), opened once by the caller for many sessions (the benchmark).
    Shared(Option<Arc<Gpu>>),
}

/// Whether the stages run as a pipeline or one after the other.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunMode {
    /// The stages one after the other (the pipeline's non-overlapped twin).
    Sequential,
    /// The pipeline over a ring of `workspaces` (at least 3).
    Pipelined {
        /// Workspaces in the ring.
        workspaces: usize,
    },
}

/// A pack made ready to render: the caster on its threads, the distance stages, the first
/// frame's view. `render`, `bench`, `view` and `profile` all build one.
pub struct Session<'p> {
    pack: &'p Pack,
    cfg: RenderConfig,
    view: View,
    fog_distance: f32,
    threads: usize,
    caster: TileCaster<'p>,
    /// The scene's objects, placed (`None`: terrain only).
    objects: Option<Arc<hc_scene::Scene>>,
    distance: SessionDistance<'p>,
    near: f64,
    far: f64,
    device: Option<String>,
    notices: Vec<String>,
    /// The last run's frames with the eye below the ground.
    underground: crate::ground::Underground,
    /// `--level auto`'s controller (frames whose view says `auto`).
    auto: Option<std::cell::RefCell<AutoChoice>>,
}

impl<'p> Session<'p> {
    /// Builds the session `cfg` describes for `pack` (opened from `cfg.pack`).
    pub fn new(cfg: &RenderConfig, pack: &'p Pack, gpu: GpuAccess) -> Result<Self, SessionError> {
        let Resolved {
            view,
            fog_distance,
            params,
            ..
        } = Self::resolve(cfg, pack)?;
        let field = pack.field();
        let (ex, ez) = field.extent_xz();
        let hdr = pack.header();
        let effects = view.effects;
        let threads = match (cfg.threads, params.threads) {
            (Some(n), _) => n,
            (None, 0) => hc_jobs::available_threads(),
            (None, n) => n,
        };
        let mut caster = build_caster(pack, &params, threads, effects.baked_shadows, cfg.kernel)?;
        // The scene's objects: loaded and placed on the ground once, cast by the caster, their
        // proxies drawn by the GPU module or folded into the other sources' buffers.
        let mut proxies = None;
        let mut objects = None;
        if !cfg.objects.specs.is_empty() {
            let scene =
                hc_scene::Scene::load(&cfg.objects.specs, &cfg.objects.base, [ex, ez], &|x, z| {
                    // Placement keeps positions on the field; its edge is its own height.
                    field.height_at(x, z).unwrap_or(f64::from(hdr.h_min))
                })
                .map_err(|cause| SessionError::Objects {
                    path: cfg.scene.clone().unwrap_or_else(|| cfg.pack.clone()),
                    cause: Box::new(cause),
                })?;
            let boxes = Arc::new(scene.proxies(cfg.objects.proxies, cfg.objects.proxy_budget));
            let scene = Arc::new(scene);
            caster = caster.with_objects(scene.clone(), cfg.objects.from, &boxes);
            proxies = Some((boxes, field.cell() as f32));
            objects = Some(scene);
        }
        let cpu = CpuDistanceStage::with_tins(
            pack.pyramid(),
            pack.tins(),
            field.cell() as f32,
            hdr.h_min,
            params.margin_scale,
        )
        .with_threads(cfg.distance_threads)
        .map_err(|cause| SessionError::Threads {
            what: "distance",
            cause,
        })?;
        let near = 1e-3 * field.cell();
        let far = 4.0 * ex.max(ez) + f64::from(hdr.h_max);
        let mut notices = Vec::new();
        let mut device_gpu = match gpu {
            GpuAccess::Shared(g) => g,
            GpuAccess::Open => open_gpu(cfg, &mut notices)?,
        };
        // `auto` keeps the GPU module for real devices: beside a CPU implementation of Vulkan
        // the `tiles` source wins (docs/sessions.md, "Auto over sources"), and building the
        // module there would only take the casters' cores.
        if cfg.distance == DistanceChoice::Auto
            && let Some(g) = device_gpu.take_if(|g| g.kind() == hc_gpu::DeviceKind::Cpu)
        {
            notices.push(format!(
                "Vulkan device '{}' is a CPU implementation: the tiles source serves the frames (--distance vulkan uses the device)",
                g.name()
            ));
        }
        let device_cpu = device_gpu
            .as_ref()
            .is_some_and(|g| g.kind() == hc_gpu::DeviceKind::Cpu);
        let device = device_gpu
            .as_ref()
            .map(|g| format!("{} ({}, {})", g.name(), g.kind().name(), g.driver()));
        let vulkan = device_gpu
            .map(|g| {
                VulkanDistance::new(
                    g,
                    pack.pyramid(),
                    field.cell(),
                    hdr.h_min,
                    DepthMode::ReverseZ { near },
                    f64::from(params.margin_scale),
                )
                .map(|module| module.with_tins(pack.tins()))
                .and_then(|mut module| {
                    module.set_pass2(cfg.gpu.pass2);
                    if let Some((boxes, _)) = &proxies {
                        module.set_proxies(boxes)?;
                    }
                    Ok(VulkanStage { module })
                })
            })
            .transpose()
            .map_err(SessionError::GpuModule)?;
        let mut s = Session {
            pack,
            cfg: cfg.clone(),
            view,
            fog_distance,
            threads,
            caster,
            objects,
            distance: SessionDistance {
                pack,
                cpu,
                device_cpu,
                use_vulkan: false,
                use_tiles: false,
                tiles: TilesStage,
                live: Arc::new(DistanceSwitch::default()),
                vulkan,
                exact: None,
                params: params.clone(),
                last: "none",
                proxies,
                prefetch: cfg.prefetch.then(|| crate::prefetch::Prefetch::new(pack)),
                resident: cfg.resident,
                after: Default::default(),
            },
            near,
            far,
            device,
            notices,
            underground: crate::ground::Underground::default(),
            auto: None,
        };
        s.cfg.params = params;
        s.set_gpu(&cfg.gpu.clone());
        s.set_distance(cfg.distance);
        Ok(s)
    }

    /// The pack.
    pub fn pack(&self) -> &'p Pack {
        self.pack
    }

    /// The pack's path.
    pub fn pack_path(&self) -> &PathBuf {
        &self.cfg.pack
    }

    /// The configuration, with the level and profile as they are now.
    pub fn config(&self) -> &RenderConfig {
        &self.cfg
    }

    /// The first frame's view (camera, method, level, effects, surface).
    pub fn view(&self) -> View {
        self.view
    }

    /// Replaces the first frame's view (method, level, effects of later runs).
    pub fn set_view(&mut self, view: View) {
        let fresh = view.auto
            && self
                .auto
                .as_ref()
                .is_none_or(|a| a.borrow().base() != (view.method, view.bound));
        self.view = view;
        // A new ladder for another kind of volume or method; the same one goes on learning.
        if fresh {
            self.reset_auto();
        }
    }

    /// Starts `--level auto` (and `--distance auto`'s choice of source) over again from the
    /// view's level (forgetting what it measured).
    pub fn reset_auto(&mut self) {
        self.auto = self.auto_choice().map(std::cell::RefCell::new);
    }

    /// The fog distance the effects use.
    pub fn fog_distance(&self) -> f32 {
        self.fog_distance
    }

    /// The render profile in force (the level resolved).
    pub fn params(&self) -> &RenderParams {
        &self.cfg.params
    }

    /// Casting threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The Vulkan device, as "name (kind, driver)", when the GPU module runs.
    pub fn device(&self) -> Option<&str> {
        self.device.as_deref()
    }

    /// What the session had to say while it was built (one line each: a missing device and
    /// the fallback taken).
    pub fn notices(&self) -> &[String] {
        &self.notices
    }

    /// Whether the GPU module runs in this session.
    pub fn has_gpu(&self) -> bool {
        self.distance.vulkan.is_some()
    }

    /// The GPU module, when it runs.
    pub fn gpu_module(&self) -> Option<&VulkanDistance<'p>> {
        self.distance.vulkan()
    }

    /// Triangles and device bytes of the bounding mesh of `bound` (a pyramid level or a TIN;
    /// uploading it if needed).
    pub fn mesh_size(&mut self, bound: impl Into<hc_cast::BoundSel>) -> Option<(usize, usize)> {
        let bound = bound.into();
        self.distance
            .vulkan
            .as_mut()
            .and_then(|v| v.module.mesh_size(bound).ok())
    }

    /// The name of the distance source that frames of `method` use (`none` when the method
    /// reads no distance buffer).
    /// (With `--level auto`, the source its controller sends frames to now.)
    pub fn distance_name(&self, method: Method) -> &'static str {
        let auto = self
            .auto()
            .filter(|_| self.view.auto)
            .map(|a| (a.source(), a.ladder().current()));
        match (method, auto) {
            (m, _) if !m.needs_distance() => "none",
            (m, Some((_, rung))) if m != Method::Oracle && !rung.method.needs_distance() => "none",
            (m, Some((asked, rung))) => self.distance.source(m, rung.bound, asked),
            (m, None) => self.distance.source(m, self.view.bound, None),
        }
    }

    /// The distance source for later runs. `auto` sends frames over pyramid levels to the
    /// `tiles` source unless the GPU module runs on a real device (a CPU implementation of
    /// Vulkan costs the casters' own cores more: docs/sessions.md's figures); on a real device,
    /// with `--level auto`, it measures both ([`AutoChoice`]).
    pub fn set_distance(&mut self, choice: DistanceChoice) {
        let d = &mut self.distance;
        let real_gpu = d.vulkan.is_some() && !d.device_cpu;
        d.use_vulkan = choice != DistanceChoice::Cpu && d.vulkan.is_some();
        d.use_tiles = match choice {
            DistanceChoice::Tiles => true,
            DistanceChoice::Auto => !real_gpu,
            DistanceChoice::Vulkan | DistanceChoice::Cpu => false,
        };
        self.cfg.distance = choice;
        self.reset_auto();
    }

    /// The GPU module's variant and depth mode for later runs.
    pub fn set_gpu(&mut self, gpu: &GpuChoice) {
        let (near, far) = (self.near, self.far);
        self.distance
            .live
            .single_pass
            .store(gpu.variant == Variant::SinglePass, Ordering::Relaxed);
        if let Some(v) = &mut self.distance.vulkan {
            v.module.set_variant(gpu.variant);
            v.module.set_pass2(gpu.pass2);
            v.module.set_mode(match gpu.depth {
                DepthChoice::ReverseZ => DepthMode::ReverseZ { near },
                DepthChoice::Eq1 => DepthMode::Eq1 { near, far },
            });
        }
        self.cfg.gpu = gpu.clone();
    }

    /// A new profile (and threads) for later runs: the caster is rebuilt when either changes,
    /// the distance sources take its margin.
    pub fn set_params(&mut self, params: RenderParams, threads: usize) -> Result<(), SessionError> {
        params
            .validate()
            .map_err(|cause| SessionError::ProfileValue {
                name: params.name.clone(),
                cause,
            })?;
        if params != self.cfg.params || threads != self.threads {
            self.caster = build_caster(
                self.pack,
                &params,
                threads,
                self.view.effects.baked_shadows,
                self.cfg.kernel,
            )?;
            self.threads = threads;
            // The new caster casts the same objects, bounded by the same proxies.
            if let (Some(scene), Some((boxes, _))) = (&self.objects, &self.distance.proxies) {
                self.caster
                    .set_objects(scene.clone(), self.cfg.objects.from, boxes);
            }
        }
        if params.margin_scale != self.cfg.params.margin_scale {
            let f = self.pack.field();
            let cpu = CpuDistanceStage::with_tins(
                self.pack.pyramid(),
                self.pack.tins(),
                f.cell() as f32,
                self.pack.header().h_min,
                params.margin_scale,
            )
            .with_threads(self.cfg.distance_threads)
            .map_err(|cause| SessionError::Threads {
                what: "distance",
                cause,
            })?;
            self.distance.cpu = cpu;
            if let Some(v) = &mut self.distance.vulkan {
                v.module.set_margin_scale(f64::from(params.margin_scale));
            }
        }
        if params != self.distance.params {
            self.distance.exact = None;
            self.distance.params = params.clone();
        }
        self.cfg.params = params;
        Ok(())
    }

    /// Rebuilds the objects' proxies as `kind` within `budget` triangles, and starts their
    /// search `from` there, for the frames from the next run on (the bench's variants; no
    /// effect on a scene without objects). The scene and its BVH stay as they are.
    pub fn set_objects(
        &mut self,
        kind: hc_scene::ProxyKind,
        budget: usize,
        from: hc_cast::ObjectStart,
    ) -> Result<(), SessionError> {
        if budget < 12 {
            return Err(SessionError::ProxyBudget(budget));
        }
        let Some(scene) = &self.objects else {
            return Ok(());
        };
        let boxes = Arc::new(scene.proxies(kind, budget));
        self.caster.set_objects(scene.clone(), from, &boxes);
        if let Some(v) = &mut self.distance.vulkan {
            v.module
                .set_proxies(&boxes)
                .map_err(SessionError::GpuModule)?;
        }
        let cell = self.pack.field().cell() as f32;
        self.distance.proxies = Some((boxes, cell));
        self.cfg.objects.proxies = kind;
        self.cfg.objects.proxy_budget = budget;
        self.cfg.objects.from = from;
        Ok(())
    }

    /// The objects' proxies in use: how many boxes (0 without objects).
    pub fn proxy_count(&self) -> usize {
        self.distance.proxies.as_ref().map_or(0, |(b, _)| b.len())
    }

    /// The scene's objects: copies and triangles placed (zeros without objects).
    pub fn object_size(&self) -> (usize, usize) {
        self.objects.as_ref().map_or((0, 0), |s| {
            s.objects.iter().fold((0, 0), |(c, t), o| {
                (
                    c + o.instances.len(),
                    t + o.instances.len() * o.mesh.triangles.len(),
                )
            })
        })
    }

    /// The switches of the distance stage that may be flipped while [`Session::run`] runs.
    pub fn distance_switch(&self) -> Arc<DistanceSwitch> {
        self.distance.live.clone()
    }

    /// The names of the render profiles `View::profile` indexes (0: the session's own, then
    /// the presets it is not).
    pub fn profile_names(&self) -> Vec<String> {
        profile_table(&self.cfg.params)
            .into_iter()
            .map(|p| p.name)
            .collect()
    }

    /// How many bounding volumes of the first view's kind the pack has (pyramid levels, or
    /// TINs): the levels a switch may pick.
    pub fn volumes(&self) -> usize {
        match self.view().bound {
            BoundKind::Pyramid => self.pack.pyramid().len(),
            BoundKind::Tin => self.pack.tins().len(),
            BoundKind::Chunks if self.pack.pyramid().is_empty() => 0,
            BoundKind::Chunks => hc_cast::CHUNK_STEPS,
        }
    }

    /// The level a config's default size rule picks for this pack.
    pub fn default_level(&self) -> usize {
        let f = self.pack.field();
        RenderParams::exact().level_for(f.width().max(f.depth()), self.pack.pyramid().len())
    }

    /// The field's extent, for camera paths in extent units.
    pub fn extent(&self) -> Extent {
        Extent::of(self.pack.field())
    }

    /// Frames along `path` (`frames`: its own count unless given), from the session's view.
    pub fn path_source(
        &self,
        path: &CameraPath,
        frames: Option<u32>,
    ) -> Result<PathSource, SessionError> {
        Ok(PathSource::new(
            path.clone(),
            frames,
            self.view,
            self.extent(),
            self.fog_distance,
        )?)
    }

    /// The session's view, `frames` times.
    pub fn fixed_source(&self, frames: u64) -> FixedSource {
        FixedSource {
            view: self.view,
            frames,
        }
    }

    /// `--level auto`'s controller, when the session has one (its choices so far).
    pub fn auto(&self) -> Option<std::cell::Ref<'_, AutoChoice>> {
        self.auto.as_ref().map(std::cell::RefCell::borrow)
    }

    /// How the first view's volume reads in a summary: "level 4", "TIN 2", "chunks at 4 px",
    /// or `--level auto`'s state after a run.
    pub fn volume_summary(&self) -> String {
        match self.auto() {
            Some(a) if self.view.auto => a.summary(),
            _ => self.view.bound_sel().to_string(),
        }
    }

    /// Runs frames from `source` through the session's stages into `sink`, with `observers`.
    /// Frames whose view says `auto` get their volume (or no distance stage) from the
    /// session's `--level auto` controller, which measures every such frame.
    pub fn run(
        &mut self,
        source: &mut dyn hc_pipeline::FrameSource,
        sink: &mut dyn Sink,
        observers: &mut [&mut dyn Observer],
        mode: RunMode,
    ) -> Result<RunSummary, SessionError> {
        let mut auto_source;
        let mut auto_observer;
        let (source, extra): (&mut dyn hc_pipeline::FrameSource, Option<&mut dyn Observer>) =
            match &self.auto {
                Some(auto) => {
                    auto_source = AutoSource {
                        inner: source,
                        auto,
                    };
                    auto_observer = AutoObserver { auto };
                    (&mut auto_source, Some(&mut auto_observer))
                }
                None => (source, None),
            };
        self.underground = crate::ground::Underground::default();
        let mut watch = crate::ground::GroundWatch {
            field: self.pack.field(),
            log: &mut self.underground,
        };
        let mut all: Vec<&mut dyn Observer> = Vec::with_capacity(observers.len() + 1);
        for o in observers.iter_mut() {
            all.push(&mut **o);
        }
        all.push(&mut watch);
        if let Some(o) = extra {
            all.push(o);
        }
        let stages = Stages {
            source,
            distance: &mut self.distance,
            cast: &mut self.caster,
            sink,
            observers: &mut all,
        };
        Ok(match mode {
            RunMode::Sequential => run_sequential(stages),
            RunMode::Pipelined { workspaces } => {
                run_pipelined(&PipelineConfig { workspaces }, stages)
            }
        }?)
    }

    /// The last run's frames with the eye below the ground ([`crate::Underground::notice`] is the
    /// line to show the user).
    pub fn underground(&self) -> &crate::ground::Underground {
        &self.underground
    }

    /// Bytes of the mapped pack that frames of `method` may read: heights and mipmap, plus the
    /// pyramid when the method reads a distance buffer.
    pub fn resident_bytes(&self, method: Method) -> u64 {
        let p = self.pack;
        let bytes = p.field().grid().storage_bytes()
            + p.mipmap().bytes()
            + if method.needs_distance() {
                p.pyramid().bytes()
            } else {
                0
            };
        bytes as u64
    }
}

fn build_caster<'p>(
    pack: &'p Pack,
    params: &RenderParams,
    threads: usize,
    baked_shadows: bool,
    kernel: hc_cast::Kernel,
) -> Result<TileCaster<'p>, SessionError> {
    let mut table = profile_table(params);
    let own = table.remove(0);
    let mut caster = TileCaster::new(pack.field(), pack.mipmap(), own, threads)
        .map_err(|cause| SessionError::Threads {
            what: "casting",
            cause,
        })?
        .with_profiles(table)
        .with_kernel(kernel)
        .with_pyramid(pack.pyramid());
    // The texture is handed over whenever the pack has one: frames that do not list it never
    // touch its mapped pages. The shadow mask changes the sun, so only when it is used.
    if let Some(t) = pack.texture() {
        caster = caster.with_texture(t);
    }
    if baked_shadows && let Some(m) = pack.shadows() {
        caster = caster.with_shadow_mask(m);
    }
    if let Some(n) = pack.normals() {
        caster = caster.with_normals(n);
    }
    Ok(caster)
}
