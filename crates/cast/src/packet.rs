//! SIMD ray packets: `raster`'s walk (paper section 6.4, Eq. 2: each ray starts at the
//! distance buffer's `t_start`, then a cell DDA with the exact surface test, through the max
//! mipmap after `raster::CELLS_BEFORE_MIPMAP` cells), `hybrid`'s (the max mipmap from
//! `t_start`) and the shadow rays' (the max mipmap from the hit's cell) over 16 rays at once
//! in AVX-512 registers, chosen at run time.
//!
//! Each lane runs exactly the scalar [`crate::raster::cast_raster`] (or `cast_hybrid`,
//! `quadtree::occluded`) on the ray
//! [`crate::RayGen32::ray`] gives its pixel: the same operations in the same order (no fused
//! multiply-add, IEEE division and square root), so a lane's hit is bit for bit the scalar
//! twin's, and `crates/cast/tests/packet.rs` holds them equal on every pixel. What the packet
//! adds is memory-level parallelism: the four corner fetches of 16 cells go out as four
//! gathers, so the misses of 16 rays overlap instead of queueing behind one another. A lane
//! whose ray has finished (hit, left the field, or never entered it) is refilled from the
//! tile's next pixels once a quarter of the packet is idle, so the packet stays full while a
//! tile has rays left.

use hc_field::Sample;

use crate::camera::RayGen32;
use crate::distance::DistanceBuffer;
use crate::params::Recon;
use crate::render::Tile;
use crate::traverse::{CastField, GridRay, Hit, RayStats};

/// Which kernel casts the primary rays of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Kernel {
    /// One ray at a time (every method; the twin of the packet kernels).
    Scalar,
    /// 16-ray AVX-512 packets for `raster`, `oracle` and `hybrid` (other methods run scalar).
    Avx512,
    /// The best this CPU runs: [`Kernel::Avx512`] where available, else scalar.
    #[default]
    Auto,
}

impl Kernel {
    /// The kernel that runs for this setting on this CPU.
    pub fn resolve(self) -> Kernel {
        match self {
            Kernel::Scalar => Kernel::Scalar,
            Kernel::Avx512 | Kernel::Auto => {
                if avx512_available() {
                    Kernel::Avx512
                } else {
                    Kernel::Scalar
                }
            }
        }
    }
    /// The kernel's name (`scalar`, `avx512`, `auto`).
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Avx512 => "avx512",
            Kernel::Auto => "auto",
        }
    }
    /// From a name.
    pub fn from_name(s: &str) -> Option<Kernel> {
        [Kernel::Scalar, Kernel::Avx512, Kernel::Auto]
            .into_iter()
            .find(|k| k.name() == s)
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

/// Lanes per packet.
pub const LANES: usize = 16;

/// What the packet kernel hands back per pixel: the pixel, its hit, its ray (grid units),
/// whether it was cast at all (BYPASS pixels are not) and, when the kernel shaded it
/// ([`PacketShade`]), its colour. Generic, so the caller's code is inlined into the kernel.
pub trait Emit: FnMut(u32, u32, Option<Hit>, &GridRay<f32>, bool, Option<[u8; 4]>) {}
impl<F: FnMut(u32, u32, Option<Hit>, &GridRay<f32>, bool, Option<[u8; 4]>)> Emit for F {}

/// Shading the packets do themselves, 16 pixels at a time, exactly as the scalar
/// `Frame` shading does for the same effects (bit for bit; `tests/packet.rs`): flat albedo or
/// either kind of normal lit by the sun, shadow rays towards it, fog, and the sky. Anything
/// more (texture, baked shadows) is shaded by the caller.
#[derive(Clone, Copy, Debug)]
pub struct PacketShade {
    /// Sky behind the terrain (else black).
    pub sky: bool,
    /// Sun shading from these normals (`None`: flat albedo).
    pub normals: Option<crate::params::NormalSource>,
    /// A shadow ray from every hit that faces the sun (`quadtree::occluded`, 16 at a time;
    /// needs `normals`).
    pub traced_shadows: bool,
    /// Fog of this distance ([`crate::shade::fog_amount`]).
    pub fog: Option<f32>,
    /// Colours.
    pub shading: crate::shade::Shading,
    /// The field's cell size.
    pub cell: f32,
}

/// Whether [`cast_tile`] can run this field: cells to walk, and sample indices whose byte
/// offsets fit the gathers' signed 32-bit offsets (fields up to 2^29 samples, 23170^2).
pub fn supports<S: Sample>(f: &CastField<'_, S>) -> bool {
    f.h.width() >= 2 && f.h.depth() >= 2 && f.h.storage().len() < (1usize << 29)
}

/// Whether [`cast_tile`] can run an image of this size: a lane holds its pixel in 16 bits a
/// coordinate, and the distance buffer's byte offsets must fit the gathers' signed 32 bits
/// (at most 2^29 pixels: 23170^2; larger supersampled frames cast one ray at a time).
pub fn fits(width: u32, height: u32) -> bool {
    width <= 0xffff && height <= 0xffff && u64::from(width) * u64::from(height) < (1 << 29)
}

/// How the packets walk from each ray's start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Walk {
    /// Cell by cell (`raster`, `oracle`).
    Cells,
    /// Through the max mipmap (`hybrid`).
    Mipmap,
}

