//! The session: one pack, its caster and distance stages, built once from a [`RenderConfig`]
//! and run through the pipeline by every command.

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

/// The chunk threshold step `--bound chunks` takes without `--level`: the one whose plan for
/// `camera` draws nearest as many triangles (by ratio) as pyramid level `level` has, the
/// budget the size rule gives (1 where the pack has no pyramid).
pub fn chunk_step_for(pack: &Pack, camera: &Camera, level: usize) -> usize {
    let pyramid = pack.pyramid();
    let f = pack.field();
    let Some(grid) = hc_cast::ChunkGrid::new(pyramid, f.cell() as f32, pack.header().h_min) else {
        return 1;
    };
    let target = pyramid.level(level).map_or(2.0, |g| {
        2.0 * f64::from(g.width().max(2) - 1) * f64::from(g.depth().max(2) - 1)
    });
    let mut chunks = hc_cast::BoundChunks::new(grid);
    (1..=hc_cast::CHUNK_STEPS)
        .map(|step| {
            chunks.replan(camera, step);
            let t = chunks.top_triangles().max(1) as f64;
            (step, (t / target).ln().abs())
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(1, |(step, _)| step)
}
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

/// Distance-stage switches that may change while the pipeline runs: read by the stage at each
/// frame's distance pass, so a change lands on the next frame to enter the pipeline.
#[derive(Debug, Default)]
pub struct DistanceSwitch {
    /// Use the `cpu` source even where the GPU module runs.
    pub cpu: AtomicBool,
    /// The GPU module's single-pass variant instead of two-pass.
    pub single_pass: AtomicBool,
    /// Triangles the GPU module drew for the last frame it made (0 for the `cpu` source).
    pub triangles: std::sync::atomic::AtomicU64,
}

/// The distance stage a session hands the pipeline: per frame, the `exact` source for
/// `oracle`, else the GPU module where it runs and is chosen, else the `cpu` source. It
/// dispatches on each frame's own view, so a method switched mid-run (the viewer) takes the
/// right source from its first frame.
pub struct SessionDistance<'p> {
    pack: &'p Pack,
    cpu: CpuDistanceStage<'p>,
    vulkan: Option<VulkanStage<'p>>,
    exact: Option<ExactDistance<'p>>,
    /// The GPU module is used when it runs (else the `cpu` source).
    use_vulkan: bool,
    /// Frames over a pyramid level take the `tiles` source (before the GPU module).
    use_tiles: bool,
    tiles: TilesStage,
    /// The GPU module's device is a CPU implementation of Vulkan (lavapipe).
    device_cpu: bool,
    /// Switches another thread may flip while the pipeline runs (the viewer's keys).
    live: Arc<DistanceSwitch>,
    params: RenderParams,
    /// The stage that served the last frame.
    last: &'static str,
    /// The objects' proxies (`None`: no objects), with the field's cell for their margin:
    /// the GPU module draws them into its own frames; for the other sources they are folded
    /// in on the host (`fold_proxies`, the module's exact twin).
    proxies: Option<(Arc<Vec<hc_scene::OrientedBox>>, f32)>,
    /// Prefetching the pages each frame's rays start in (`RenderConfig::prefetch`).
    prefetch: Option<crate::prefetch::Prefetch<'p>>,
    /// Measuring the pack's residency each frame (`RenderConfig::resident`).
    resident: bool,
    /// What the last frame's prefetch and residency measurement found.
    after: (crate::prefetch::PrefetchStats, Option<u64>),
}

impl<'p> SessionDistance<'p> {
    /// The name of the source that serves a frame of `method` over a volume of kind `bound`
    /// (of a method that reads starts) that asks for `asked` (`--distance auto`'s pick): the
    /// one choice [`SessionDistance::pick`] makes. The viewer's `C` switch sends every frame
    /// to the `cpu` source; a source asked for serves where it can (the GPU module where it
    /// runs, the `tiles` source over pyramid levels); else the session's own choice.
    fn source(&self, method: Method, bound: BoundKind, asked: Option<Source>) -> &'static str {
        let gpu = self.vulkan.is_some();
        let tiles = bound == BoundKind::Pyramid;
        match asked {
            _ if method == Method::Oracle => "exact",
            _ if self.live.cpu.load(Ordering::Relaxed) => "cpu",
            Some(Source::Tiles) if tiles => "tiles",
            Some(Source::Vulkan) if gpu => "vulkan",
            _ if self.use_tiles && tiles => "tiles",
            _ if self.use_vulkan && gpu => "vulkan",
            _ => "cpu",
        }
    }

    fn pick(&mut self, view: &View) -> &mut dyn DistanceStage {
        let source = self.source(view.method, view.bound, view.source);
        if source == "exact" {
            let (pack, params) = (self.pack, &self.params);
            let field = pack.field();
            return self.exact.get_or_insert_with(|| {
                ExactDistance::new(
                    field,
                    pack.mipmap(),
                    pack.pyramid(),
                    pack.tins(),
                    params.clone(),
                )
            });
        }
        match (&mut self.vulkan, source) {
            (_, "tiles") => &mut self.tiles,
            (Some(v), "vulkan") => {
                v.module
                    .set_variant(if self.live.single_pass.load(Ordering::Relaxed) {
                        Variant::SinglePass
                    } else {
                        Variant::TwoPass
                    });
                v
            }
            _ => &mut self.cpu,
        }
    }

    /// Folds the objects' proxies into the buffer of a source that did not draw them (all
    /// but the GPU module): the `cpu` twin of the module's proxy pass.
    fn fold_proxies(&self, source: &str, view: &View, out: &mut hc_cast::DistanceBuffer) {
        if source == "vulkan" {
            return;
        }
        if let Some((proxies, cell)) = &self.proxies {
            hc_cast::objects::fold_proxies(
                out,
                &view.camera,
                proxies,
                *cell,
                self.params.margin_scale,
            );
        }
    }

    /// After a frame's buffer is filled: its prefetch and residency.
    fn after_fill(&mut self, view: &View, out: &hc_cast::DistanceBuffer) {
        let stats = match &mut self.prefetch {
            // The `tiles` source's starts are made where they are read: nothing to prefetch.
            Some(p) if out.in_tiles.is_none() => p.run(view, out),
            _ => crate::prefetch::PrefetchStats::default(),
        };
        let resident = if self.resident {
            self.pack.resident().ok().map(|r| r.total)
        } else {
            None
        };
        self.after = (stats, resident);
    }

    /// The GPU module, when it runs.
    pub fn vulkan(&self) -> Option<&VulkanDistance<'p>> {
        self.vulkan.as_ref().map(|v| &v.module)
    }
}

