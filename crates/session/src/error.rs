//! What can stop a session from being built or run: one variant per failure, each naming the
//! file or the option at fault.

use std::path::PathBuf;

/// A session that cannot be built or run.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A scene's objects cannot be loaded or placed.
    #[error("{}: {cause}", path.display())]
    Objects {
        /// The scene file.
        path: PathBuf,
        /// The entry and file at fault.
        cause: Box<hc_scene::SceneError>,
    },
    /// `--proxy-budget` below one box.
    #[error("--proxy-budget {0}: at least 12 triangles (one box)")]
    ProxyBudget(usize),
    /// No pack or scene was given.
    #[error("no pack or scene file given")]
    NoInput,
    /// The scene file cannot be read.
    #[error("{}: cannot read: {cause}", path.display())]
    Scene {
        /// The scene file.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// The scene file is not a valid scene.
    #[error("{}: bad scene: {message}", path.display())]
    SceneSyntax {
        /// The scene file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// `--profile` names neither a preset nor a readable file.
    #[error(
        "{spec}: not a preset (exact, balanced, fast) and cannot be read as a profile file: {cause}"
    )]
    Profile {
        /// What was given.
        spec: String,
        /// Why the file cannot be read.
        cause: std::io::Error,
    },
    /// A profile file that is not a profile.
    #[error("{spec}: bad profile: {message}")]
    ProfileSyntax {
        /// The file.
        spec: String,
        /// What is wrong.
        message: String,
    },
    /// A profile value out of range.
    #[error("profile {name}: {cause}")]
    ProfileValue {
        /// The profile.
        name: String,
        /// Which value.
        cause: hc_cast::ParamsError,
    },
    /// The pack cannot be opened.
    #[error(transparent)]
    Pack(#[from] hc_field::FieldError),
    /// Effects that do not go together.
    #[error(transparent)]
    Effects(#[from] hc_cast::EffectsError),
    /// `--effects none` together with effects.
    #[error("--effects: 'none' stands alone, not with other effects")]
    EffectsNone,
    /// `texture` listed for a pack without one.
    #[error("{}: effect 'texture' listed but the pack has no texture", .0.display())]
    NoTexture(PathBuf),
    /// `baked-shadows` listed for a pack without a shadow mask.
    #[error("{}: effect 'baked-shadows' listed but the pack has none (prep --bake-shadows)", .0.display())]
    NoShadowMask(PathBuf),
    /// A profile asks for baked normals of a pack without them.
    #[error("{}: the profile's normals = \"baked\" but the pack has none (prep --normals)", .0.display())]
    NoNormals(PathBuf),
    /// A bounding level the pack's pyramid lacks.
    #[error("{}: no pyramid level {level} (the pack has {levels})", pack.display())]
    NoLevel {
        /// The pack.
        pack: PathBuf,
        /// The level asked for.
        level: usize,
        /// Levels the pack has.
        levels: usize,
    },
    /// A TIN the pack lacks (`--bound tin`).
    #[error("{}: no TIN {level} (the pack has {tins}; `heightcast prep --tin N` builds them)", pack.display())]
    NoTin {
        /// The pack.
        pack: PathBuf,
        /// The TIN asked for.
        level: usize,
        /// TINs the pack has.
        tins: usize,
    },
    /// A chunk threshold step out of range (`--bound chunks`).
    #[error("{}: no chunk threshold step {step} (steps 1..={steps}; the pack's pyramid has {levels} levels)", pack.display())]
    NoChunkStep {
        /// The pack.
        pack: PathBuf,
        /// The step asked for.
        step: usize,
        /// The steps there are.
        steps: usize,
        /// The pyramid's levels (none: no chunks).
        levels: usize,
    },
    /// An image size outside 1..16384 a side.
    #[error("image size {0}x{1} must be 1..16384 a side")]
    Size(u32, u32),
    /// Supersampling outside 1..=4.
    #[error("--supersample must be 1..4, got {0}")]
    Supersample(u32),
    /// A field of view outside (0, 180).
    #[error("field of view must be between 0 and 180 degrees, got {0}")]
    Fov(f64),
    /// Eye and target are one point.
    #[error("the camera's eye and target are the same point")]
    EyeIsTarget,
    /// Distance threads outside 1..=256.
    #[error("--distance-threads must be 1..256, got {0}")]
    DistanceThreads(usize),
    /// Worker threads could not start.
    #[error("cannot start the {what} threads: {cause}")]
    Threads {
        /// Which pool.
        what: &'static str,
        /// Why.
        cause: hc_jobs::JobError,
    },
    /// `--distance vulkan` and no device opened.
    #[error("--distance vulkan: {0}")]
    Gpu(hc_gpu::GpuError),
    /// The GPU module failed to start on an opened device.
    #[error("the GPU module: {0}")]
    GpuModule(hc_gpu::GpuError),
    /// A camera path that cannot be flown.
    #[error(transparent)]
    Path(#[from] hc_pipeline::PathError),
    /// The pipeline stopped with an error.
    #[error(transparent)]
    Pipeline(#[from] hc_pipeline::PipelineError),
}