/// Casts every pixel of `tile` with `raster` (or `hybrid`, by `walk`) from `dist` in AVX-512
/// packets, calling `emit`
/// for each pixel as its ray finishes (in no particular order), shaded when `shade` says how.
/// Work counters go to `stats` (shadow rays' walks included) and `effects`.
///
/// # Panics
/// If the CPU lacks AVX-512F, or [`supports`] is false for `f`, or [`fits`] for `dist`, or
/// `tile` is not inside `dist` (all callers' bugs: check [`Kernel::resolve`], [`supports`] and
/// [`fits`] first).
#[allow(clippy::too_many_arguments)]
pub fn cast_tile<S: Sample>(
    f: &CastField<'_, S>,
    recon: Recon,
    rays: &RayGen32,
    dist: &DistanceBuffer,
    walk: Walk,
    tile: Tile,
    shade: Option<&PacketShade>,
    stats: &mut RayStats,
    effects: &mut crate::shade::EffectStats,
    emit: &mut impl Emit,
) {
    assert!(
        avx512_available() && supports(f),
        "packet kernel unsupported here"
    );
    assert!(tile.x0 + tile.w <= dist.width && tile.y0 + tile.h <= dist.height);
    assert!(
        fits(dist.width, dist.height),
        "image too large for the packet kernel"
    );
    #[cfg(target_arch = "x86_64")]
    // SAFETY: AVX-512F is present (asserted above); the field, tile and buffer invariants the
    // kernel relies on are the ones just asserted.
    unsafe {
        avx512::cast_tile(
            f, recon, rays, dist, walk, tile, shade, stats, effects, emit,
        );
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::{
        __m512, __m512i, __mmask16, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ,
        _CMP_NGT_UQ, _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEG_INF, _mm512_abs_ps, _mm512_add_epi32,
        _mm512_add_ps, _mm512_and_si512, _mm512_andnot_si512, _mm512_castps_si512,
        _mm512_castsi512_ps, _mm512_cmp_ps_mask, _mm512_cmpge_epi32_mask, _mm512_cmplt_epi32_mask,
        _mm512_cvtepi32_ps, _mm512_cvttps_epi32, _mm512_div_ps, _mm512_mask_add_epi32,
        _mm512_mask_add_ps, _mm512_mask_blend_ps, _mm512_mask_i32gather_epi32,
        _mm512_mask_i32gather_ps, _mm512_mask_mov_epi32, _mm512_maskz_expand_epi32,
        _mm512_max_epi32, _mm512_max_ps, _mm512_min_epi32, _mm512_min_ps, _mm512_mul_ps,
        _mm512_mullo_epi32, _mm512_or_si512, _mm512_roundscale_ps, _mm512_set1_epi32,
        _mm512_set1_ps, _mm512_setr_epi32, _mm512_setzero_ps, _mm512_setzero_si512,
        _mm512_slli_epi32, _mm512_sllv_epi32, _mm512_sqrt_ps, _mm512_srlv_epi32, _mm512_storeu_ps,
        _mm512_storeu_si512, _mm512_sub_epi32, _mm512_sub_ps, _mm512_xor_si512,
    };
    use std::arch::x86_64::{_mm512_cmpeq_epi32_mask, _mm512_mask_sub_epi32, _mm512_srav_epi32};
    use std::arch::x86_64::{_mm512_cvtepi32_epi16, _mm512_cvtph_ps, _mm512_srli_epi32};
    use std::arch::x86_64::{
        _mm512_loadu_ps, _mm512_loadu_si512, _mm512_mask_compressstoreu_epi32,
        _mm512_mask_compressstoreu_ps,
    };

    use hc_field::{Sample, SampleKind};

    use super::{Emit, LANES, PacketShade, Walk};
    use crate::camera::RayGen32;
    use crate::distance::{BYPASS, DistanceBuffer, INSIDE};
    use crate::params::Recon;
    use crate::render::Tile;
    use crate::surface::SurfaceKind;
    use crate::traverse::{CastField, GridRay, Hit, RayStats, y_slack};

    /// Refill idle lanes once at least this many are idle.
    const REFILL_AT: u32 = 4;
    /// Packets in flight per thread (1, 2 and 4 measured the same: the gathers' latency is
    /// already overlapped within one).
    const PACKETS: usize = 1;

    /// One packet's per-lane state: the ray (grid units; the origin is the eye, shared) and
    /// the DDA of [`crate::traverse::Dda`].
    #[derive(Clone, Copy)]
    struct Lanes {
        pix: __m512i,
        dx: __m512,
        dy: __m512,
        dz: __m512,
        c: __m512i,
        r: __m512i,
        sx: __m512i,
        sz: __m512i,
        t: __m512,
        tmx: __m512,
        tmz: __m512,
        tdx: __m512,
        tdz: __m512,
        tend: __m512,
        /// Cells walked.
        n: __m512i,
        active: __mmask16,
    }

    impl Lanes {
        /// No lane active, everything zero.
        #[target_feature(enable = "avx512f")]
        #[inline]
        fn empty() -> Self {
            let (z, zi) = (_mm512_setzero_ps(), _mm512_setzero_si512());
            Lanes {
                pix: zi,
                dx: z,
                dy: z,
                dz: z,
                c: zi,
                r: zi,
                sx: zi,
                sz: zi,
                t: z,
                tmx: z,
                tmz: z,
                tdx: z,
                tdz: z,
                tend: z,
                n: zi,
                active: 0,
            }
        }
    }

    /// One stored grid as the gathers read it: its samples, their quantization and the
    /// layout's constants in every lane.
    struct Level<S> {
        data: *const S,
        quant: hc_field::Quant,
        /// Index of the last pair of 16-bit samples (`storage().len() - 2`, at least 0).
        last_pair: __m512i,
        /// The only sample of a 16-bit grid that stores one (no pair to gather a word of).
        single: Option<f32>,
        shift: __m512i,
        shift2: __m512i,
        low: __m512i,
        tiles_x: __m512i,
    }

    impl<S: Sample> Level<S> {
        /// The gather state of `v`.
        #[target_feature(enable = "avx512f")]
        #[inline]
        fn of(v: &hc_field::TypedView<'_, S>) -> Self {
            let layout = v.layout();
            let s = layout.shift() as i32;
            let n = v.storage().len();
            Level {
                data: v.storage().as_ptr(),
                quant: v.quant(),
                last_pair: _mm512_set1_epi32(n.saturating_sub(2) as i32),
                single: (n < 2 && S::KIND == SampleKind::U16).then(|| v.get(0, 0)),
                shift: _mm512_set1_epi32(s),
                shift2: _mm512_set1_epi32(2 * s),
                low: _mm512_set1_epi32((1 << s) - 1),
                tiles_x: _mm512_set1_epi32(layout.tiles_x() as i32),
            }
        }
    }

    /// What is the same for every lane of a tile.
    struct Ctx<'a, S> {
        /// The heights.
        h: Level<S>,
        /// The cell mipmap's levels 1.. (`CastField::mips`), read by shadow rays.
        mips: &'a [hc_field::TypedView<'a, S>],
        /// Max-mipmap walks' work (shadow rays, `hybrid`): nodes visited, surface tests.
        walk_work: std::cell::Cell<[u64; 2]>,
        /// Shadow rays cast.
        shadow_rays: std::cell::Cell<u64>,
        cells_x: __m512i,
        cells_z: __m512i,
        /// The eye in grid units (`GridRay::new`'s origin): the origin of every lane's ray.
        og: [f32; 3],
        lo: [f32; 3],
        hi: [f32; 3],
        inv_cell: f32,
        recon: Recon,
        rays: &'a RayGen32,
        dist: &'a DistanceBuffer,
        tile: Tile,
        shade: Option<&'a PacketShade>,
        /// Water's RGBA8 when flat, and albedo.
        water_rgba: u32,
        /// The baked normals (`CastField::normals`), row-major, `width` words a row.
        normals: Option<&'a [u32]>,
        width: __m512i,
    }

    #[target_feature(enable = "avx512f")]
    #[inline]
    fn splat(x: f32) -> __m512 {
        _mm512_set1_ps(x)
    }
    /// `-x` (the sign flipped, as Rust's `-` does; not `0 - x`, which differs on zeros).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn neg(x: __m512) -> __m512 {
        _mm512_castsi512_ps(_mm512_xor_si512(
            _mm512_castps_si512(x),
            _mm512_set1_epi32(i32::MIN),
        ))
    }

    /// `a < b`, ordered.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn lt(a: __m512, b: __m512) -> __mmask16 {
        _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b)
    }
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn le(a: __m512, b: __m512) -> __mmask16 {
        _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b)
    }
    /// `k ? b : a`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn sel(k: __mmask16, a: __m512, b: __m512) -> __m512 {
        _mm512_mask_blend_ps(k, a, b)
    }
    /// Floor (exact, no exceptions).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn floor(a: __m512) -> __m512 {
        _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(a)
    }

    impl<S: Sample> Level<S> {
        /// [`hc_field::TileLayout::index`] of `(c, r)`, lane by lane.
        #[target_feature(enable = "avx512f")]
        #[inline]
        fn index(&self, c: __m512i, r: __m512i) -> __m512i {
            let tile = _mm512_add_epi32(
                _mm512_mullo_epi32(_mm512_srlv_epi32(r, self.shift), self.tiles_x),
                _mm512_srlv_epi32(c, self.shift),
            );
            let within = _mm512_or_si512(
                _mm512_sllv_epi32(_mm512_and_si512(r, self.low), self.shift),
                _mm512_and_si512(c, self.low),
            );
            _mm512_or_si512(_mm512_sllv_epi32(tile, self.shift2), within)
        }

        /// Heights at `idx` for the lanes of `k` (0 elsewhere), decoded as `Sample::decode`.
        #[target_feature(enable = "avx512f")]
        #[inline]
        unsafe fn fetch(&self, k: __mmask16, idx: __m512i) -> __m512 {
            match S::KIND {
                // SAFETY (every arm): the caller's indices are of samples inside the grid, so
                // inside `storage()`; a 16-bit grid of one sample is not read at all.
                SampleKind::F32 => unsafe {
                    _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), k, idx, self.data.cast())
                },
                SampleKind::U16 if self.single.is_some() => {
                    _mm512_mask_blend_ps(k, z(), splat(self.single.unwrap_or(0.0)))
                }
                SampleKind::U16 => {
                    // The 32-bit word at sample min(idx, n - 2) holds the sample (low half) or,
                    // for the last sample only, its predecessor and it (high half): never a
                    // byte outside the storage, and no alignment needed.
                    let at = _mm512_min_epi32(idx, self.last_pair);
                    let words = unsafe {
                        _mm512_mask_i32gather_epi32::<2>(
                            _mm512_setzero_si512(),
                            k,
                            at,
                            self.data.cast(),
                        )
                    };
                    let half = _mm512_slli_epi32::<4>(_mm512_sub_epi32(idx, at));
                    let q =
                        _mm512_and_si512(_mm512_srlv_epi32(words, half), _mm512_set1_epi32(0xffff));
                    _mm512_add_ps(
                        splat(self.quant.offset),
                        _mm512_mul_ps(splat(self.quant.scale), _mm512_cvtepi32_ps(q)),
                    )
                }
            }
        }
    }

    /// The RGBA8 colours of the lanes as `Frame`'s scalar shading makes them (see
    /// [`PacketShade`]): misses (`hit` none) the sky or black, hits at `t` in cells with
    /// corners `h` flat or lit by the patch normal.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn colours<S: Sample>(
        ctx: &Ctx<'_, S>,
        sh: &PacketShade,
        l: &Lanes,
        k: __mmask16,
        hit: Option<(__m512, [__m512; 4])>,
    ) -> __m512i {
        let tb = crate::shade::tables();
        let black = _mm512_set1_epi32(u32::from_le_bytes([0, 0, 0, 255]) as i32);
        let lut = |x: __m512| {
            // shade::lut_index
            let i = _mm512_cvttps_epi32(_mm512_add_ps(
                _mm512_mul_ps(clamp01(x), splat((crate::shade::COLOUR_LUT - 1) as f32)),
                splat(0.5),
            ));
            _mm512_min_epi32(i, _mm512_set1_epi32(crate::shade::COLOUR_LUT as i32 - 1))
        };
        // SAFETY (every gather): indices are table entries (clamped into 0..COLOUR_LUT, times
        // 3 plus 0..3 for the albedo's three channels).
        let Some((t, h)) = hit else {
            if !sh.sky {
                return black;
            }
            return unsafe {
                _mm512_mask_i32gather_epi32::<4>(black, k, lut(l.dy), tb.sky.as_ptr().cast())
            };
        };
        let s = &sh.shading;
        let y = _mm512_add_ps(splat(ctx.og[1]), _mm512_mul_ps(l.dy, t));
        let water = match s.sea_level {
            Some(sea) => le(y, splat(sea + 0.05)),
            None => 0,
        };
        let idx = lut(_mm512_div_ps(
            _mm512_sub_ps(y, splat(s.ramp.0)),
            splat(s.ramp.1 - s.ramp.0),
        ));
        let px = _mm512_add_ps(splat(ctx.og[0]), _mm512_mul_ps(l.dx, t));
        let pz = _mm512_add_ps(splat(ctx.og[2]), _mm512_mul_ps(l.dz, t));
        // The light a hit's albedo is multiplied by (none without normals: shade_hit's albedo
        // alone).
        let light = match sh.normals {
            None if sh.fog.is_none() => {
                // Flat albedo: one table entry a pixel (Frame::finish's flat_rgba).
                let flat = unsafe {
                    _mm512_mask_i32gather_epi32::<4>(black, k, idx, tb.flat.as_ptr().cast())
                };
                return _mm512_mask_mov_epi32(
                    flat,
                    water,
                    _mm512_set1_epi32(ctx.water_rgba as i32),
                );
            }
            None => None,
            Some(source) => {
                // SAFETY: the hit lanes' cells are cells of the grid.
                let n = unsafe { normal(ctx, source, l, k, px, pz, h, splat(sh.cell)) };
                let mut diffuse = _mm512_max_ps(
                    _mm512_add_ps(
                        _mm512_add_ps(
                            _mm512_mul_ps(n[0], splat(s.sun.x)),
                            _mm512_mul_ps(n[1], splat(s.sun.y)),
                        ),
                        _mm512_mul_ps(n[2], splat(s.sun.z)),
                    ),
                    z(),
                );
                if sh.traced_shadows {
                    // Frame::in_shadow: from just above the hit (along the normal) to the sun.
                    let lit = k & lt(z(), diffuse);
                    if lit != 0 {
                        let cell = sh.cell;
                        let lift = _mm512_add_ps(
                            splat(1e-3 * cell),
                            _mm512_mul_ps(splat(1e-5), _mm512_abs_ps(y)),
                        );
                        let inv = splat(1.0 / cell);
                        let world = |p: __m512, scale: f32, n: __m512| {
                            _mm512_add_ps(_mm512_mul_ps(p, splat(scale)), _mm512_mul_ps(n, lift))
                        };
                        let o = [
                            _mm512_mul_ps(world(px, cell, n[0]), inv),
                            _mm512_add_ps(y, _mm512_mul_ps(n[1], lift)),
                            _mm512_mul_ps(world(pz, cell, n[2]), inv),
                        ];
                        let sun = [s.sun.x * (1.0 / cell), s.sun.y, s.sun.z * (1.0 / cell)];
                        let hidden = occluded(ctx, lit, o, sun);
                        diffuse = sel(hidden, diffuse, z());
                        ctx.shadow_rays
                            .set(ctx.shadow_rays.get() + u64::from(lit.count_ones()));
                    }
                }
                Some(_mm512_add_ps(
                    splat(s.ambient),
                    _mm512_mul_ps(splat(1.0 - s.ambient), diffuse),
                ))
            }
        };
        // shade::fog_amount, and the lerp towards the fog's colour.
        let fog = sh.fog.map(|fog| {
            let k = _mm512_sub_ps(splat(1.0), exp_neg(_mm512_div_ps(t, splat(fog))));
            (k, _mm512_sub_ps(splat(1.0), k))
        });
        let water_albedo = crate::shade::WATER.to_array();
        let fog_colour = crate::shade::FOG.to_array();
        let idx3 = _mm512_mullo_epi32(idx, _mm512_set1_epi32(3));
        let mut out = _mm512_set1_epi32(i32::from_le_bytes([0, 0, 0, 255]));
        for (ch, &w) in water_albedo.iter().enumerate() {
            let a = unsafe {
                _mm512_mask_i32gather_ps::<4>(
                    z(),
                    k,
                    _mm512_add_epi32(idx3, _mm512_set1_epi32(ch as i32)),
                    tb.albedo.as_ptr().cast(),
                )
            };
            let a = sel(water, a, splat(w));
            let mut lin = match light {
                Some(light) => _mm512_mul_ps(a, light),
                None => a,
            };
            if let Some((k, keep)) = fog {
                lin = _mm512_add_ps(
                    _mm512_mul_ps(lin, keep),
                    _mm512_mul_ps(splat(fog_colour[ch]), k),
                );
            }
            // shade::to_srgb8
            let si = _mm512_cvttps_epi32(_mm512_mul_ps(
                clamp01(lin),
                splat(crate::shade::COLOUR_LUT as f32 - 1.0),
            ));
            let byte = unsafe {
                _mm512_mask_i32gather_epi32::<4>(
                    _mm512_setzero_si512(),
                    k,
                    si,
                    tb.srgb.as_ptr().cast(),
                )
            };
            out = _mm512_or_si512(
                out,
                _mm512_sllv_epi32(byte, _mm512_set1_epi32(8 * ch as i32)),
            );
        }
        out
    }

    /// The unit normal at the hit lanes `k` (hit points `px, pz` in grid units, in cells with
    /// corners `h`) from `source`: `shade::normal` or `shade::smooth_normal`.
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn normal<S: Sample>(
        ctx: &Ctx<'_, S>,
        source: crate::params::NormalSource,
        l: &Lanes,
        k: __mmask16,
        px: __m512,
        pz: __m512,
        h: [__m512; 4],
        cell: __m512,
    ) -> [__m512; 3] {
        let u = clamp01(_mm512_sub_ps(px, _mm512_cvtepi32_ps(l.c)));
        let v = clamp01(_mm512_sub_ps(pz, _mm512_cvtepi32_ps(l.r)));
        let (nx, nz) = match source {
            crate::params::NormalSource::Cell => {
                // shade::normal: the patch's gradient at the hit point.
                let b = _mm512_sub_ps(h[1], h[0]);
                let c = _mm512_sub_ps(h[2], h[0]);
                let e = _mm512_add_ps(_mm512_sub_ps(_mm512_sub_ps(h[0], h[1]), h[2]), h[3]);
                (
                    neg(_mm512_div_ps(_mm512_add_ps(b, _mm512_mul_ps(e, v)), cell)),
                    neg(_mm512_div_ps(_mm512_add_ps(c, _mm512_mul_ps(e, u)), cell)),
                )
            }
            source => {
                // shade::smooth_normal: central-difference gradients at the four corners,
                // blended; shade::baked_normal: the same blend of the baked gradients.
                let one = _mm512_set1_epi32(1);
                let (c1, r1) = (_mm512_add_epi32(l.c, one), _mm512_add_epi32(l.r, one));
                let corners = [(l.c, l.r), (c1, l.r), (l.c, r1), (c1, r1)];
                let g = match (source, ctx.normals) {
                    (crate::params::NormalSource::Baked, Some(words)) => corners.map(|(c, r)| {
                        // SAFETY: a hit cell's corners are samples of the grid, and the map
                        // has one word a sample, `width` a row.
                        unsafe { baked_gradient(ctx, words, k, c, r) }
                    }),
                    // SAFETY: every sample is clamped into the grid.
                    _ => corners.map(|(c, r)| unsafe { vertex_gradient(ctx, k, c, r, cell) }),
                };
                let [g00, g10, g01, g11] = g;
                let lerp = |a: __m512, b: __m512, t: __m512| {
                    _mm512_add_ps(a, _mm512_mul_ps(_mm512_sub_ps(b, a), t))
                };
                let gx = lerp(lerp(g00.0, g10.0, u), lerp(g01.0, g11.0, u), v);
                let gz = lerp(lerp(g00.1, g10.1, u), lerp(g01.1, g11.1, u), v);
                (neg(gx), neg(gz))
            }
        };
        let one = splat(1.0);
        let len = _mm512_sqrt_ps(_mm512_add_ps(
            _mm512_add_ps(_mm512_mul_ps(nx, nx), _mm512_mul_ps(one, one)),
            _mm512_mul_ps(nz, nz),
        ));
        let inv = _mm512_div_ps(one, len);
        [
            _mm512_mul_ps(nx, inv),
            _mm512_mul_ps(one, inv),
            _mm512_mul_ps(nz, inv),
        ]
    }

    /// `shade::exp_neg`, lane by lane (the same operations in the same order).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn exp_neg(x: __m512) -> __m512 {
        use crate::shade::{EXP_P, LN2_HI, LN2_LO};
        const LOG2E: f32 = std::f32::consts::LOG2_E;
        let v = _mm512_min_ps(_mm512_max_ps(neg(x), splat(-87.0)), z());
        let n = floor(_mm512_add_ps(_mm512_mul_ps(v, splat(LOG2E)), splat(0.5)));
        let r = _mm512_sub_ps(
            _mm512_sub_ps(v, _mm512_mul_ps(n, splat(LN2_HI))),
            _mm512_mul_ps(n, splat(LN2_LO)),
        );
        let zz = _mm512_mul_ps(r, r);
        let mut p = splat(EXP_P[0]);
        for &c in &EXP_P[1..] {
            p = _mm512_add_ps(_mm512_mul_ps(p, r), splat(c));
        }
        let scale = _mm512_castsi512_ps(_mm512_slli_epi32::<23>(_mm512_add_epi32(
            _mm512_cvttps_epi32(n),
            _mm512_set1_epi32(127),
        )));
        let e = _mm512_mul_ps(
            _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(p, zz), r), splat(1.0)),
            scale,
        );
        sel(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(x, splat(87.0)), e, z())
    }

    /// Which of the shadow rays of lanes `k` — origins `o` and the shared direction `d`, grid
    /// units — something hides: `quadtree::occluded` lane by lane (the clip to the field's
    /// box, then [`mip_walk`] from each origin's own cell).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn occluded<S: Sample>(
        ctx: &Ctx<'_, S>,
        k: __mmask16,
        o: [__m512; 3],
        d: [f32; 3],
    ) -> __mmask16 {
        // CastField::clip from 0.
        let mut t0 = z();
        let mut t1 = splat(f32::INFINITY);
        let mut a = k;
        for i in 0..3 {
            let (lo, hi) = (splat(ctx.lo[i]), splat(ctx.hi[i]));
            if d[i] == 0.0 {
                a &= !(lt(o[i], lo) | lt(hi, o[i]));
                continue;
            }
            let dk = splat(d[i]);
            let p = _mm512_div_ps(_mm512_sub_ps(lo, o[i]), dk);
            let q = _mm512_div_ps(_mm512_sub_ps(hi, o[i]), dk);
            let pq = lt(p, q);
            t0 = _mm512_max_ps(t0, sel(pq, q, p));
            t1 = _mm512_min_ps(t1, sel(pq, p, q));
        }
        a &= le(t0, t1);
        if a == 0 {
            return 0;
        }
        mip_walk(
            ctx,
            a,
            o,
            [splat(d[0]), splat(d[1]), splat(d[2])],
            t0,
            t1,
            0,
        )
        .hit
    }

    /// Where [`mip_walk`]'s rays hit.
    struct WalkHits {
        /// The lanes that hit.
        hit: __mmask16,
        /// Their distances.
        t: __m512,
        /// Their cells.
        c: __m512i,
        r: __m512i,
        /// Their cells' corner heights.
        h: [__m512; 4],
    }

    /// The max-mipmap walk of `quadtree`'s `walk_from` for the rays of lanes `a` (origins `o`,
    /// directions `d`, grid units) over `[t0, t1]` (already clipped to the field's box),
    /// begun at level `start` (at most the top): each lane's node is skipped (the walk moves
    /// into its neighbour across the exit face and up a level) where the ray stays above the
    /// node's maximum, else entered (down a level), and cells get the exact surface test.
    /// The same operations in the same order as `NodeWalk`, so a lane's hit is the scalar
    /// walk's bit for bit. Lanes at different levels fetch their nodes' maxima with one gather
    /// per level present (each level has its own layout). Nodes visited and tests go to
    /// `ctx.walk_work`.
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn mip_walk<S: Sample>(
        ctx: &Ctx<'_, S>,
        mut a: __mmask16,
        o: [__m512; 3],
        d: [__m512; 3],
        t0: __m512,
        t1: __m512,
        start: usize,
    ) -> WalkHits {
        let (cells_x, cells_z) = (ctx.cells_x, ctx.cells_z);
        let (one, zi) = (_mm512_set1_epi32(1), _mm512_setzero_si512());
        // NodeWalk::new.
        let cell_of = |i: usize, n: __m512i| {
            let p = _mm512_add_ps(o[i], _mm512_mul_ps(d[i], t0));
            _mm512_cvttps_epi32(_mm512_min_ps(
                _mm512_max_ps(floor(p), z()),
                _mm512_sub_ps(_mm512_cvtepi32_ps(n), splat(1.0)),
            ))
        };
        let (mut c, mut r) = (cell_of(0, cells_x), cell_of(2, cells_z));
        let top = ctx.mips.len();
        let mut m = _mm512_set1_epi32(start.min(top) as i32);
        let top = _mm512_set1_epi32(top as i32);
        let mut t = t0;
        let tend = t1;
        // Per axis: moving (d != 0), forward (d > 0), and 1/d (0 when not moving).
        let axis = |di: __m512| {
            let moving = !_mm512_cmp_ps_mask::<_CMP_EQ_OQ>(di, z());
            let forward = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(di, z());
            (
                moving,
                forward,
                sel(moving, z(), _mm512_div_ps(splat(1.0), di)),
            )
        };
        let (mx, fx, inv_x) = axis(d[0]);
        let (mz, fz, inv_z) = axis(d[2]);
        let mut out = WalkHits {
            hit: 0,
            t: z(),
            c: zi,
            r: zi,
            h: [z(); 4],
        };
        let mut work = ctx.walk_work.get();
        while a != 0 {
            // NodeWalk::done.
            let done = _mm512_cmplt_epi32_mask(c, zi)
                | _mm512_cmplt_epi32_mask(r, zi)
                | _mm512_cmpge_epi32_mask(c, cells_x)
                | _mm512_cmpge_epi32_mask(r, cells_z)
                | _mm512_cmp_ps_mask::<_CMP_GT_OQ>(t, tend);
            a &= !done;
            if a == 0 {
                break;
            }
            work[0] += u64::from(a.count_ones());
            // NodeWalk::node: the node and the planes of its far faces.
            let (nc, nr) = (_mm512_srav_epi32(c, m), _mm512_srav_epi32(r, m));
            let face = |n: __m512i, moving: __mmask16, forward: __mmask16, oi: __m512, inv| {
                let n = _mm512_mask_add_epi32(n, forward, n, one);
                let t = _mm512_mul_ps(
                    _mm512_sub_ps(_mm512_cvtepi32_ps(_mm512_sllv_epi32(n, m)), oi),
                    inv,
                );
                sel(moving, splat(f32::INFINITY), t)
            };
            let t_x = face(nc, mx, fx, o[0], inv_x);
            let t_z = face(nr, mz, fz, o[2], inv_z);
            let t_exit = _mm512_max_ps(_mm512_min_ps(_mm512_min_ps(t_x, t_z), tend), t);
            // The node's maximum: the cell's corners at level 0, the stored levels above.
            let cells = a & _mm512_cmpeq_epi32_mask(m, zi);
            let mut node_max = z();
            let mut h = [z(); 4];
            if cells != 0 {
                let (c1, r1) = (_mm512_add_epi32(c, one), _mm512_add_epi32(r, one));
                // SAFETY: the walk's cells are cells of the grid (not done).
                h = unsafe {
                    [
                        ctx.h.fetch(cells, ctx.h.index(c, r)),
                        ctx.h.fetch(cells, ctx.h.index(c1, r)),
                        ctx.h.fetch(cells, ctx.h.index(c, r1)),
                        ctx.h.fetch(cells, ctx.h.index(c1, r1)),
                    ]
                };
                node_max = _mm512_max_ps(_mm512_max_ps(h[0], h[1]), _mm512_max_ps(h[2], h[3]));
            }
            let mut nodes = a & !cells;
            for (i, level) in ctx.mips.iter().enumerate() {
                if nodes == 0 {
                    break;
                }
                let at = nodes & _mm512_cmpeq_epi32_mask(m, _mm512_set1_epi32(i as i32 + 1));
                if at != 0 {
                    let level = Level::of(level);
                    // SAFETY: a node of level i + 1 containing a cell of the grid is a sample
                    // of that level.
                    let v = unsafe { level.fetch(at, level.index(nc, nr)) };
                    node_max = sel(at, node_max, v);
                    nodes &= !at;
                }
            }
            let ya = _mm512_add_ps(o[1], _mm512_mul_ps(d[1], t));
            let y_low = _mm512_min_ps(ya, _mm512_add_ps(o[1], _mm512_mul_ps(d[1], t_exit)));
            let below = a & le(y_low, node_max);
            let down = below & !cells;
            m = _mm512_mask_sub_epi32(m, down, m, one);
            let test = below & cells;
            let mut hit: __mmask16 = 0;
            if test != 0 {
                work[1] += u64::from(test.count_ones());
                let seg = Seg {
                    u0: _mm512_sub_ps(
                        _mm512_add_ps(o[0], _mm512_mul_ps(d[0], t)),
                        _mm512_cvtepi32_ps(c),
                    ),
                    v0: _mm512_sub_ps(
                        _mm512_add_ps(o[2], _mm512_mul_ps(d[2], t)),
                        _mm512_cvtepi32_ps(r),
                    ),
                    y0: ya,
                    du: d[0],
                    dv: d[2],
                    dy: d[1],
                    s_max: _mm512_sub_ps(t_exit, t),
                };
                let (found, s) = surface_hit(ctx.recon, h, &seg, t, test);
                hit = test & found;
                if hit != 0 {
                    out.hit |= hit;
                    out.t = sel(hit, out.t, _mm512_add_ps(t, s));
                    out.c = _mm512_mask_mov_epi32(out.c, hit, c);
                    out.r = _mm512_mask_mov_epi32(out.r, hit, r);
                    for (dst, v) in out.h.iter_mut().zip(h) {
                        *dst = sel(hit, *dst, v);
                    }
                }
            }
            // Past the hits and descents: lanes whose node ends the ray are done, the rest
            // skip it (NodeWalk::skip).
            let rest = a & !down & !hit;
            let sk = rest & !_mm512_cmp_ps_mask::<_CMP_GE_OQ>(t_exit, tend);
            if sk != 0 {
                let span = _mm512_sub_epi32(_mm512_sllv_epi32(one, m), one);
                let (bc, br) = (_mm512_sllv_epi32(nc, m), _mm512_sllv_epi32(nr, m));
                let across = |n: __m512i, b: __m512i, forward: __mmask16| {
                    _mm512_mask_mov_epi32(
                        _mm512_sub_epi32(b, one),
                        forward,
                        _mm512_sllv_epi32(_mm512_add_epi32(n, one), m),
                    )
                };
                let along = |i: usize, b: __m512i, n: __m512i| {
                    let p = _mm512_add_ps(o[i], _mm512_mul_ps(d[i], t_exit));
                    let f = _mm512_cvttps_epi32(floor(p));
                    _mm512_min_epi32(
                        _mm512_min_epi32(_mm512_max_epi32(f, b), _mm512_add_epi32(b, span)),
                        _mm512_sub_epi32(n, one),
                    )
                };
                let xf = sk & le(t_x, t_z);
                let zf = sk & !xf;
                c = _mm512_mask_mov_epi32(c, xf, across(nc, bc, fx));
                r = _mm512_mask_mov_epi32(r, xf, along(2, br, cells_z));
                r = _mm512_mask_mov_epi32(r, zf, across(nr, br, fz));
                c = _mm512_mask_mov_epi32(c, zf, along(0, bc, cells_x));
                t = sel(sk, t, t_exit);
                m = _mm512_mask_mov_epi32(m, sk, _mm512_min_epi32(_mm512_add_epi32(m, one), top));
            }
            a = sk | down;
        }
        ctx.walk_work.set(work);
        out
    }

    /// `shade::vertex_gradient` at samples `(c, r)`, lane by lane: `(dy/dx, dy/dz)` by central
    /// differences, one-sided at the field's edges.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn vertex_gradient<S: Sample>(
        ctx: &Ctx<'_, S>,
        k: __mmask16,
        c: __m512i,
        r: __m512i,
        cell: __m512,
    ) -> (__m512, __m512) {
        let one = _mm512_set1_epi32(1);
        let zero = _mm512_setzero_si512();
        // The last sample's column and row: W-1 and D-1, the DDA's cell counts.
        let c0 = _mm512_max_epi32(_mm512_sub_epi32(c, one), zero);
        let c1 = _mm512_min_epi32(_mm512_add_epi32(c, one), ctx.cells_x);
        let r0 = _mm512_max_epi32(_mm512_sub_epi32(r, one), zero);
        let r1 = _mm512_min_epi32(_mm512_add_epi32(r, one), ctx.cells_z);
        // SAFETY: 0 <= c0..c1 <= W-1 and 0 <= r0..r1 <= D-1: samples of the grid.
        let (hx1, hx0, hz1, hz0) = unsafe {
            (
                ctx.h.fetch(k, ctx.h.index(c1, r)),
                ctx.h.fetch(k, ctx.h.index(c0, r)),
                ctx.h.fetch(k, ctx.h.index(c, r1)),
                ctx.h.fetch(k, ctx.h.index(c, r0)),
            )
        };
        let span = |a: __m512i, b: __m512i| {
            _mm512_mul_ps(
                _mm512_cvtepi32_ps(_mm512_max_epi32(_mm512_sub_epi32(b, a), one)),
                cell,
            )
        };
        (
            _mm512_div_ps(_mm512_sub_ps(hx1, hx0), span(c0, c1)),
            _mm512_div_ps(_mm512_sub_ps(hz1, hz0), span(r0, r1)),
        )
    }

    /// `hc_field::decode_gradient` of the baked word at sample `(c, r)`, lanes `k`: the two
    /// half floats widened exactly, each clamped with `max` then `min` (a NaN to the low end),
    /// as the scalar decoder does.
    ///
    /// # Safety
    /// Every lane of `k` is a sample of the grid; `words` has one word a sample, `ctx.width` a
    /// row.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn baked_gradient<S: Sample>(
        ctx: &Ctx<'_, S>,
        words: &[u32],
        k: __mmask16,
        c: __m512i,
        r: __m512i,
    ) -> (__m512, __m512) {
        let idx = _mm512_add_epi32(_mm512_mullo_epi32(r, ctx.width), c);
        // SAFETY: as the caller promises, every index of `k` is inside `words`.
        let w = unsafe {
            _mm512_mask_i32gather_epi32::<4>(_mm512_setzero_si512(), k, idx, words.as_ptr().cast())
        };
        let m = hc_field::MAX_GRADIENT;
        let widen = |halves: __m512i| {
            let x = _mm512_cvtph_ps(_mm512_cvtepi32_epi16(halves));
            _mm512_min_ps(_mm512_max_ps(x, splat(-m)), splat(m))
        };
        (widen(w), widen(_mm512_srli_epi32::<16>(w)))
    }

    /// `x.clamp(0.0, 1.0)`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn clamp01(x: __m512) -> __m512 {
        _mm512_min_ps(_mm512_max_ps(x, z()), splat(1.0))
    }

    /// Hits waiting to be shaded: lanes hit a few at a time, and shading 16 lanes costs the
    /// same as shading two, so hits are queued and shaded in full vectors.
    struct HitQueue {
        n: usize,
        pix: [i32; 2 * LANES],
        c: [i32; 2 * LANES],
        r: [i32; 2 * LANES],
        t: [f32; 2 * LANES],
        d: [[f32; 2 * LANES]; 3],
        h: [[f32; 2 * LANES]; 4],
    }

    impl HitQueue {
        fn new() -> Self {
            HitQueue {
                n: 0,
                pix: [0; 2 * LANES],
                c: [0; 2 * LANES],
                r: [0; 2 * LANES],
                t: [0.0; 2 * LANES],
                d: [[0.0; 2 * LANES]; 3],
                h: [[0.0; 2 * LANES]; 4],
            }
        }

        /// Appends the hit lanes `k` of `l` (at `t`, in cells with corners `h`); shades and
        /// emits 16 once 16 are queued.
        #[target_feature(enable = "avx512f")]
        #[inline]
        fn push<S: Sample>(
            &mut self,
            ctx: &Ctx<'_, S>,
            l: &Lanes,
            k: __mmask16,
            t: __m512,
            h: [__m512; 4],
            emit: &mut impl Emit,
        ) {
            let n = self.n;
            // SAFETY: n < 16 before a push and a push adds at most 16: inside the 32 entries.
            unsafe {
                _mm512_mask_compressstoreu_epi32(self.pix.as_mut_ptr().add(n).cast(), k, l.pix);
                _mm512_mask_compressstoreu_epi32(self.c.as_mut_ptr().add(n).cast(), k, l.c);
                _mm512_mask_compressstoreu_epi32(self.r.as_mut_ptr().add(n).cast(), k, l.r);
                _mm512_mask_compressstoreu_ps(self.t.as_mut_ptr().add(n), k, t);
                for (dst, v) in self.d.iter_mut().zip([l.dx, l.dy, l.dz]) {
                    _mm512_mask_compressstoreu_ps(dst.as_mut_ptr().add(n), k, v);
                }
                for (dst, v) in self.h.iter_mut().zip(h) {
                    _mm512_mask_compressstoreu_ps(dst.as_mut_ptr().add(n), k, v);
                }
            }
            self.n += k.count_ones() as usize;
            if self.n >= LANES {
                self.flush(ctx, emit);
            }
        }

        /// Shades and emits the first (up to) 16 queued hits, moving the rest up.
        #[target_feature(enable = "avx512f")]
        #[inline]
        fn flush<S: Sample>(&mut self, ctx: &Ctx<'_, S>, emit: &mut impl Emit) {
            let m = self.n.min(LANES);
            if m == 0 {
                return;
            }
            let k = if m == LANES {
                u16::MAX
            } else {
                (1u16 << m) - 1
            };
            // SAFETY: loads of 16 entries from arrays of 32.
            let (l, t, h) = unsafe {
                let li = |a: &[i32; 2 * LANES]| _mm512_loadu_si512(a.as_ptr().cast());
                let lf = |a: &[f32; 2 * LANES]| _mm512_loadu_ps(a.as_ptr());
                (
                    Lanes {
                        pix: li(&self.pix),
                        dx: lf(&self.d[0]),
                        dy: lf(&self.d[1]),
                        dz: lf(&self.d[2]),
                        c: li(&self.c),
                        r: li(&self.r),
                        ..Lanes::empty()
                    },
                    lf(&self.t),
                    [
                        lf(&self.h[0]),
                        lf(&self.h[1]),
                        lf(&self.h[2]),
                        lf(&self.h[3]),
                    ],
                )
            };
            emit_lanes(ctx, &l, k, Some((t, h)), true, emit);
            let rest = self.n - m;
            self.pix.copy_within(m..self.n, 0);
            self.c.copy_within(m..self.n, 0);
            self.r.copy_within(m..self.n, 0);
            self.t.copy_within(m..self.n, 0);
            for a in self.d.iter_mut().chain(self.h.iter_mut()) {
                a.copy_within(m..m + rest, 0);
            }
            self.n = rest;
        }
    }

    /// Rays that walked `raster::CELLS_BEFORE_MIPMAP` cells without a hit, waiting to go on
    /// through the max mipmap 16 at a time: their pixels, directions and where they stand.
    struct MipQueue {
        n: usize,
        pix: [i32; 2 * LANES],
        d: [[f32; 2 * LANES]; 3],
        t: [f32; 2 * LANES],
        tend: [f32; 2 * LANES],
    }

    impl MipQueue {
        fn new() -> Self {
            MipQueue {
                n: 0,
                pix: [0; 2 * LANES],
                d: [[0.0; 2 * LANES]; 3],
                t: [0.0; 2 * LANES],
                tend: [0.0; 2 * LANES],
            }
        }

        /// Appends the lanes `k` of `l`; walks 16 once 16 are queued.
        #[target_feature(enable = "avx512f")]
        #[inline]
        fn push<S: Sample>(
            &mut self,
            ctx: &Ctx<'_, S>,
            l: &Lanes,
            k: __mmask16,
            q: &mut HitQueue,
            emit: &mut impl Emit,
        ) {
            let n = self.n;
            // SAFETY: n < 16 before a push and a push adds at most 16: inside the 32 entries.
            unsafe {
                _mm512_mask_compressstoreu_epi32(self.pix.as_mut_ptr().add(n).cast(), k, l.pix);
                for (dst, v) in self.d.iter_mut().zip([l.dx, l.dy, l.dz]) {
                    _mm512_mask_compressstoreu_ps(dst.as_mut_ptr().add(n), k, v);
                }
                _mm512_mask_compressstoreu_ps(self.t.as_mut_ptr().add(n), k, l.t);
                _mm512_mask_compressstoreu_ps(self.tend.as_mut_ptr().add(n), k, l.tend);
            }
            self.n += k.count_ones() as usize;
            if self.n >= LANES {
                self.run(ctx, q, emit);
            }
        }

        /// Walks the first (up to) 16 queued rays to their ends (`mip_walk` from
        /// `raster::MIPMAP_FROM_LEVEL`), hands hits to `q` (or emits them unshaded) and emits
        /// misses, moving the rest up.
        #[target_feature(enable = "avx512f")]
        #[inline]
        fn run<S: Sample>(&mut self, ctx: &Ctx<'_, S>, q: &mut HitQueue, emit: &mut impl Emit) {
            let m = self.n.min(LANES);
            if m == 0 {
                return;
            }
            let k = if m == LANES {
                u16::MAX
            } else {
                (1u16 << m) - 1
            };
            // SAFETY: loads of 16 entries from arrays of 32.
            let (mut l, t, tend) = unsafe {
                let lf = |a: &[f32; 2 * LANES]| _mm512_loadu_ps(a.as_ptr());
                (
                    Lanes {
                        pix: _mm512_loadu_si512(self.pix.as_ptr().cast()),
                        dx: lf(&self.d[0]),
                        dy: lf(&self.d[1]),
                        dz: lf(&self.d[2]),
                        ..Lanes::empty()
                    },
                    lf(&self.t),
                    lf(&self.tend),
                )
            };
            let og = ctx.og;
            let w = mip_walk(
                ctx,
                k,
                [splat(og[0]), splat(og[1]), splat(og[2])],
                [l.dx, l.dy, l.dz],
                t,
                tend,
                crate::raster::MIPMAP_FROM_LEVEL,
            );
            l.c = w.c;
            l.r = w.r;
            if ctx.shade.is_some() {
                q.push(ctx, &l, w.hit, w.t, w.h, emit);
            } else {
                emit_lanes(ctx, &l, w.hit, Some((w.t, w.h)), true, emit);
            }
            emit_lanes(ctx, &l, k & !w.hit, None, true, emit);
            let rest = self.n - m;
            self.pix.copy_within(m..self.n, 0);
            for a in self.d.iter_mut() {
                a.copy_within(m..m + rest, 0);
            }
            self.t.copy_within(m..self.n, 0);
            self.tend.copy_within(m..self.n, 0);
            self.n = rest;
        }
    }

    /// Stores the lanes of `k` (shaded when the kernel shades) and hands each to `emit`; `hit`
    /// holds the hit distances and the hit cells' corner heights for hits.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn emit_lanes<S: Sample>(
        ctx: &Ctx<'_, S>,
        l: &Lanes,
        k: __mmask16,
        hit: Option<(__m512, [__m512; 4])>,
        cast: bool,
        emit: &mut impl Emit,
    ) {
        if k == 0 {
            return;
        }
        let mut pix = [0i32; LANES];
        let (mut c, mut r) = ([0i32; LANES], [0i32; LANES]);
        let (mut dx, mut dy, mut dz, mut t) =
            ([0f32; LANES], [0f32; LANES], [0f32; LANES], [0f32; LANES]);
        let mut rgba = [0i32; LANES];
        // SAFETY: stores of whole registers into arrays of their size; `colours`' gathers are
        // of table entries.
        unsafe {
            _mm512_storeu_si512(pix.as_mut_ptr().cast(), l.pix);
            _mm512_storeu_si512(c.as_mut_ptr().cast(), l.c);
            _mm512_storeu_si512(r.as_mut_ptr().cast(), l.r);
            _mm512_storeu_ps(dx.as_mut_ptr(), l.dx);
            _mm512_storeu_ps(dy.as_mut_ptr(), l.dy);
            _mm512_storeu_ps(dz.as_mut_ptr(), l.dz);
            if let Some((h, _)) = hit {
                _mm512_storeu_ps(t.as_mut_ptr(), h);
            }
            if let Some(sh) = ctx.shade {
                _mm512_storeu_si512(rgba.as_mut_ptr().cast(), colours(ctx, sh, l, k, hit));
            }
        }
        let o = ctx.og;
        let shaded = ctx.shade.is_some();
        let mut bits = k;
        while bits != 0 {
            let i = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let (px, py) = (pix[i] as u32 & 0xffff, pix[i] as u32 >> 16);
            let g = GridRay {
                o,
                d: [dx[i], dy[i], dz[i]],
            };
            let h = hit.map(|_| Hit {
                t: t[i],
                c: c[i] as u32,
                r: r[i] as u32,
            });
            emit(px, py, h, &g, cast, shaded.then(|| rgba[i].to_le_bytes()));
        }
    }

    /// See [`super::cast_tile`].
    #[allow(clippy::too_many_arguments)] // the public function's, passed through
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn cast_tile<S: Sample>(
        f: &CastField<'_, S>,
        recon: Recon,
        rays: &RayGen32,
        dist: &DistanceBuffer,
        walk: Walk,
        tile: Tile,
        shade: Option<&PacketShade>,
        stats: &mut RayStats,
        effects: &mut crate::shade::EffectStats,
        emit: &mut impl Emit,
    ) {
        let (w, d) = (f.h.width(), f.h.depth());
        let slack = y_slack(f.h_min, f.h_max);
        let ctx = Ctx {
            h: Level::of(&f.h),
            mips: &f.mips,
            walk_work: std::cell::Cell::new([0; 2]),
            shadow_rays: std::cell::Cell::new(0),
            cells_x: _mm512_set1_epi32(w as i32 - 1),
            cells_z: _mm512_set1_epi32(d as i32 - 1),
            lo: [0.0, f.h_min - slack, 0.0],
            hi: [(w - 1) as f32, f.h_max + slack, (d - 1) as f32],
            og: {
                let inv = 1.0 / f.cell;
                [rays.eye[0] * inv, rays.eye[1], rays.eye[2] * inv]
            },
            inv_cell: 1.0 / f.cell,
            recon,
            rays,
            dist,
            tile,
            shade,
            water_rgba: u32::from_le_bytes(crate::shade::srgb8(crate::shade::WATER)),
            normals: f.normals,
            width: _mm512_set1_epi32(w as i32),
        };
        let n = (tile.w * tile.h) as i32;
        let iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        let mut packets = [Lanes::empty(); PACKETS];
        let mut queue = HitQueue::new();
        let mut mip_queue = MipQueue::new();
        let mut next = 0i32;
        if walk == Walk::Mipmap {
            // `hybrid`: 16 rays set up together walk the max mipmap from their starts until
            // all have finished (no refill: a lane's walk has no step to refill between).
            while next < n {
                let l = &mut packets[0];
                *l = Lanes::empty();
                let ids = _mm512_add_epi32(iota, _mm512_set1_epi32(next));
                let fresh = _mm512_cmplt_epi32_mask(ids, _mm512_set1_epi32(n));
                next = (next + LANES as i32).min(n);
                // SAFETY: the lanes of `fresh` hold pixels of the tile.
                unsafe { setup(&ctx, l, fresh, ids, emit) };
                if l.active != 0 {
                    let og = ctx.og;
                    let w = mip_walk(
                        &ctx,
                        l.active,
                        [splat(og[0]), splat(og[1]), splat(og[2])],
                        [l.dx, l.dy, l.dz],
                        l.t,
                        l.tend,
                        f.mips.len(),
                    );
                    l.c = _mm512_mask_mov_epi32(l.c, w.hit, w.c);
                    l.r = _mm512_mask_mov_epi32(l.r, w.hit, w.r);
                    if ctx.shade.is_some() {
                        queue.push(&ctx, l, w.hit, w.t, w.h, emit);
                    } else {
                        emit_lanes(&ctx, l, w.hit, Some((w.t, w.h)), true, emit);
                    }
                    emit_lanes(&ctx, l, l.active & !w.hit, None, true, emit);
                    l.active = 0;
                }
            }
        }
        loop {
            let mut any = false;
            for l in &mut packets {
                let idle = !l.active;
                if next < n && idle.count_ones() >= REFILL_AT {
                    let ids = _mm512_maskz_expand_epi32(
                        idle,
                        _mm512_add_epi32(iota, _mm512_set1_epi32(next)),
                    );
                    let fresh = idle & _mm512_cmplt_epi32_mask(ids, _mm512_set1_epi32(n));
                    next = (next + idle.count_ones() as i32).min(n);
                    // SAFETY: the lanes of `fresh` hold pixels of the tile.
                    unsafe { setup(&ctx, l, fresh, ids, emit) };
                }
                if l.active != 0 {
                    any = true;
                    // SAFETY: active lanes are in cells of the grid.
                    unsafe { step(&ctx, l, &mut queue, &mut mip_queue, stats, emit) };
                }
            }
            if !any && next >= n {
                break;
            }
        }
        while mip_queue.n > 0 {
            mip_queue.run(&ctx, &mut queue, emit);
        }
        queue.flush(&ctx, emit);
        let [cells, tests] = ctx.walk_work.get();
        stats.cells += cells;
        stats.tests += tests;
        effects.shadow_rays += ctx.shadow_rays.get();
    }

    /// Starts the rays of pixels `ids` in the lanes of `fresh`: direction, `t_start`, the clip
    /// to the field's box and the DDA's set-up, as `RayGen32::ray`, `raster::start_of`,
    /// `CastField::clip` and `Dda::new` do. Rays that are not cast or miss the box are emitted.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn setup<S: Sample>(
        ctx: &Ctx<'_, S>,
        l: &mut Lanes,
        fresh: __mmask16,
        ids: __m512i,
        emit: &mut impl Emit,
    ) {
        if fresh == 0 {
            return;
        }
        let tile = ctx.tile;
        // Pixel of each id: row = floor((id + 0.5) / tw), exact for ids far below 2^22.
        let fid = _mm512_cvtepi32_ps(ids);
        let row = _mm512_cvttps_epi32(floor(_mm512_mul_ps(
            _mm512_add_ps(fid, splat(0.5)),
            splat(1.0 / tile.w as f32),
        )));
        let col = _mm512_sub_epi32(
            ids,
            _mm512_mullo_epi32(row, _mm512_set1_epi32(tile.w as i32)),
        );
        let gx = _mm512_add_epi32(col, _mm512_set1_epi32(tile.x0 as i32));
        let gy = _mm512_add_epi32(row, _mm512_set1_epi32(tile.y0 as i32));
        // t_start from the distance buffer.
        let di = _mm512_add_epi32(
            _mm512_mullo_epi32(gy, _mm512_set1_epi32(ctx.dist.width as i32)),
            gx,
        );
        // SAFETY: gx < width and gy < height (the tile lies in the buffer, asserted by the
        // caller), so every index is inside `dist.t`.
        let ts = unsafe { _mm512_mask_i32gather_ps::<4>(z(), fresh, di, ctx.dist.t.as_ptr()) };
        let bypass = fresh & _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(ts, splat(BYPASS));
        let inside = _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(ts, splat(INSIDE));
        let t_from = sel(inside, ts, z());
        // The direction, as RayGen32::dir.
        let g = ctx.rays;
        let x = _mm512_sub_ps(
            _mm512_mul_ps(
                _mm512_add_ps(_mm512_cvtepi32_ps(gx), splat(0.5)),
                splat(g.two_inv_w),
            ),
            splat(1.0),
        );
        let y = _mm512_sub_ps(
            splat(1.0),
            _mm512_mul_ps(
                _mm512_add_ps(_mm512_cvtepi32_ps(gy), splat(0.5)),
                splat(g.two_inv_h),
            ),
        );
        let comp = |k: usize| {
            _mm512_add_ps(
                _mm512_add_ps(splat(g.forward[k]), _mm512_mul_ps(splat(g.right[k]), x)),
                _mm512_mul_ps(splat(g.up[k]), y),
            )
        };
        let (d0, d1, d2) = (comp(0), comp(1), comp(2));
        let len2 = _mm512_add_ps(
            _mm512_add_ps(_mm512_mul_ps(d0, d0), _mm512_mul_ps(d1, d1)),
            _mm512_mul_ps(d2, d2),
        );
        let inv = _mm512_div_ps(splat(1.0), _mm512_sqrt_ps(len2));
        // Grid units, as GridRay::new.
        let ic = splat(ctx.inv_cell);
        let dg = [
            _mm512_mul_ps(_mm512_mul_ps(d0, inv), ic),
            _mm512_mul_ps(d1, inv),
            _mm512_mul_ps(_mm512_mul_ps(d2, inv), ic),
        ];
        let og = ctx.og;
        // The lane's pixel, packed as (y << 16) | x (image sides are below 2^16).
        let packed = _mm512_or_si512(_mm512_slli_epi32::<16>(gy), gx);
        l.pix = _mm512_mask_mov_epi32(l.pix, fresh, packed);
        l.dx = sel(fresh, l.dx, dg[0]);
        l.dy = sel(fresh, l.dy, dg[1]);
        l.dz = sel(fresh, l.dz, dg[2]);
        // clip_box from max(t_from, 0).
        let mut t0 = _mm512_max_ps(t_from, z());
        let mut t1 = splat(f32::INFINITY);
        let mut out: __mmask16 = 0;
        for k in 0..3 {
            let dk = dg[k];
            let zero = _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(dk, z());
            if og[k] < ctx.lo[k] || og[k] > ctx.hi[k] {
                out |= zero;
            }
            let a = _mm512_div_ps(_mm512_sub_ps(splat(ctx.lo[k]), splat(og[k])), dk);
            let b = _mm512_div_ps(_mm512_sub_ps(splat(ctx.hi[k]), splat(og[k])), dk);
            let ab = lt(a, b);
            let (amin, amax) = (sel(ab, b, a), sel(ab, a, b));
            let amin = sel(zero, amin, splat(f32::NEG_INFINITY));
            let amax = sel(zero, amax, splat(f32::INFINITY));
            t0 = _mm512_max_ps(t0, amin);
            t1 = _mm512_min_ps(t1, amax);
        }
        let cast = fresh & !bypass;
        let start = cast & !out & le(t0, t1);
        // Dda::new.
        let cx = _mm512_cvtepi32_ps(ctx.cells_x);
        let cz = _mm512_cvtepi32_ps(ctx.cells_z);
        let cell_of = |o: f32, dk: __m512, n: __m512| {
            let p = _mm512_add_ps(splat(o), _mm512_mul_ps(dk, t0));
            _mm512_cvttps_epi32(_mm512_min_ps(
                _mm512_max_ps(floor(p), z()),
                _mm512_sub_ps(n, splat(1.0)),
            ))
        };
        let c = cell_of(og[0], dg[0], cx);
        let r = cell_of(og[2], dg[2], cz);
        let axis = |o: f32, dk: __m512, cell: __m512i| {
            let pos = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(dk, z());
            let neg = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(dk, z());
            let face = sel(
                pos,
                _mm512_cvtepi32_ps(cell),
                _mm512_cvtepi32_ps(_mm512_add_epi32(cell, _mm512_set1_epi32(1))),
            );
            let tmax = _mm512_div_ps(_mm512_sub_ps(face, splat(o)), dk);
            let one = sel(pos, splat(-1.0), splat(1.0));
            let tdelta = _mm512_div_ps(one, dk);
            let inf = splat(f32::INFINITY);
            let moving = pos | neg;
            let step = _mm512_mask_mov_epi32(
                _mm512_mask_mov_epi32(_mm512_setzero_si512(), pos, _mm512_set1_epi32(1)),
                neg,
                _mm512_set1_epi32(-1),
            );
            (step, sel(moving, inf, tmax), sel(moving, inf, tdelta))
        };
        let (sx, tmx, tdx) = axis(og[0], dg[0], c);
        let (sz, tmz, tdz) = axis(og[2], dg[2], r);
        l.c = _mm512_mask_mov_epi32(l.c, start, c);
        l.r = _mm512_mask_mov_epi32(l.r, start, r);
        l.sx = _mm512_mask_mov_epi32(l.sx, start, sx);
        l.sz = _mm512_mask_mov_epi32(l.sz, start, sz);
        l.t = sel(start, l.t, t0);
        l.tend = sel(start, l.tend, t1);
        l.tmx = sel(start, l.tmx, tmx);
        l.tmz = sel(start, l.tmz, tmz);
        l.tdx = sel(start, l.tdx, tdx);
        l.tdz = sel(start, l.tdz, tdz);
        l.n = _mm512_mask_mov_epi32(l.n, start, _mm512_setzero_si512());
        l.active |= start;
        emit_lanes(ctx, l, bypass, None, false, emit);
        emit_lanes(ctx, l, cast & !start, None, true, emit);
    }

    #[target_feature(enable = "avx512f")]
    #[inline]
    fn z() -> __m512 {
        _mm512_setzero_ps()
    }

    /// One DDA step of every active lane: the cell test of `cast_dda`, the hits emitted, then
    /// the advance of `Dda::next`, rays that leave emitted as misses.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn step<S: Sample>(
        ctx: &Ctx<'_, S>,
        l: &mut Lanes,
        q: &mut HitQueue,
        mq: &mut MipQueue,
        stats: &mut RayStats,
        emit: &mut impl Emit,
    ) {
        let a = l.active;
        let one = _mm512_set1_epi32(1);
        let (c1, r1) = (_mm512_add_epi32(l.c, one), _mm512_add_epi32(l.r, one));
        // SAFETY: active lanes have 0 <= c < W-1 and 0 <= r < D-1.
        let (h00, h10, h01, h11) = unsafe {
            (
                ctx.h.fetch(a, ctx.h.index(l.c, l.r)),
                ctx.h.fetch(a, ctx.h.index(c1, l.r)),
                ctx.h.fetch(a, ctx.h.index(l.c, r1)),
                ctx.h.fetch(a, ctx.h.index(c1, r1)),
            )
        };
        let tb = _mm512_min_ps(_mm512_min_ps(l.tmx, l.tmz), l.tend);
        let seg_end = _mm512_max_ps(tb, l.t);
        let top = _mm512_max_ps(_mm512_max_ps(h00, h10), _mm512_max_ps(h01, h11));
        let oy = splat(ctx.og[1]);
        let ya = _mm512_add_ps(oy, _mm512_mul_ps(l.dy, l.t));
        let yb = _mm512_add_ps(oy, _mm512_mul_ps(l.dy, seg_end));
        let need = a & _mm512_cmp_ps_mask::<_CMP_NGT_UQ>(_mm512_min_ps(ya, yb), top);
        stats.cells += u64::from(a.count_ones());
        stats.tests += u64::from(need.count_ones());
        l.n = _mm512_mask_add_epi32(l.n, a, l.n, one);
        if need != 0 {
            let ta = l.t;
            let px = _mm512_add_ps(splat(ctx.og[0]), _mm512_mul_ps(l.dx, ta));
            let pz = _mm512_add_ps(splat(ctx.og[2]), _mm512_mul_ps(l.dz, ta));
            let seg = Seg {
                u0: _mm512_sub_ps(px, _mm512_cvtepi32_ps(l.c)),
                v0: _mm512_sub_ps(pz, _mm512_cvtepi32_ps(l.r)),
                y0: ya,
                du: l.dx,
                dv: l.dz,
                dy: l.dy,
                s_max: _mm512_sub_ps(seg_end, ta),
            };
            let h = [h00, h10, h01, h11];
            let (found, s) = surface_hit(ctx.recon, h, &seg, ta, need);
            let hit = need & found;
            if hit != 0 {
                let t_hit = _mm512_add_ps(ta, s);
                if ctx.shade.is_some() {
                    q.push(ctx, l, hit, t_hit, h, emit);
                } else {
                    emit_lanes(ctx, l, hit, Some((t_hit, h)), true, emit);
                }
                l.active &= !hit;
            }
        }
        // Dda::next for the lanes still walking.
        let a = l.active;
        let inf = splat(f32::INFINITY);
        let mx = a & lt(l.tmx, l.tmz);
        let mz = a & !mx & lt(l.tmz, inf);
        let none = a & !mx & !mz;
        l.c = _mm512_mask_add_epi32(l.c, mx, l.c, l.sx);
        l.t = sel(mx, l.t, l.tmx);
        l.tmx = _mm512_mask_add_ps(l.tmx, mx, l.tmx, l.tdx);
        l.r = _mm512_mask_add_epi32(l.r, mz, l.r, l.sz);
        l.t = sel(mz, l.t, l.tmz);
        l.tmz = _mm512_mask_add_ps(l.tmz, mz, l.tmz, l.tdz);
        let ended = none | (a & _mm512_cmp_ps_mask::<_CMP_GE_OQ>(tb, l.tend));
        l.t = sel(ended, l.t, inf);
        let zi = _mm512_setzero_si512();
        let left = _mm512_cmplt_epi32_mask(l.c, zi)
            | _mm512_cmplt_epi32_mask(l.r, zi)
            | _mm512_cmpge_epi32_mask(l.c, ctx.cells_x)
            | _mm512_cmpge_epi32_mask(l.r, ctx.cells_z)
            | _mm512_cmp_ps_mask::<_CMP_GT_OQ>(l.t, l.tend);
        let done = a & left;
        if done != 0 {
            emit_lanes(ctx, l, done, None, true, emit);
            l.active &= !done;
        }
        // raster::cast_raster: rays still walking after CELLS_BEFORE_MIPMAP cells go on
        // through the max mipmap, 16 at a time.
        let long = l.active
            & _mm512_cmpge_epi32_mask(
                l.n,
                _mm512_set1_epi32(crate::raster::CELLS_BEFORE_MIPMAP as i32),
            );
        if long != 0 {
            mq.push(ctx, l, long, q, emit);
            l.active &= !long;
        }
    }

    /// A ray segment in a cell's frame, lane by lane (`surface::CellRay`).
    struct Seg {
        u0: __m512,
        v0: __m512,
        y0: __m512,
        du: __m512,
        dv: __m512,
        dy: __m512,
        s_max: __m512,
    }

    /// The exact test of a cell's surface for the segments `seg` that begin at `ta` (lanes
    /// `k`): the triangles or the bilinear patch, a height plane from `recon.plane_beyond`
    /// (`surface::hit_cell` and `hit_plane`, as `naive::test_cell` chooses): (found, s).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn surface_hit(
        recon: Recon,
        h: [__m512; 4],
        seg: &Seg,
        ta: __m512,
        k: __mmask16,
    ) -> (__mmask16, __m512) {
        let (mut found, mut s) = match recon.kind {
            SurfaceKind::Triangles => triangles(h, seg),
            SurfaceKind::Bilinear => bilinear(h, seg),
        };
        if recon.plane_beyond < f32::INFINITY {
            let far = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(ta, splat(recon.plane_beyond));
            if far & k != 0 {
                let (pf, ps) = plane(h, seg);
                found = (found & !far) | (pf & far);
                s = sel(far, s, ps);
            }
        }
        (found, s)
    }

    /// `surface::hit_triangles`, lane by lane: (found, s).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn triangles(h: [__m512; 4], r: &Seg) -> (__mmask16, __m512) {
        let plane = |pu: __m512, pv: __m512| {
            (
                _mm512_sub_ps(
                    r.y0,
                    _mm512_add_ps(
                        _mm512_add_ps(h[0], _mm512_mul_ps(pu, r.u0)),
                        _mm512_mul_ps(pv, r.v0),
                    ),
                ),
                _mm512_sub_ps(
                    _mm512_sub_ps(r.dy, _mm512_mul_ps(pu, r.du)),
                    _mm512_mul_ps(pv, r.dv),
                ),
            )
        };
        let lower = plane(_mm512_sub_ps(h[1], h[0]), _mm512_sub_ps(h[3], h[1]));
        let upper = plane(_mm512_sub_ps(h[3], h[2]), _mm512_sub_ps(h[2], h[0]));
        let w0 = _mm512_sub_ps(r.u0, r.v0);
        let dw = _mm512_sub_ps(r.du, r.dv);
        let zero = z();
        let dw_zero = _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(dw, zero);
        let s_cross = sel(dw_zero, _mm512_div_ps(neg(w0), dw), splat(f32::INFINITY));
        let w0_zero = _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(w0, zero);
        let first_lower = (!w0_zero & _mm512_cmp_ps_mask::<_CMP_GT_OQ>(w0, zero))
            | (w0_zero & _mm512_cmp_ps_mask::<_CMP_GE_OQ>(dw, zero));
        let split = lt(zero, s_cross) & lt(s_cross, r.s_max);
        // Piece 1: [0, split ? s_cross : s_max] on the first triangle.
        let sb1 = sel(split, r.s_max, s_cross);
        let f0_1 = sel(first_lower, upper.0, lower.0);
        let g_1 = sel(first_lower, upper.1, lower.1);
        let (k1, s1) = piece(f0_1, g_1, zero, sb1);
        // Piece 2 (split only): [s_cross, s_max] on the other.
        let f0_2 = sel(first_lower, lower.0, upper.0);
        let g_2 = sel(first_lower, lower.1, upper.1);
        let (k2, s2) = piece(f0_2, g_2, s_cross, r.s_max);
        let k2 = k2 & split & !k1;
        (k1 | k2, sel(k2, s1, s2))
    }

    /// One piece of `hit_triangles`: `f(s) = f0 + g s` over `[sa, sb]`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn piece(f0: __m512, g: __m512, sa: __m512, sb: __m512) -> (__mmask16, __m512) {
        let zero = z();
        let fa = _mm512_add_ps(f0, _mm512_mul_ps(g, sa));
        let at_start = le(fa, zero);
        let s = _mm512_div_ps(neg(f0), g);
        let crossing = !at_start & lt(g, zero) & le(s, sb);
        (at_start | crossing, sel(crossing, sa, _mm512_max_ps(s, sa)))
    }

    /// `surface::hit_bilinear`, lane by lane: (found, s).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn bilinear(h: [__m512; 4], r: &Seg) -> (__mmask16, __m512) {
        let zero = z();
        let (a, b, c) = (h[0], _mm512_sub_ps(h[1], h[0]), _mm512_sub_ps(h[2], h[0]));
        let e = _mm512_add_ps(_mm512_sub_ps(_mm512_sub_ps(h[0], h[1]), h[2]), h[3]);
        let surf = |u: __m512, v: __m512| {
            _mm512_add_ps(
                _mm512_add_ps(_mm512_add_ps(a, _mm512_mul_ps(b, u)), _mm512_mul_ps(c, v)),
                _mm512_mul_ps(_mm512_mul_ps(e, u), v),
            )
        };
        let f0 = _mm512_sub_ps(r.y0, surf(r.u0, r.v0));
        let at_start = le(f0, zero);
        let qa = _mm512_mul_ps(_mm512_mul_ps(neg(e), r.du), r.dv);
        let qb = _mm512_sub_ps(
            _mm512_sub_ps(
                _mm512_sub_ps(r.dy, _mm512_mul_ps(b, r.du)),
                _mm512_mul_ps(c, r.dv),
            ),
            _mm512_mul_ps(
                e,
                _mm512_add_ps(_mm512_mul_ps(r.u0, r.dv), _mm512_mul_ps(r.v0, r.du)),
            ),
        );
        // first_root(qa, qb, f0, s_max).
        let s_max = r.s_max;
        let abs = |x: __m512| _mm512_abs_ps(x);
        let linear = le(
            _mm512_mul_ps(_mm512_mul_ps(abs(qa), s_max), s_max),
            _mm512_mul_ps(
                splat(1e-7),
                _mm512_add_ps(_mm512_mul_ps(abs(qb), s_max), abs(f0)),
            ),
        );
        let s_lin = _mm512_div_ps(neg(f0), qb);
        let k_lin = linear & lt(qb, zero) & le(s_lin, s_max);
        let disc = _mm512_sub_ps(
            _mm512_mul_ps(qb, qb),
            _mm512_mul_ps(_mm512_mul_ps(splat(4.0), qa), f0),
        );
        let real = !linear & !lt(disc, zero);
        let sign = _mm512_set1_epi32(i32::MIN);
        let root = _mm512_castsi512_ps(_mm512_or_si512(
            _mm512_andnot_si512(sign, _mm512_castps_si512(_mm512_sqrt_ps(disc))),
            _mm512_and_si512(sign, _mm512_castps_si512(qb)),
        ));
        let q = _mm512_mul_ps(splat(-0.5), _mm512_add_ps(qb, root));
        let r1 = _mm512_div_ps(q, qa);
        let q_zero = _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(q, zero);
        let r2 = sel(q_zero, _mm512_div_ps(f0, q), splat(f32::INFINITY));
        let ordered = lt(r1, r2);
        let (lo, hi) = (sel(ordered, r2, r1), sel(ordered, r1, r2));
        let in_range = |x: __m512| _mm512_cmp_ps_mask::<_CMP_GE_OQ>(x, zero) & le(x, s_max);
        let k_lo = real & in_range(lo);
        let k_hi = real & !k_lo & in_range(hi);
        let s_quad = sel(k_lo, hi, lo);
        let k_root = k_lin | k_lo | k_hi;
        let s_root = sel(k_lin, s_quad, s_lin);
        // No root: rounding may still leave the end below the surface.
        let u1 = _mm512_add_ps(r.u0, _mm512_mul_ps(r.du, s_max));
        let v1 = _mm512_add_ps(r.v0, _mm512_mul_ps(r.dv, s_max));
        let f1 = _mm512_sub_ps(
            _mm512_add_ps(r.y0, _mm512_mul_ps(r.dy, s_max)),
            surf(u1, v1),
        );
        let k_end = !k_root & le(f1, zero);
        let found = at_start | (k_root | k_end);
        let s = sel(at_start, sel(k_root, s_max, s_root), zero);
        (found, s)
    }

    /// `surface::hit_plane`, lane by lane: (found, s).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn plane(h: [__m512; 4], r: &Seg) -> (__mmask16, __m512) {
        let zero = z();
        let level = _mm512_mul_ps(
            splat(0.25),
            _mm512_add_ps(_mm512_add_ps(_mm512_add_ps(h[0], h[1]), h[2]), h[3]),
        );
        let f0 = _mm512_sub_ps(r.y0, level);
        let at_start = le(f0, zero);
        let s = _mm512_div_ps(neg(f0), r.dy);
        let falling = !at_start & lt(r.dy, zero) & le(s, r.s_max);
        (at_start | falling, sel(at_start, s, zero))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_limits_keep_offsets_in_32_bits() {
        assert!(fits(800, 600) && fits(16384, 16384) && fits(23170, 23170) && fits(65535, 1));
        assert!(!fits(65536, 1) && !fits(1, 65536) && !fits(32768, 32768) && !fits(23171, 23171));
    }
}