impl DistanceStage for SessionDistance<'_> {
    fn name(&self) -> &'static str {
        self.last
    }
    fn fill(&mut self, view: &View, out: &mut hc_cast::DistanceBuffer) -> Result<(), StageError> {
        let s = self.pick(view);
        let name = s.name();
        out.in_tiles = None;
        s.fill(view, out)?;
        self.last = name;
        self.fold_proxies(name, view, out);
        self.after_fill(view, out);
        Ok(())
    }
    fn submit(&mut self, view: &View) -> Result<(), StageError> {
        self.pick(view).submit(view)
    }
    fn collect(
        &mut self,
        view: &View,
        out: &mut hc_cast::DistanceBuffer,
    ) -> Result<(), StageError> {
        let s = self.pick(view);
        let name = s.name();
        out.in_tiles = None;
        s.collect(view, out)?;
        self.last = name;
        self.fold_proxies(name, view, out);
        self.after_fill(view, out);
        let triangles = match (&self.vulkan, name) {
            (Some(v), "vulkan") => {
                (v.module.last.triangles + v.module.last_objects.triangles) as u64
            }
            _ => 0,
        };
        self.live.triangles.store(triangles, Ordering::Relaxed);
        Ok(())
    }
    fn detail(&self) -> DistanceDetail {
        let d = match (&self.vulkan, self.last) {
            (Some(v), "vulkan") => v.detail(),
            _ => DistanceDetail::default(),
        };
        DistanceDetail {
            prefetch_ns: self.after.0.ns,
            prefetch_pages: self.after.0.pages,
            resident_bytes: self.after.1,
            ..d
        }
    }
    fn device(&self) -> Option<(&str, bool)> {
        match (&self.vulkan, self.last) {
            (Some(v), "vulkan") => v.device(),
            _ => None,
        }
    }
}

