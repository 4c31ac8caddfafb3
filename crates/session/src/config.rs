//! What a session renders and how, typed and validated: built from a command's arguments
//! ([`crate::SessionArgs`]), a scene file, or in code (the benchmark).

use std::path::{Path, PathBuf};

use glam::DVec3;
use hc_cast::{Effect, Method, RenderParams, SurfaceKind};

use crate::error::SessionError;
use crate::scene::SceneFile;

/// Where a frame's `t_start` comes from, as asked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DistanceChoice {
    /// The GPU module on a discrete or integrated Vulkan device (measured frame by frame
    /// against the tiles source under `--level auto`); else, beside a CPU Vulkan device such
    /// as lavapipe or with none, the tiles source (the `cpu` source for a TIN or chunks).
    Auto,
    /// The GPU module; a missing device is an error.
    Vulkan,
    /// The exact entry into the level's bounding volume, on the CPU; Vulkan is never opened.
    Cpu,
    /// The `cpu` source's volume (a pyramid level) rasterized tile by tile by the jobs that
    /// cast the tiles ([`hc_cast::TileRaster`]); Vulkan is never opened.
    Tiles,
}

/// How the GPU module turns depth into distance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthChoice {
    /// Reverse-Z with an infinite far plane (the default).
    ReverseZ,
    /// Paper Eq. 1 with a finite far plane (kept to show its precision loss).
    Eq1,
}

/// The GPU module's settings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GpuChoice {
    /// Two-pass (default) or single-pass (paper 6.3.3).
    pub variant: hc_gpu::Variant,
    /// Depth mode.
    pub depth: DepthChoice,
    /// Where pass 2 of the two-pass variant runs (host or device; `Auto`: by device kind).
    pub pass2: hc_gpu::Pass2,
    /// A device whose name contains this; `None`: discrete, integrated, then CPU.
    pub device: Option<String>,
}

impl Default for GpuChoice {
    fn default() -> Self {
        GpuChoice {
            variant: hc_gpu::Variant::TwoPass,
            depth: DepthChoice::ReverseZ,
            pass2: hc_gpu::Pass2::Auto,
            device: None,
        }
    }
}

/// The first frame's camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraSpec {
    /// From beyond the south edge looking north, high enough that the field fills most of the
    /// frame.
    Default {
        /// Vertical field of view, degrees.
        fov: f64,
    },
    /// Looking from `eye` at `target`.
    LookAt {
        /// Eye (world units).
        eye: DVec3,
        /// Point looked at.
        target: DVec3,
        /// Vertical field of view, degrees.
        fov: f64,
    },
    /// An eye with a heading and an elevation.
    Pose {
        /// Eye (world units).
        eye: DVec3,
        /// Heading, degrees (0 looks along +z, 90 along +x).
        yaw: f64,
        /// Elevation, degrees (negative looks down).
        pitch: f64,
        /// Vertical field of view, degrees.
        fov: f64,
    },
}

