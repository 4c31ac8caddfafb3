//! The command-line options every rendering command shares (`render`, `view`, later
//! `profile`), flattened into each command's own arguments: one definition, one parser per
//! value, each choice an enum.

use std::path::PathBuf;

use clap::builder::{PossibleValuesParser, TypedValueParser};
use glam::DVec3;
use hc_cast::{Effect, Method, SurfaceKind};

use crate::config::{
    CameraSpec, DepthChoice, DistanceChoice, GpuChoice, RenderConfig, load_profile,
};
use crate::error::SessionError;

/// Options shared by the commands that render a pack.
#[derive(clap::Args, Clone, Debug)]
pub struct SessionArgs {
    /// The pack to render, or a scene file (.toml) naming one.
    #[arg(required = true)]
    pub pack: Option<PathBuf>,
    /// Eye position X,Y,Z (world units); with --target.
    #[arg(long, value_parser = parse_vec3, requires = "target", allow_hyphen_values = true)]
    pub eye: Option<DVec3>,
    /// Point looked at X,Y,Z; with --eye.
    #[arg(long, value_parser = parse_vec3, requires = "eye", allow_hyphen_values = true)]
    pub target: Option<DVec3>,
    /// Eye position X,Y,Z for --yaw/--pitch.
    #[arg(long, value_parser = parse_vec3, conflicts_with = "eye", allow_hyphen_values = true)]
    pub pos: Option<DVec3>,
    /// Heading in degrees (0 looks along +z, 90 along +x); with --pos.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub yaw: f64,
    /// Elevation in degrees (negative looks down); with --pos.
    #[arg(long, default_value_t = -20.0, allow_hyphen_values = true)]
    pub pitch: f64,
    /// Vertical field of view in degrees (default: the scene's, else 45).
    #[arg(long, allow_hyphen_values = true)]
    pub fov: Option<f64>,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "800x600", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Traversal method.
    #[arg(long, default_value = "hybrid", value_parser = method_parser())]
    pub method: Method,
    /// Where t_start comes from (raster, hybrid).
    #[arg(long, value_enum, default_value_t = DistanceArg::Auto)]
    pub distance: DistanceArg,
    /// How the GPU module makes the distance buffer: `two-pass` (depth, then distance from a
    /// 3x3 neighbourhood; the default) or `single-pass` (paper section 6.3.3, for comparison).
    #[arg(long, value_enum, default_value_t = VariantArg::TwoPass)]
    pub gpu_variant: VariantArg,
    /// Where the two-pass variant's pass 2 runs: `auto` (on the host where the Vulkan device is
    /// a CPU implementation such as lavapipe, whose pass 2 would take the casters' cores at
    /// several times the cost; else on the device), `device` or `host`. The same distances
    /// either way.
    #[arg(long, value_enum, default_value_t = Pass2Arg::Auto)]
    pub pass2: Pass2Arg,
    /// The Vulkan device: one whose name contains this (default: discrete, then integrated,
    /// then a CPU implementation). `HEIGHTCAST_VALIDATION=1` turns the validation layer on.
    #[arg(long)]
    pub device: Option<String>,
    /// Render profile: a preset (exact, balanced, fast) or a TOML file like profiles/*.toml.
    #[arg(long, default_value = "exact")]
    pub profile: String,
    /// The bounding volume's budget: `auto` (the default) chooses it for each frame from the
    /// stage times measured on the frames before (the distance stage kept from being the
    /// bottleneck, the casters walking as few cells as it allows; no distance stage at all
    /// where that is fastest); or a number: the pyramid level (overrides the profile); with
    /// `--bound tin`, the TIN's number (`heightcast info` lists them); with `--bound chunks`,
    /// the threshold step (1..=16: level cells of at most 2^((K-2)/2) pixels).
    #[arg(long, value_parser = parse_level)]
    pub level: Option<LevelArg>,
    /// The bounding volume the distance stage draws: a level of the max pyramid, one of the
    /// pack's conservative TINs (`heightcast prep --tin N`), or view-dependent chunks of the
    /// pyramid's levels. Default: the pack's TINs where it has them, else chunks (what
    /// measured best: `heightcast bench --sections bounds`).
    #[arg(long, value_enum)]
    pub bound: Option<BoundArg>,
    /// Surface between samples.
    #[arg(long, value_enum, default_value_t = SurfaceArg::Bilinear)]
    pub surface: SurfaceArg,
    /// Tile size in pixels (overrides the profile).
    #[arg(long)]
    pub tile: Option<u32>,
    /// Threads of the `cpu` distance source (default 1: it runs on the GPU/display thread,
    /// where the GPU module does).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub distance_threads: u16,
    /// Casting threads (default: the profile's, where 0 means one per core).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub threads: Option<u16>,
    /// Effects, comma-separated (normals, texture, mip, traced-shadows, baked-shadows, fog,
    /// sky), or `none`: hit distances only, no colour work (the image is black); overrides the
    /// scene's list. Default for a pack: normals and sky, plus texture and mip if it has one.
    #[arg(long, value_delimiter = ',', value_parser = effect_parser())]
    pub effects: Option<Vec<EffectArg>>,
    /// The kernel that casts primary rays: `auto` (the fastest this CPU runs: 16-ray AVX-512
    /// packets for raster, oracle and hybrid where available, else 8-ray AVX2 packets), `avx512`,
    /// `avx2` (an error where the CPU lacks it), or `scalar` (one ray at a time, the packets'
    /// twin). Never changes the image.
    #[arg(long, default_value = "auto", value_parser = kernel_parser())]
    pub kernel: hc_cast::Kernel,
    /// The scene's objects: their proxies in the distance stage, `oriented` (boxes from each
    /// mesh's own BVH, turned with each copy; the default) or `boxes` (world boxes of a cut
    /// through the scene's BVH).
    #[arg(long, default_value = "oriented", value_parser = proxies_parser())]
    pub proxies: hc_scene::ProxyKind,
    /// Triangles the objects' proxies may have (12 a box).
    #[arg(long, default_value_t = crate::config::DEFAULT_PROXY_BUDGET)]
    pub proxy_budget: usize,
    /// Where a pixel's search of the objects' BVH starts: `t-start` (the distance buffer's,
    /// which holds the proxies) or `camera` (the eye; for comparison).
    #[arg(long, default_value = "t-start", value_parser = objects_from_parser())]
    pub objects_from: hc_cast::ObjectStart,
    /// Anti-aliasing: cast N x N rays per pixel (the distance buffer N times larger each way).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4))]
    pub supersample: u32,
    /// Once a frame's distance buffer is filled, ask the kernel for the pages of the heights
    /// its rays start in (`madvise(WILLNEED)`): for packs larger than the page cache holds.
    #[arg(long)]
    pub prefetch: bool,
    /// Measure the pack's resident bytes after each frame's distance stage (`mincore`; the
    /// stream's `resident_bytes`).
    #[arg(long)]
    pub resident: bool,
}

