//! SIMD ray packets: `raster`'s walk (paper section 6.4, Eq. 2: each ray starts at the
//! distance buffer's `t_start`, then a cell DDA with the exact surface test, through the max
//! mipmap after `raster::CELLS_BEFORE_MIPMAP` cells), `hybrid`'s (the max mipmap from
//! `t_start`) and the shadow rays' (the max mipmap from the hit's cell) over 16 rays at once
//! in AVX-512 registers or 8 in AVX2 registers, chosen at run time. The kernel is written once
//! (`kernel.rs`, a macro) and expanded for each instruction set (`avx512.rs`, `avx2.rs`), which
//! supply the vector types and operations.
//!
//! Each lane runs exactly the scalar [`crate::raster::cast_raster`] (or `cast_hybrid`,
//! `quadtree::occluded`) on the ray
//! [`crate::RayGen32::ray`] gives its pixel: the same operations in the same order (no fused
//! multiply-add, IEEE division and square root), so a lane's hit is bit for bit the scalar
//! twin's, and `crates/cast/tests/packet.rs` holds them equal on every pixel, for every kernel
//! the CPU runs. What the packet adds is memory-level parallelism: the four corner fetches of
//! a packet's cells go out as four gathers, so the misses of 8 or 16 rays overlap instead of
//! queueing behind one another. A lane whose ray has finished (hit, left the field, or never
//! entered it) is refilled from the tile's next pixels once a quarter of the packet is idle,
//! so the packet stays full while a tile has rays left.

use hc_field::Sample;

use crate::camera::RayGen32;
use crate::distance::DistanceBuffer;
use crate::params::Recon;
use crate::tile::Tile;
use crate::traverse::{CastField, GridRay, Hit, RayStats};

/// Which kernel casts the primary rays of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Kernel {
    /// One ray at a time (every method; the twin of the packet kernels).
    Scalar,
    /// 8-ray AVX2 packets (with F16C) for `raster`, `oracle`, `hybrid`, `quadtree` (others run
    /// scalar).
    Avx2,
    /// 16-ray AVX-512 packets for `raster`, `oracle`, `hybrid`, `quadtree` (others scalar).
    Avx512,
    /// The best this CPU runs: [`Kernel::Avx512`], else [`Kernel::Avx2`], else scalar.
    #[default]
    Auto,
}

impl Kernel {
    /// Every setting, in the order `--kernel` lists them.
    pub const ALL: [Kernel; 4] = [Kernel::Auto, Kernel::Avx512, Kernel::Avx2, Kernel::Scalar];