/// What a configuration resolves to for a pack ([`Session::resolve`]).
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The first frame's view.
    pub view: View,
    /// The fog distance the effects use.
    pub fog_distance: f32,
    /// The render profile, its level resolved.
    pub params: RenderParams,
    /// The level the size rule gives this pack (the viewer's "auto"; with `--bound tin`, the
    /// TIN nearest in triangles to it).
    pub auto_level: usize,
    /// How many volumes of the view's kind the pack has (pyramid levels, or TINs).
    pub levels: usize,
    /// The names of the profiles `View::profile` indexes.
    pub profiles: Vec<String>,
    /// The effects frames may switch on for this pack (what it has data for).
    pub available: Vec<Effect>,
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
    /// What `cfg` makes of `pack` before anything is started (no threads, no device): the
    /// first frame's view, the fog distance and the profile with its level resolved. Errors
    /// are those [`Session::new`] would give.
    pub fn resolve(cfg: &RenderConfig, pack: &Pack) -> Result<Resolved, SessionError> {
        cfg.validate()?;
        let field = pack.field();
        let (ex, ez) = field.extent_xz();
        let fog_distance = cfg
            .fog_distance
            .unwrap_or((5.0 * ex.max(ez)).max(1.0) as f32);
        let list: Vec<Effect> = match &cfg.effects {
            Some(l) => l.clone(),
            None if pack.texture().is_some() => {
                vec![Effect::Normals, Effect::Sky, Effect::Texture, Effect::Mip]
            }
            None => vec![Effect::Normals, Effect::Sky],
        };
        let effects = Effects::from_list(&list, fog_distance)?;
        if effects.texture && pack.texture().is_none() {
            return Err(SessionError::NoTexture(cfg.pack.clone()));
        }
        if effects.baked_shadows && pack.shadows().is_none() {
            return Err(SessionError::NoShadowMask(cfg.pack.clone()));
        }
        let mut params = cfg.params.clone();
        let bound = cfg.bound_for(pack);
        // `--level` names a pyramid level only with `--bound pyramid` (a TIN's number or a
        // chunk threshold step otherwise, resolved below).
        if let Some(l) = cfg.level.filter(|_| bound == BoundKind::Pyramid) {
            params.level = l;
        }
        if params.normals == hc_cast::NormalSource::Baked && pack.normals().is_none() {
            return Err(SessionError::NoNormals(cfg.pack.clone()));
        }
        let levels = pack.pyramid().len();
        let side = field.width().max(field.depth());
        let mut level = params.level_for(side, levels);
        if cfg.method.needs_distance()
            && bound == BoundKind::Pyramid
            && (level == 0 || level > levels)
        {
            return Err(SessionError::NoLevel {
                pack: cfg.pack.clone(),
                level,
                levels,
            });
        }
        if bound == BoundKind::Tin {
            let tins = pack.tins();
            level = match cfg.level {
                Some(k) => k,
                None => nearest_tin(tins, pack.pyramid(), level),
            };
            if level == 0 || level > tins.len() {
                return Err(SessionError::NoTin {
                    pack: cfg.pack.clone(),
                    level,
                    tins: tins.len(),
                });
            }
        }
        let (w, h) = cfg.buffer_size();
        let camera = camera_of(&cfg.camera, pack, w, h)?;
        let pyramid_level = level;
        let mut default_step = None;
        if bound == BoundKind::Chunks {
            level = match cfg.level {
                Some(k) => k,
                None => *default_step.insert(chunk_step_for(pack, &camera, level)),
            };
            if level == 0 || level > hc_cast::CHUNK_STEPS || levels == 0 {
                return Err(SessionError::NoChunkStep {
                    pack: cfg.pack.clone(),
                    step: level,
                    steps: hc_cast::CHUNK_STEPS,
                    levels,
                });
            }
        }
        let view = View {
            camera,
            method: cfg.method,
            bound,
            level,
            effects,
            surface: cfg.surface,
            profile: 0,
            supersample: cfg.supersample as u8,
            auto: cfg.auto && cfg.method.needs_distance() && cfg.method != Method::Oracle,
            source: None,
        };
        let auto_pyramid = RenderParams::exact().level_for(side, levels);
        let (auto_level, count) = match bound {
            BoundKind::Pyramid => (auto_pyramid, levels),
            BoundKind::Tin => (
                nearest_tin(pack.tins(), pack.pyramid(), auto_pyramid),
                pack.tins().len(),
            ),
            BoundKind::Chunks => (
                default_step
                    .filter(|_| auto_pyramid == pyramid_level)
                    .unwrap_or_else(|| chunk_step_for(pack, &camera, auto_pyramid)),
                hc_cast::CHUNK_STEPS,
            ),
        };
        let profiles = profile_table(&params).into_iter().map(|p| p.name).collect();
        let mut available = vec![
            Effect::Normals,
            Effect::TracedShadows,
            Effect::Fog,
            Effect::Sky,
        ];
        if pack.texture().is_some() {
            available.extend([Effect::Texture, Effect::Mip]);
        }
        if pack.shadows().is_some() && view.effects.baked_shadows {
            // The mask holds for the sun it was baked for, which the caster takes only when
            // the scene lists baked shadows from the start.
            available.push(Effect::BakedShadows);
        }
        Ok(Resolved {
            view,
            fog_distance,
            auto_level,
            levels: count,
            params,
            profiles,
            available,
        })
    }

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

    /// The `--level auto` controller for this session's first view: a ladder over its kind
    /// of volume from the coarsest to the finest, starting at the view's level. Pyramid levels
    /// of more than four triangles a pixel (or 2^20) are left out (their upload alone would
    /// stall a frame). Below the chunks' coarsest step come the pyramid levels coarser than
    /// any chunk level (a chunk draws at least its two triangles and walls; on a CPU device
    /// fewer can be faster). `None` where the method has no distance stage to tune.
    fn auto_ladder(&self, tiles: bool) -> Option<crate::AutoLevel> {
        let mut v = self.view;
        if !v.method.needs_distance() || v.method == Method::Oracle {
            return None;
        }
        if tiles && v.bound != BoundKind::Pyramid {
            // The `tiles` source's ladder is over pyramid levels, from the one the size rule
            // picks.
            let f = self.pack.field();
            v.bound = BoundKind::Pyramid;
            v.level = RenderParams::exact()
                .level_for(f.width().max(f.depth()), self.pack.pyramid().len());
        }
        let pixels = u64::from(v.camera.width) * u64::from(v.camera.height);
        let cap = (4 * pixels).max(1 << 20);
        let pyramid = self.pack.pyramid();
        let small = |l: usize| {
            pyramid.level(l).is_some_and(|g| {
                2 * u64::from(g.width().max(2) - 1) * u64::from(g.depth().max(2) - 1) <= cap
            })
        };
        let n = match v.bound {
            BoundKind::Pyramid => pyramid.len(),
            _ => self.volumes(),
        };
        let volumes: Vec<(BoundKind, usize)> = match v.bound {
            BoundKind::Pyramid => (1..=n)
                .rev()
                .filter(|&l| small(l))
                .map(|l| (BoundKind::Pyramid, l))
                .collect(),
            BoundKind::Tin => (1..=n).rev().map(|l| (BoundKind::Tin, l)).collect(),
            BoundKind::Chunks => {
                let coarsest =
                    hc_cast::ChunkGrid::layout(pyramid, None).map_or(pyramid.len(), |g| g.levels.1);
                (coarsest + 1..=pyramid.len())
                    .rev()
                    .map(|l| (BoundKind::Pyramid, l))
                    .chain((1..=n).rev().map(|k| (BoundKind::Chunks, k)))
                    .collect()
            }
        };
        Some(crate::AutoLevel::ladder(
            v.method,
            &volumes,
            (v.bound, v.level),
        ))
    }

    /// The controller of frames marked `auto`: one ladder per source the session may choose
    /// (`--distance auto`: the GPU module on a real device first, then the `tiles` source;
    /// the `tiles` source alone beside a CPU device or none), else one for the session's own
    /// source.
    fn auto_choice(&self) -> Option<AutoChoice> {
        let d = &self.distance;
        let arms = match self.cfg.distance {
            DistanceChoice::Auto if !self.pack.pyramid().is_empty() => {
                let mut arms = vec![(Some(Source::Tiles), self.auto_ladder(true)?)];
                if d.vulkan.is_some() && !d.device_cpu {
                    arms.insert(0, (Some(Source::Vulkan), self.auto_ladder(false)?));
                }
                arms
            }
            _ => vec![(
                None,
                self.auto_ladder(self.cfg.distance == DistanceChoice::Tiles)?,
            )],
        };
        Some(AutoChoice::new((self.view.method, self.view.bound), arms))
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

/// The profiles frames may switch between: `own` first, then the presets of another name.
fn profile_table(own: &RenderParams) -> Vec<RenderParams> {
    let mut t = vec![own.clone()];
    t.extend(
        RenderParams::presets()
            .into_iter()
            .filter(|p| p.name != own.name),
    );
    t
}

/// Opens the GPU module's device as `cfg.distance` asks; `auto` notes a failure and goes on.
fn open_gpu(
    cfg: &RenderConfig,
    notices: &mut Vec<String>,
) -> Result<Option<Arc<Gpu>>, SessionError> {
    let wanted = cfg.method.needs_distance() && cfg.method != Method::Oracle;
    if matches!(cfg.distance, DistanceChoice::Cpu | DistanceChoice::Tiles)
        || (!wanted && cfg.distance == DistanceChoice::Auto)
    {
        return Ok(None);
    }
    let opts = GpuOptions {
        device: cfg.gpu.device.clone(),
        ..GpuOptions::from_env()
    };
    match (Gpu::new(&opts), cfg.distance) {
        (Ok(g), _) => Ok(Some(Arc::new(g))),
        (Err(e), DistanceChoice::Vulkan) => Err(SessionError::Gpu(e)),
        (Err(e), _) => {
            notices.push(format!("{e}; using the cpu distance source"));
            Ok(None)
        }
    }
}

/// The camera of `spec` for `pack` at `w x h` pixels.
fn camera_of(spec: &CameraSpec, pack: &Pack, w: u32, h: u32) -> Result<Camera, SessionError> {
    match *spec {
        CameraSpec::LookAt { eye, target, fov } => {
            Camera::look_at(eye, target, fov, w, h).ok_or(SessionError::EyeIsTarget)
        }
        CameraSpec::Pose {
            eye,
            yaw,
            pitch,
            fov,
        } => Ok(Camera {
            eye,
            yaw: yaw.to_radians(),
            pitch: pitch.to_radians(),
            fov_y: fov.to_radians(),
            width: w,
            height: h,
        }),
        CameraSpec::Default { fov } => {
            let (ex, ez) = pack.field().extent_xz();
            let hdr = pack.header();
            let (h_min, h_max) = (f64::from(hdr.h_min), f64::from(hdr.h_max));
            let centre = DVec3::new(ex / 2.0, (h_min + h_max) / 2.0, ez * 0.45);
            let span = ex.max(ez);
            let eye = DVec3::new(ex * 0.5, h_max + 0.5 * span, ez / 2.0 + 0.8 * span);
            Camera::look_at(eye, centre, fov, w, h).ok_or(SessionError::EyeIsTarget)
        }
    }
}

/// A frame source whose `auto` views get their volume from the controller.
struct AutoSource<'a, 'b> {
    inner: &'a mut dyn hc_pipeline::FrameSource,
    auto: &'b std::cell::RefCell<AutoChoice>,
}

impl hc_pipeline::FrameSource for AutoSource<'_, '_> {
    fn next_view(&mut self, frame: u64) -> Result<Option<View>, StageError> {
        let mut view = self.inner.next_view(frame)?;
        if let Some(v) = view.as_mut().filter(|v| v.auto) {
            self.auto.borrow_mut().apply(v);
        }
        Ok(view)
    }
}

/// Feeds the controller every `auto` frame's stage times.
struct AutoObserver<'b> {
    auto: &'b std::cell::RefCell<AutoChoice>,
}