/// `--distance`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DistanceArg {
    /// The GPU module on a discrete or integrated Vulkan device (measured frame by frame
    /// against the tiles source under `--level auto`); else, beside a CPU Vulkan device such
    /// as lavapipe or with none, the tiles source (the `cpu` source for a TIN or chunks).
    Auto,
    /// The GPU module (Vulkan); an error when no device opens.
    Vulkan,
    /// Exact entry into the level-L bounding volume, on the CPU.
    Cpu,
    /// The level-L volume rasterized tile by tile in the casting jobs (a pyramid level; no
    /// distance stage of its own).
    Tiles,
}

/// `--gpu-variant`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum VariantArg {
    /// Depth, then distance from a 3x3 neighbourhood.
    TwoPass,
    /// The mesh's fragment shader writes the distance (paper 6.3.3).
    SinglePass,
}

/// `--pass2`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Pass2Arg {
    /// On the host for a CPU implementation of Vulkan, else on the device.
    Auto,
    /// On the device (the full-screen pass).
    Device,
    /// On the host, from pass 1's surface image.
    Host,
}

/// `--bound`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BoundArg {
    /// A level of the max pyramid (paper section 5).
    Pyramid,
    /// A conservative TIN stored in the pack.
    Tin,
    /// View-dependent chunks of the pyramid's levels: each chunk the level its distance calls
    /// for, none outside the view (`--level K`: cells of at most 2^((K-2)/2) pixels).
    Chunks,
}

/// `--level`: `auto`, or a number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelArg {
    /// Chosen per frame (`hc_session::AutoLevel`).
    Auto,
    /// This level, TIN or threshold step.
    Fixed(usize),
}

/// Parses `--level`: `auto` or a whole number.
pub fn parse_level(s: &str) -> Result<LevelArg, String> {
    match s {
        "auto" => Ok(LevelArg::Auto),
        _ => s
            .parse()
            .map(LevelArg::Fixed)
            .map_err(|_| format!("'{s}': auto or a whole number")),
    }
}

/// `--surface`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SurfaceArg {
    /// Bilinear patch per cell.
    Bilinear,
    /// Two triangles per cell.
    Triangles,
}

fn method_parser() -> impl TypedValueParser<Value = Method> {
    PossibleValuesParser::new(Method::NAMES).try_map(|s| s.parse::<Method>())
}