/// Everything a session needs to know before it opens anything.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderConfig {
    /// The pack file.
    pub pack: PathBuf,
    /// The scene file it came from, if any (for messages).
    pub scene: Option<PathBuf>,
    /// Traversal method.
    pub method: Method,
    /// Render profile (with `--tile` applied).
    pub params: RenderParams,
    /// Bounding level (with `bound` a TIN: the TIN's number); `None`: the profile's, or the
    /// size rule (for a TIN: the one nearest in triangles to the level the rule picks).
    pub level: Option<usize>,
    /// The kind of bounding volume.
    pub bound: hc_cast::BoundKind,
    /// Pick the kind of volume instead of `bound` (the command line's default): the pack's
    /// TINs where it has them, else the view-dependent chunks (`RenderConfig::bound_for`).
    pub best_bound: bool,
    /// `--level auto`: each frame's volume (and whether to run the distance stage at all)
    /// chosen from the stage times of the frames before (`crate::AutoLevel`), starting at the
    /// default level; `level` is then unset.
    pub auto: bool,
    /// Surface between samples.
    pub surface: SurfaceKind,
    /// Effects; `None`: what the pack's data supports (normals and sky, texture and mip when it
    /// has a texture).
    pub effects: Option<Vec<Effect>>,
    /// Fog distance (world units); `None`: five times the field's larger extent, so fog
    /// deepens the distance without washing out the field whatever its size.
    pub fog_distance: Option<f32>,
    /// Output image size in pixels (before supersampling).
    pub size: (u32, u32),
    /// Rays a pixel along each axis (1..=4).
    pub supersample: u32,
    /// The first frame's camera.
    pub camera: CameraSpec,
    /// Distance source.
    pub distance: DistanceChoice,
    /// The GPU module's settings.
    pub gpu: GpuChoice,
    /// Casting threads; `None`: the profile's (0 = one per core).
    pub threads: Option<usize>,
    /// Threads of the `cpu` distance source (1: on the GPU/display thread).
    pub distance_threads: usize,
    /// The kernel that casts primary rays (never changes the image).
    pub kernel: hc_cast::Kernel,
    /// The scene's objects and how they are cast (empty: the terrain alone).
    pub objects: ObjectsConfig,
    /// Prefetch the pages of the heights each frame's rays start in, once its distance
    /// buffer is filled (`madvise(WILLNEED)`; see `crates/session/src/prefetch.rs`).
    pub prefetch: bool,
    /// Measure how much of the pack is resident after each frame's distance stage (`mincore`
    /// over the mapping: a few ms a frame on packs of many GiB).
    pub resident: bool,
}

/// A scene's objects and how they are cast and bounded.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectsConfig {
    /// The `[[objects]]` entries.
    pub specs: Vec<hc_scene::ObjectSpec>,
    /// The folder their paths are relative to (the scene file's).
    pub base: PathBuf,
    /// Which proxies bound them in the distance stage.
    pub proxies: hc_scene::ProxyKind,
    /// Triangles the proxies may have (12 a box).
    pub proxy_budget: usize,
    /// Where each pixel's object search starts.
    pub from: hc_cast::ObjectStart,
}

/// The proxies' default triangle budget: 2400 (200 boxes), where turned boxes start within
/// about 2 m of a Spot copy's surface at scale 10 (docs/scenes.md).
pub const DEFAULT_PROXY_BUDGET: usize = 2400;

impl Default for ObjectsConfig {
    fn default() -> Self {
        ObjectsConfig {
            specs: Vec::new(),
            base: PathBuf::from("."),
            proxies: hc_scene::ProxyKind::default(),
            proxy_budget: DEFAULT_PROXY_BUDGET,
            from: hc_cast::ObjectStart::default(),
        }
    }
}

impl RenderConfig {
    /// Defaults for `pack`: `hybrid`, the exact profile, bilinear patches, the data's effects,
    /// 800x600, the default camera, the distance source `auto`.
    pub fn new(pack: impl Into<PathBuf>) -> Self {
        RenderConfig {
            pack: pack.into(),
            scene: None,
            method: Method::Hybrid,
            params: RenderParams::exact(),
            level: None,
            bound: hc_cast::BoundKind::Pyramid,
            best_bound: false,
            auto: false,
            surface: SurfaceKind::Bilinear,
            effects: None,
            fog_distance: None,
            size: (800, 600),
            supersample: 1,
            camera: CameraSpec::Default { fov: 45.0 },
            distance: DistanceChoice::Auto,
            gpu: GpuChoice::default(),
            threads: None,
            distance_threads: 1,
            kernel: hc_cast::Kernel::Auto,
            objects: ObjectsConfig::default(),
            prefetch: false,
            resident: false,
        }
    }