impl Observer for AutoObserver<'_> {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        if st.view.auto {
            let t = st.timings;
            self.auto.borrow_mut().record(
                st.view,
                st.distance_source,
                t.distance.ms(),
                t.cast.ms(),
                st.pipelined,
            );
        }
        Ok(())
    }
}

/// Per-frame stage times and the last frame's ray counts: what every command's summary is
/// made of.
#[derive(Clone, Debug, Default)]
pub struct Recorder {
    /// Distance-stage ms per frame.
    pub distance: Vec<f64>,
    /// Cast-stage ms per frame.
    pub cast: Vec<f64>,
    /// Display-stage ms per frame.
    pub display: Vec<f64>,
    /// Interval between displays, ms.
    pub interval: Vec<f64>,
    /// Distance start to display end, ms.
    pub latency: Vec<f64>,
    /// Rays of the last frame.
    pub rays: u64,
    /// Hits of the last frame.
    pub hits: u64,
    /// Cells walked in the last frame.
    pub cells: u64,
    /// Pixels of the last frame whose nearest hit is an object.
    pub object_hits: u64,
    /// The last frame's primary rays' work in the objects' BVH.
    pub object_work: hc_scene::BvhStats,
    /// The last frame's shadow rays' work there.
    pub object_shadow_work: hc_scene::BvhStats,
    /// Bytes of the pack resident after each frame's distance stage (`--resident`).
    pub resident: Vec<u64>,
    /// Pages each frame's prefetch asked for, and its ms (`--prefetch`).
    pub prefetch: Vec<(u64, f64)>,
    /// The distance source that served each frame (`none` for a method without one).
    pub sources: Vec<&'static str>,
    /// Per frame, the `tiles` source's rasterization in the cast jobs: CPU ms summed over
    /// the tiles (0 for the other sources, whose time is the distance stage's).
    pub tile_starts: Vec<f64>,
}