fn proxies_parser() -> impl TypedValueParser<Value = hc_scene::ProxyKind> {
    PossibleValuesParser::new(["oriented", "boxes"]).map(|s| s.parse().unwrap_or_default())
}

fn objects_from_parser() -> impl TypedValueParser<Value = hc_cast::ObjectStart> {
    PossibleValuesParser::new(["t-start", "camera"]).map(|s| s.parse().unwrap_or_default())
}

fn kernel_parser() -> impl TypedValueParser<Value = hc_cast::Kernel> {
    PossibleValuesParser::new(hc_cast::Kernel::ALL.map(|k| k.name())).try_map(|s| {
        let k = hc_cast::Kernel::from_name(&s).ok_or_else(|| format!("unknown kernel {s}"))?;
        if k.available() {
            Ok(k)
        } else {
            Err(format!(
                "this CPU does not run the {s} packets (it lacks {}); `auto` picks the best it runs",
                if k == hc_cast::Kernel::Avx512 { "AVX-512F" } else { "AVX2 or F16C" }
            ))
        }
    })
}

/// One item of `--effects`: an effect, or `none`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EffectArg {
    /// An effect.
    On(Effect),
    /// No effect (only alone in the list).
    None,
}

fn effect_parser() -> impl TypedValueParser<Value = EffectArg> {
    let names = Effect::NAMES.into_iter().chain(["none"]);
    PossibleValuesParser::new(names).try_map(|s| match s.as_str() {
        "none" => Ok(EffectArg::None),
        s => s.parse::<Effect>().map(EffectArg::On),
    })
}

/// The effects of an `--effects` list: `none` stands alone.
fn effect_list(args: &[EffectArg]) -> Result<Vec<Effect>, SessionError> {
    let on: Vec<Effect> = args
        .iter()
        .filter_map(|a| match a {
            EffectArg::On(e) => Some(*e),
            EffectArg::None => None,
        })
        .collect();
    if on.len() != args.len() && !on.is_empty() {
        return Err(SessionError::EffectsNone);
    }
    Ok(on)
}

impl SessionArgs {
    /// The typed configuration: the scene file's settings, then these options over them.
    pub fn config(&self) -> Result<RenderConfig, SessionError> {
        let input = self.pack.as_deref().ok_or(SessionError::NoInput)?;
        let mut c = RenderConfig::for_input(input)?;
        c.method = self.method;
        let mut params = load_profile(&self.profile)?;
        if let Some(t) = self.tile {
            params.tile = t;
        }
        c.params = params;
        (c.level, c.auto) = match self.level {
            None | Some(LevelArg::Auto) => (None, true),
            Some(LevelArg::Fixed(l)) => (Some(l), false),
        };
        c.best_bound = self.bound.is_none();
        c.bound = match self.bound {
            None | Some(BoundArg::Pyramid) => hc_cast::BoundKind::Pyramid,
            Some(BoundArg::Tin) => hc_cast::BoundKind::Tin,
            Some(BoundArg::Chunks) => hc_cast::BoundKind::Chunks,
        };
        c.surface = match self.surface {
            SurfaceArg::Bilinear => SurfaceKind::Bilinear,
            SurfaceArg::Triangles => SurfaceKind::Triangles,
        };
        if let Some(e) = &self.effects {
            c.effects = Some(effect_list(e)?);
        }
        c.size = self.size;
        c.supersample = self.supersample;
        c.kernel = self.kernel;
        c.prefetch = self.prefetch;
        c.resident = self.resident;
        c.objects.proxies = self.proxies;
        c.objects.proxy_budget = self.proxy_budget;
        c.objects.from = self.objects_from;
        let scene_fov = match c.camera {
            CameraSpec::LookAt { fov, .. }
            | CameraSpec::Default { fov }
            | CameraSpec::Pose { fov, .. } => fov,
        };
        let fov = self.fov.unwrap_or(scene_fov);
        c.camera = match (self.eye, self.target, self.pos, c.camera) {
            (Some(eye), Some(target), _, _) => CameraSpec::LookAt { eye, target, fov },
            (_, _, Some(eye), _) => CameraSpec::Pose {
                eye,
                yaw: self.yaw,
                pitch: self.pitch,
                fov,
            },
            (_, _, _, CameraSpec::LookAt { eye, target, .. }) => {
                CameraSpec::LookAt { eye, target, fov }
            }
            _ => CameraSpec::Default { fov },
        };
        c.distance = match self.distance {
            DistanceArg::Auto => DistanceChoice::Auto,
            DistanceArg::Vulkan => DistanceChoice::Vulkan,
            DistanceArg::Cpu => DistanceChoice::Cpu,
            DistanceArg::Tiles => DistanceChoice::Tiles,
        };
        c.gpu = GpuChoice {
            variant: match self.gpu_variant {
                VariantArg::TwoPass => hc_gpu::Variant::TwoPass,
                VariantArg::SinglePass => hc_gpu::Variant::SinglePass,
            },
            depth: DepthChoice::ReverseZ,
            pass2: match self.pass2 {
                Pass2Arg::Auto => hc_gpu::Pass2::Auto,
                Pass2Arg::Device => hc_gpu::Pass2::Device,
                Pass2Arg::Host => hc_gpu::Pass2::Host,
            },
            device: self.device.clone(),
        };
        c.threads = self.threads.map(usize::from);
        c.distance_threads = usize::from(self.distance_threads);
        c.validate()?;
        Ok(c)
    }
}