    /// The kind of volume frames draw from `pack`: `bound`, or with `best_bound` the pack's
    /// TINs where it has them (at equal triangles they leave the smallest gap, `heightcast
    /// bench`'s bounds section), else the view-dependent chunks (no preprocessing; a smaller
    /// gap than one level at equal triangles, and nothing drawn outside the view).
    pub fn bound_for(&self, pack: &hc_field::Pack) -> hc_cast::BoundKind {
        use hc_cast::BoundKind;
        match self.best_bound {
            false => self.bound,
            // The `tiles` source rasterizes pyramid levels.
            true if self.distance == DistanceChoice::Tiles => BoundKind::Pyramid,
            true if !pack.tins().is_empty() => BoundKind::Tin,
            true if !pack.pyramid().is_empty() => BoundKind::Chunks,
            true => BoundKind::Pyramid,
        }
    }

    /// A pack file, or a scene file (`.toml`) naming one: the scene's effects, fog and camera
    /// become the defaults that later settings override.
    pub fn for_input(input: &Path) -> Result<Self, SessionError> {
        if input.extension().is_some_and(|e| e == "toml") {
            let scene = SceneFile::load(input)?;
            let mut c = RenderConfig::new(scene.pack_path(input));
            c.scene = Some(input.to_path_buf());
            c.effects = Some(scene.effects.clone());
            c.fog_distance = scene.fog_distance;
            c.objects.specs = scene.objects.clone();
            c.objects.base = input.parent().unwrap_or(Path::new(".")).to_path_buf();
            if let Some(cam) = scene.camera {
                c.camera = CameraSpec::LookAt {
                    eye: DVec3::from(cam.eye),
                    target: DVec3::from(cam.target),
                    fov: cam.fov,
                };
            }
            Ok(c)
        } else {
            Ok(RenderConfig::new(input))
        }
    }

    /// Checks what does not need the pack: sizes, field of view, the profile.
    pub fn validate(&self) -> Result<(), SessionError> {
        let (w, h) = self.size;
        let ss = self.supersample;
        if w == 0 || h == 0 || w > 16384 || h > 16384 {
            return Err(SessionError::Size(w, h));
        }
        if !(1..=4).contains(&ss) {
            return Err(SessionError::Supersample(ss));
        }
        let fov = match self.camera {
            CameraSpec::Default { fov }
            | CameraSpec::LookAt { fov, .. }
            | CameraSpec::Pose { fov, .. } => fov,
        };
        if !(fov > 0.0 && fov < 180.0) {
            return Err(SessionError::Fov(fov));
        }
        if let CameraSpec::LookAt { eye, target, .. } = self.camera
            && eye == target
        {
            return Err(SessionError::EyeIsTarget);
        }
        self.params
            .validate()
            .map_err(|cause| SessionError::ProfileValue {
                name: self.params.name.clone(),
                cause,
            })?;
        if self.objects.proxy_budget < 12 {
            return Err(SessionError::ProxyBudget(self.objects.proxy_budget));
        }
        if self.distance_threads == 0 || self.distance_threads > 256 {
            return Err(SessionError::DistanceThreads(self.distance_threads));
        }
        Ok(())
    }

    /// The size of the buffers the caster fills (the image size times the supersampling).
    pub fn buffer_size(&self) -> (u32, u32) {
        (
            self.size.0 * self.supersample,
            self.size.1 * self.supersample,
        )
    }
}

/// A preset by name (`exact`, `balanced`, `fast`), or a profile file like `profiles/*.toml`.
pub fn load_profile(spec: &str) -> Result<RenderParams, SessionError> {
    if let Some(p) = RenderParams::preset(spec) {
        return Ok(p);
    }
    let text = std::fs::read_to_string(spec).map_err(|cause| SessionError::Profile {
        spec: spec.to_string(),
        cause,
    })?;
    let p: RenderParams = toml::from_str(&text).map_err(|e| SessionError::ProfileSyntax {
        spec: spec.to_string(),
        message: e.message().to_string(),
    })?;
    p.validate().map_err(|cause| SessionError::ProfileValue {
        name: spec.to_string(),
        cause,
    })?;
    Ok(p)
}
