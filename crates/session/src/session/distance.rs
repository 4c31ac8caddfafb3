//! The distance source a session's frames take: `SessionDistance` picks per frame, from the
//! frame's own view, among the GPU module, the `cpu` source, the `tiles` source and `oracle`'s
//! exact one; `DistanceSwitch` is the viewer's override.

use super::{
    Arc, AtomicBool, BoundKind, CpuDistanceStage, DistanceChoice, DistanceDetail, DistanceStage,
    ExactDistance, Gpu, GpuOptions, Method, Ordering, Pack, RenderConfig, RenderParams,
    SessionError, Source, StageError, TilesStage, Variant, View, VulkanDistance, VulkanStage,
};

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
    pub(super) pack: &'p Pack,
    pub(super) cpu: CpuDistanceStage<'p>,
    pub(super) vulkan: Option<VulkanStage<'p>>,
    pub(super) exact: Option<ExactDistance<'p>>,
    /// The GPU module is used when it runs (else the `cpu` source).
    pub(super) use_vulkan: bool,
    /// Frames over a pyramid level take the `tiles` source (before the GPU module).
    pub(super) use_tiles: bool,
    pub(super) tiles: TilesStage,
    /// The GPU module's device is a CPU implementation of Vulkan (lavapipe).
    pub(super) device_cpu: bool,
    /// Switches another thread may flip while the pipeline runs (the viewer's keys).
    pub(super) live: Arc<DistanceSwitch>,
    pub(super) params: RenderParams,
    /// The stage that served the last frame.
    pub(super) last: &'static str,
    /// The objects' proxies (`None`: no objects), with the field's cell for their margin:
    /// the GPU module draws them into its own frames; for the other sources they are folded
    /// in on the host (`fold_proxies`, the module's exact twin).
    pub(super) proxies: Option<(Arc<Vec<hc_scene::OrientedBox>>, f32)>,
    /// Prefetching the pages each frame's rays start in (`RenderConfig::prefetch`).
    pub(super) prefetch: Option<crate::prefetch::Prefetch<'p>>,
    /// Measuring the pack's residency each frame (`RenderConfig::resident`).
    pub(super) resident: bool,
    /// What the last frame's prefetch and residency measurement found.
    pub(super) after: (crate::prefetch::PrefetchStats, Option<u64>),
}

impl<'p> SessionDistance<'p> {
    /// The name of the source that serves a frame of `method` over a volume of kind `bound`
    /// (of a method that reads starts) that asks for `asked` (`--distance auto`'s pick): the
    /// one choice [`SessionDistance::pick`] makes. The viewer's `C` switch sends every frame
    /// to the `cpu` source; a source asked for serves where it can (the GPU module where it
    /// runs, the `tiles` source over pyramid levels); else the session's own choice.
    pub(super) fn source(
        &self,
        method: Method,
        bound: BoundKind,
        asked: Option<Source>,
    ) -> &'static str {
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

    pub(super) fn pick(&mut self, view: &View) -> &mut dyn DistanceStage {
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
    pub(super) fn fold_proxies(
        &self,
        source: &str,
        view: &View,
        out: &mut hc_cast::DistanceBuffer,
    ) {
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
    pub(super) fn after_fill(&mut self, view: &View, out: &hc_cast::DistanceBuffer) {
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

/// Opens the GPU module's device as `cfg.distance` asks; `auto` notes a failure and goes on.
pub(super) fn open_gpu(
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