/// `X,Y,Z` with finite components (a leading minus is a number, not a flag).
pub fn parse_vec3(s: &str) -> Result<DVec3, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{s}' is not X,Y,Z"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(DVec3::new(*x, *y, *z)),
        _ => Err(format!("'{s}' is not X,Y,Z")),
    }
}

/// `WIDTHxHEIGHT`, 1..16384 a side.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("'{s}' is not WIDTHxHEIGHT"))?;
    let (w, h): (u32, u32) = (
        w.parse().map_err(|_| format!("bad width in '{s}'"))?,
        h.parse().map_err(|_| format!("bad height in '{s}'"))?,
    );
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(format!("image size '{s}' must be 1..16384 a side"));
    }
    Ok((w, h))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        s: SessionArgs,
    }

    /// `--level` is `auto` (also when left out, with the best kind of volume) or a number,
    /// which fixes it; anything else is refused naming the value.
    #[test]
    fn level_is_auto_or_a_number() {
        let cfg = |args: &[&str]| {
            let mut v = vec!["x", "p.hcf"];
            v.extend_from_slice(args);
            Cli::try_parse_from(v).map(|c| {
                let c = c.s.config().unwrap();
                (c.level, c.auto, c.best_bound)
            })
        };
        assert_eq!(cfg(&[]).unwrap(), (None, true, true));
        assert_eq!(cfg(&["--level", "auto"]).unwrap(), (None, true, true));
        assert_eq!(
            cfg(&["--level", "3", "--bound", "tin"]).unwrap(),
            (Some(3), false, false)
        );
        let e = cfg(&["--level", "often"]).err().unwrap().to_string();
        assert!(e.contains("'often': auto or a whole number"), "{e}");
    }

    #[test]
    fn coordinates_and_angles_take_a_leading_minus() {
        let c = Cli::try_parse_from([
            "x",
            "p.hcf",
            "--eye",
            "-76.8,362.8,192",
            "--target",
            "-1,-2,-3",
        ])
        .unwrap();
        assert_eq!(c.s.eye, Some(DVec3::new(-76.8, 362.8, 192.0)));
        assert_eq!(c.s.target, Some(DVec3::new(-1.0, -2.0, -3.0)));
        let c = Cli::try_parse_from([
            "x", "p.hcf", "--pos", "-5,1,2", "--yaw", "-90", "--pitch", "-45",
        ])
        .unwrap();
        assert_eq!((c.s.yaw, c.s.pitch), (-90.0, -45.0));
    }

    #[test]
    fn choices_are_typed_and_listed() {
        let c = Cli::try_parse_from([
            "x",
            "p.hcf",
            "--method",
            "raster",
            "--effects",
            "normals,fog",
        ])
        .unwrap();
        assert_eq!(c.s.method, Method::Raster);
        assert_eq!(
            c.s.effects,
            Some(vec![
                EffectArg::On(Effect::Normals),
                EffectArg::On(Effect::Fog)
            ])
        );
        let e = Cli::try_parse_from(["x", "p.hcf", "--method", "fastest"])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("raster") && e.contains("hybrid"), "{e}");
        assert!(Cli::try_parse_from(["x", "p.hcf", "--effects", "sparkles"]).is_err());
        let none = Cli::try_parse_from(["x", "p.hcf", "--effects", "none"]).unwrap();
        assert_eq!(
            effect_list(none.s.effects.as_deref().unwrap()).unwrap(),
            vec![]
        );
        let mixed = Cli::try_parse_from(["x", "p.hcf", "--effects", "none,sky"]).unwrap();
        assert!(matches!(
            effect_list(mixed.s.effects.as_deref().unwrap()),
            Err(SessionError::EffectsNone)
        ));
    }
}