    /// The kernel that runs for this setting on this CPU: the one named where the CPU runs it,
    /// else the best packet kernel below it, else scalar.
    pub fn resolve(self) -> Kernel {
        match self {
            Kernel::Scalar => Kernel::Scalar,
            Kernel::Avx512 | Kernel::Auto if Kernel::Avx512.available() => Kernel::Avx512,
            Kernel::Avx512 | Kernel::Avx2 | Kernel::Auto if Kernel::Avx2.available() => {
                Kernel::Avx2
            }
            _ => Kernel::Scalar,
        }
    }
    /// Whether this CPU runs this kernel itself (`Auto` and `Scalar` always).
    pub fn available(self) -> bool {
        match self {
            Kernel::Scalar | Kernel::Auto => true,
            Kernel::Avx512 => avx512_available(),
            Kernel::Avx2 => avx2_available(),
        }
    }
    /// Whether this is a packet kernel ([`Kernel::Avx2`] or [`Kernel::Avx512`]).
    pub fn is_packet(self) -> bool {
        matches!(self, Kernel::Avx2 | Kernel::Avx512)
    }
    /// The packet kernels this CPU runs, widest first.
    pub fn packets_here() -> Vec<Kernel> {
        [Kernel::Avx512, Kernel::Avx2]
            .into_iter()
            .filter(|k| k.available())
            .collect()
    }
    /// The kernel's name (`scalar`, `avx2`, `avx512`, `auto`).
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
            Kernel::Auto => "auto",
        }
    }
    /// From a name.
    pub fn from_name(s: &str) -> Option<Kernel> {
        Kernel::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// Whether this CPU runs the AVX-512 packets.
pub fn avx512_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether this CPU runs the AVX2 packets (AVX2 and F16C).
pub fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("f16c")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// What the packet kernel hands back per pixel: the pixel, its hit, its ray (grid units),
/// whether it was cast at all (BYPASS pixels are not) and, when the kernel shaded it
/// ([`PacketShade`]), its colour. Generic, so the caller's code is inlined into the kernel.
pub trait Emit: FnMut(u32, u32, Option<Hit>, &GridRay<f32>, bool, Option<[u8; 4]>) {}
impl<F: FnMut(u32, u32, Option<Hit>, &GridRay<f32>, bool, Option<[u8; 4]>)> Emit for F {}

/// Shading the packets do themselves, a packet's pixels at a time, exactly as the scalar
/// `Frame` shading does for the same effects (bit for bit; `tests/packet.rs`): flat albedo or
/// either kind of normal lit by the sun, shadow rays towards it, fog, and the sky. Anything
/// more (texture, baked shadows) is shaded by the caller.
#[derive(Clone, Copy, Debug)]
pub struct PacketShade {
    /// Sky behind the terrain (else black).
    pub sky: bool,
    /// Sun shading from these normals (`None`: flat albedo).
    pub normals: Option<crate::params::NormalSource>,
    /// A shadow ray from every hit that faces the sun (`quadtree::occluded`, a packet at a time;
    /// needs `normals`).
    pub traced_shadows: bool,
    /// Fog of this distance ([`crate::shade::fog_amount`]).
    pub fog: Option<f32>,
    /// Colours.
    pub shading: crate::shade::Shading,
    /// The field's cell size.
    pub cell: f32,
}

/// Most cell-mipmap levels the kernels take (a field of 2^32 samples has at most 32; the
/// kernels hold every level's gather state in an array of this length).
pub const MAX_MIPS: usize = 32;

/// Whether [`cast_tile`] can run this field: cells to walk, and sample indices that fit 32
/// bits unsigned (grids up to 2^32 samples, 65536^2; past [`wide_gathers_from`] samples the
/// gathers form their byte offsets in 64 bits).
pub fn supports<S: Sample>(f: &CastField<'_, S>) -> bool {
    let fits = |n: usize| n <= (1usize << 32);
    f.h.width() >= 2
        && f.h.depth() >= 2
        && fits(f.h.storage().len())
        && f.mips.len() <= MAX_MIPS
        && f.mips.iter().all(|m| fits(m.storage().len()))
        && f.normals.is_none_or(|n| fits(n.len()))
}

/// Grids of at least this many samples are gathered with 64-bit offsets (two gathers of half
/// the lanes each; below it, one with signed 32-bit offsets, which reach 2^31 bytes: 2^29
/// f32 samples). `HC_WIDE_GATHERS_FROM=N` lowers it, for tests of the wide gathers on small
/// fields (read once).
pub fn wide_gathers_from() -> usize {
    static FROM: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *FROM.get_or_init(|| {
        std::env::var("HC_WIDE_GATHERS_FROM")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(1 << 29)
    })
}

/// Whether [`cast_tile`] can run an image of this size: a lane holds its pixel in 16 bits a
/// coordinate, and the distance buffer's byte offsets must fit the gathers' signed 32 bits
/// (at most 2^29 pixels: 23170^2; larger supersampled frames cast one ray at a time).
pub fn fits(width: u32, height: u32) -> bool {
    width <= 0xffff && height <= 0xffff && u64::from(width) * u64::from(height) < (1 << 29)
}

/// Where each pixel's ray starts, for [`cast_tile`].
#[derive(Clone, Copy, Debug)]
pub enum Starts<'a> {
    /// The frame's distance buffer (`raster`, `hybrid`, `oracle` after a distance stage).
    Frame(&'a DistanceBuffer),
    /// The tile's own buffer of `t_start` values, row-major and `tile.w` wide (starts
    /// rasterized by the cast job itself, [`crate::TileRaster`]).
    Tile(&'a [f32]),
    /// Every ray at the eye, `t = 0` (`quadtree`, which is `hybrid` from 0: the same walk).
    Eye,
}

impl Starts<'_> {
    /// The start of pixel `(px, py)` of `tile` (the scalar kernel's read; the packets gather
    /// the same values).
    #[inline]
    pub fn at(&self, tile: Tile, px: u32, py: u32) -> f32 {
        match self {
            Starts::Frame(dist) => dist.get(px, py),
            Starts::Tile(t) => t[((py - tile.y0) * tile.w + (px - tile.x0)) as usize],
            Starts::Eye => 0.0,
        }
    }
}

/// How the packets walk from each ray's start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Walk {
    /// Cell by cell (`raster`, `oracle`).
    Cells,
    /// Through the max mipmap (`hybrid`).
    Mipmap,
}