impl Recorder {
    /// Cells a ray in the last frame.
    pub fn cells_per_ray(&self) -> f64 {
        if self.rays > 0 {
            self.cells as f64 / self.rays as f64
        } else {
            0.0
        }
    }

    /// The frames the medians are taken over: all but the first when there are three or more
    /// (it pays for first-use uploads and cold caches).
    pub fn steady(&self) -> std::ops::RangeFrom<usize> {
        usize::from(self.cast.len() >= 3)..
    }

    /// Frames each distance source served, by name.
    pub fn source_counts(&self) -> std::collections::BTreeMap<&'static str, u64> {
        let mut m = std::collections::BTreeMap::new();
        for s in &self.sources {
            *m.entry(*s).or_insert(0) += 1;
        }
        m
    }
}

impl Observer for Recorder {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        let t = st.timings;
        self.distance.push(t.distance.ms());
        self.cast.push(t.cast.ms());
        self.display.push(t.display.ms());
        self.interval.push(st.interval_ns as f64 * 1e-6);
        self.latency
            .push(t.display.end_ns.saturating_sub(t.distance.start_ns) as f64 * 1e-6);
        let sum = st.totals();
        self.sources.push(st.distance_source);
        self.tile_starts.push(sum.start_nanos as f64 * 1e-6);
        (self.rays, self.hits, self.cells) = (sum.rays, sum.hits, sum.work.cells);
        (self.object_hits, self.object_work, self.object_shadow_work) =
            (sum.object_hits, sum.object_work, sum.object_shadow_work);
        if let Some(r) = t.detail.resident_bytes {
            self.resident.push(r);
        }
        if t.detail.prefetch_pages > 0 {
            self.prefetch
                .push((t.detail.prefetch_pages, t.detail.prefetch_ns as f64 * 1e-6));
        }
        Ok(())
    }
}

/// The variant's name on the command line.
pub fn variant_name(v: Variant) -> &'static str {
    match v {
        Variant::TwoPass => "two-pass",
        Variant::SinglePass => "single-pass",
    }
}

/// The number of the TIN whose triangle count is nearest (by ratio) to pyramid level `level`'s
/// surface; 0 when the pack has none.
fn nearest_tin(tins: &[hc_field::Tin], pyramid: &hc_field::MaxPyramid, level: usize) -> usize {
    let want = pyramid.level(level).map_or(2.0, |g| {
        2.0 * f64::from(g.width().saturating_sub(1).max(1))
            * f64::from(g.depth().saturating_sub(1).max(1))
    });
    let off = |t: &hc_field::Tin| (t.len().max(1) as f64 / want).ln().abs();
    tins.iter()
        .enumerate()
        .min_by(|a, b| off(a.1).total_cmp(&off(b.1)))
        .map_or(0, |(k, _)| k + 1)
}