/// Casts every pixel of `tile` with `raster` (or `hybrid`, by `walk`) from `starts` in the
/// packets of `kernel` ([`Kernel::Avx512`] or [`Kernel::Avx2`]), calling `emit` for each pixel
/// as its ray finishes (in no particular order), shaded when `shade` says how. Work counters
/// go to `stats` (shadow rays' walks included) and `effects`.
///
/// # Panics
/// If `kernel` is not a packet kernel this CPU runs ([`Kernel::is_packet`],
/// [`Kernel::available`]), or [`supports`] is false for `f`, or [`fits`] for the image, or
/// `tile` is not inside a [`Starts::Frame`] buffer, or a [`Starts::Tile`] buffer is smaller
/// than the tile (all callers' bugs: check [`Kernel::resolve`], [`supports`] and [`fits`]
/// first).
#[allow(clippy::too_many_arguments)]
pub fn cast_tile<S: Sample>(
    kernel: Kernel,
    f: &CastField<'_, S>,
    recon: Recon,
    rays: &RayGen32,
    starts: Starts<'_>,
    walk: Walk,
    tile: Tile,
    shade: Option<&PacketShade>,
    stats: &mut RayStats,
    effects: &mut crate::shade::EffectStats,
    emit: &mut impl Emit,
) {
    assert!(
        kernel.is_packet() && kernel.available(),
        "no {} packets on this CPU",
        kernel.name()
    );
    assert!(supports(f), "field unsupported by the packet kernel");
    match starts {
        Starts::Frame(dist) => {
            assert!(tile.x0 + tile.w <= dist.width && tile.y0 + tile.h <= dist.height);
            assert!(
                fits(dist.width, dist.height),
                "image too large for the packet kernel"
            );
        }
        Starts::Tile(t) => assert!(t.len() >= (tile.w * tile.h) as usize),
        Starts::Eye => {}
    }
    assert!(
        fits(tile.x0 + tile.w, tile.y0 + tile.h),
        "image too large for the packet kernel"
    );
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the kernel's instruction set is present (asserted above); the field, tile and
    // buffer invariants the kernel relies on are the ones just asserted.
    unsafe {
        if kernel == Kernel::Avx512 {
            avx512::cast_tile(
                f, recon, rays, starts, walk, tile, shade, stats, effects, emit,
            );
        } else {
            avx2::cast_tile(
                f, recon, rays, starts, walk, tile, shade, stats, effects, emit,
            );
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
#[cfg(target_arch = "x86_64")]
mod kernel;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_limits_keep_offsets_in_32_bits() {
        assert!(fits(800, 600) && fits(16384, 16384) && fits(23170, 23170) && fits(65535, 1));
        assert!(!fits(65536, 1) && !fits(1, 65536) && !fits(32768, 32768) && !fits(23171, 23171));
    }
}
