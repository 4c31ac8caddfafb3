//! The 16-lane backend: AVX-512F registers and mask registers. Each operation is one
//! instruction (compress-stores and expands included).

use std::arch::x86_64::{
    __m512, __m512i, __mmask16, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ,
    _CMP_NGT_UQ, _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEG_INF, _mm512_abs_ps, _mm512_add_epi32,
    _mm512_add_ps, _mm512_and_si512, _mm512_andnot_si512, _mm512_castps_si512,
    _mm512_castsi256_si512, _mm512_castsi512_ps, _mm512_castsi512_si256, _mm512_cmp_ps_mask,
    _mm512_cmpeq_epi32_mask, _mm512_cmpge_epi32_mask, _mm512_cmplt_epi32_mask,
    _mm512_cvtepi32_epi16, _mm512_cvtepi32_ps, _mm512_cvtepu32_epi64, _mm512_cvtph_ps,
    _mm512_cvttps_epi32, _mm512_div_ps, _mm512_extracti64x4_epi64, _mm512_inserti64x4,
    _mm512_loadu_ps, _mm512_loadu_si512, _mm512_mask_add_epi32, _mm512_mask_add_ps,
    _mm512_mask_blend_ps, _mm512_mask_compressstoreu_epi32, _mm512_mask_compressstoreu_ps,
    _mm512_mask_i32gather_epi32, _mm512_mask_i32gather_ps, _mm512_mask_i64gather_epi32,
    _mm512_mask_mov_epi32, _mm512_mask_sub_epi32, _mm512_maskz_expand_epi32, _mm512_max_epi32,
    _mm512_max_ps, _mm512_min_epi32, _mm512_min_epu32, _mm512_min_ps, _mm512_mul_ps,
    _mm512_mullo_epi32, _mm512_or_si512, _mm512_roundscale_ps, _mm512_set1_epi32, _mm512_set1_ps,
    _mm512_setr_epi32, _mm512_setzero_ps, _mm512_setzero_si512, _mm512_slli_epi32,
    _mm512_sllv_epi32, _mm512_sqrt_ps, _mm512_srav_epi32, _mm512_srli_epi32, _mm512_srlv_epi32,
    _mm512_storeu_ps, _mm512_storeu_si512, _mm512_sub_epi32, _mm512_sub_ps, _mm512_xor_si512,
};

/// f32 lanes.
type F = __m512;
/// i32 lanes.
type I = __m512i;
/// One bit a lane.
type M = __mmask16;

/// Packets in flight per thread.
const PACKETS: usize = 1;

/// Lanes per packet.
pub(super) const LANES: usize = 16;

/// A DDA packet's idle lanes are refilled once this many are idle (a quarter of the packet; the
/// AVX2 kernel waits for all of its eight, measured there — not measured on an AVX-512 CPU
/// since).
const REFILL_AT: u32 = LANES as u32 / 4;

/// Defines the operations the kernel names, one intrinsic each.
macro_rules! ops {
    ($( $name:ident ( $($a:ident : $t:ty),* ) -> $r:ty = $f:ident ; )*) => {$(
        #[target_feature(enable = "avx512f")]
        #[inline]
        fn $name($($a: $t),*) -> $r {
            $f($($a),*)
        }
    )*};
}

ops! {
    fadd(a: F, b: F) -> F = _mm512_add_ps;
    fsub(a: F, b: F) -> F = _mm512_sub_ps;
    fmul(a: F, b: F) -> F = _mm512_mul_ps;
    fdiv(a: F, b: F) -> F = _mm512_div_ps;
    fmin(a: F, b: F) -> F = _mm512_min_ps;
    fmax(a: F, b: F) -> F = _mm512_max_ps;
    fsqrt(a: F) -> F = _mm512_sqrt_ps;
    fabs(a: F) -> F = _mm512_abs_ps;
    fset(x: f32) -> F = _mm512_set1_ps;
    iset(x: i32) -> I = _mm512_set1_epi32;
    iadd(a: I, b: I) -> I = _mm512_add_epi32;
    isub(a: I, b: I) -> I = _mm512_sub_epi32;
    imul(a: I, b: I) -> I = _mm512_mullo_epi32;
    imin(a: I, b: I) -> I = _mm512_min_epi32;
    imax(a: I, b: I) -> I = _mm512_max_epi32;
    iand(a: I, b: I) -> I = _mm512_and_si512;
    ior(a: I, b: I) -> I = _mm512_or_si512;
    ixor(a: I, b: I) -> I = _mm512_xor_si512;
    iandnot(a: I, b: I) -> I = _mm512_andnot_si512;
    isllv(a: I, n: I) -> I = _mm512_sllv_epi32;
    isrlv(a: I, n: I) -> I = _mm512_srlv_epi32;
    israv(a: I, n: I) -> I = _mm512_srav_epi32;
    itof(a: I) -> F = _mm512_cvtepi32_ps;
    ftoi(a: F) -> I = _mm512_cvttps_epi32;
    fbits(a: F) -> I = _mm512_castps_si512;
    ffrom_bits(a: I) -> F = _mm512_castsi512_ps;
    ilt(a: I, b: I) -> M = _mm512_cmplt_epi32_mask;
    ige(a: I, b: I) -> M = _mm512_cmpge_epi32_mask;
    ieq(a: I, b: I) -> M = _mm512_cmpeq_epi32_mask;
    sel(k: M, a: F, b: F) -> F = _mm512_mask_blend_ps;
    imov(src: I, k: M, a: I) -> I = _mm512_mask_mov_epi32;
    imask_add(src: I, k: M, a: I, b: I) -> I = _mm512_mask_add_epi32;
    imask_sub(src: I, k: M, a: I, b: I) -> I = _mm512_mask_sub_epi32;
    fmask_add(src: F, k: M, a: F, b: F) -> F = _mm512_mask_add_ps;
    iexpand(k: M, a: I) -> I = _mm512_maskz_expand_epi32;
}

#[target_feature(enable = "avx512f")]
#[inline]
fn fzero() -> F {
    _mm512_setzero_ps()
}
#[target_feature(enable = "avx512f")]
#[inline]
fn izero() -> I {
    _mm512_setzero_si512()
}
/// `a <P> b`, one bit a lane (`P` one of `_CMP_*`).
#[target_feature(enable = "avx512f")]
#[inline]
fn fcmp<const P: i32>(a: F, b: F) -> M {
    _mm512_cmp_ps_mask::<P>(a, b)
}
#[target_feature(enable = "avx512f")]
#[inline]
fn islli<const N: u32>(a: I) -> I {
    _mm512_slli_epi32::<N>(a)
}
#[target_feature(enable = "avx512f")]
#[inline]
fn isrli<const N: u32>(a: I) -> I {
    _mm512_srli_epi32::<N>(a)
}
/// Floor (exact, no exceptions).
#[target_feature(enable = "avx512f")]
#[inline]
fn floor(a: F) -> F {
    _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(a)
}
/// 0, 1, 2, ... in the lanes.
#[target_feature(enable = "avx512f")]
#[inline]
fn iota() -> I {
    _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15)
}
/// The half float in each lane's low 16 bits, widened exactly.
#[target_feature(enable = "avx512f")]
#[inline]
fn half_to_f(a: I) -> F {
    _mm512_cvtph_ps(_mm512_cvtepi32_epi16(a))
}

/// `base[idx]` (f32) in the lanes of `k`, `src` elsewhere.
///
/// # Safety
/// Every index of `k` is an element of the allocation at `base`.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn gather_f(src: F, k: M, idx: I, base: *const f32) -> F {
    // SAFETY: as the caller promises.
    unsafe { _mm512_mask_i32gather_ps::<4>(src, k, idx, base.cast()) }
}
/// The 32-bit word at byte `idx * SCALE` from `base` in the lanes of `k`, `src` elsewhere.
///
/// # Safety
/// Every such word of `k`'s lanes lies inside the allocation at `base`.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn gather_i<const SCALE: i32>(src: I, k: M, idx: I, base: *const i32) -> I {
    // SAFETY: as the caller promises.
    unsafe { _mm512_mask_i32gather_epi32::<SCALE>(src, k, idx, base.cast()) }
}
/// [`gather_i`] with each lane's index read as unsigned and its byte offset formed in 64 bits
/// (grids past 2^29 samples, up to 2^32): two gathers of eight lanes.
///
/// # Safety
/// As [`gather_i`].
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn gather_i_wide<const SCALE: i32>(src: I, k: M, idx: I, base: *const i32) -> I {
    let (lo, hi) = (
        _mm512_cvtepu32_epi64(_mm512_castsi512_si256(idx)),
        _mm512_cvtepu32_epi64(_mm512_extracti64x4_epi64::<1>(idx)),
    );
    // SAFETY: as the caller promises.
    unsafe {
        let lo = _mm512_mask_i64gather_epi32::<SCALE>(
            _mm512_castsi512_si256(src),
            k as u8,
            lo,
            base.cast(),
        );
        let hi = _mm512_mask_i64gather_epi32::<SCALE>(
            _mm512_extracti64x4_epi64::<1>(src),
            (k >> 8) as u8,
            hi,
            base.cast(),
        );
        _mm512_inserti64x4::<1>(_mm512_castsi256_si512(lo), hi)
    }
}
/// `min(a, b)` of the lanes read as unsigned.
#[target_feature(enable = "avx512f")]
#[inline]
fn imin_u(a: I, b: I) -> I {
    _mm512_min_epu32(a, b)
}
/// Stores the lanes of `k`, in order, to `dst`, `dst + 1`, ...
///
/// # Safety
/// `dst` is valid for `k.count_ones()` writes.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn fcompress(dst: *mut f32, k: M, v: F) {
    // SAFETY: as the caller promises.
    unsafe { _mm512_mask_compressstoreu_ps(dst.cast(), k, v) }
}
/// [`fcompress`] for i32 lanes.
///
/// # Safety
/// `dst` is valid for `k.count_ones()` writes.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn icompress(dst: *mut i32, k: M, v: I) {
    // SAFETY: as the caller promises.
    unsafe { _mm512_mask_compressstoreu_epi32(dst.cast(), k, v) }
}
/// # Safety
/// `p` is valid for `LANES` reads.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn fload(p: *const f32) -> F {
    // SAFETY: as the caller promises.
    unsafe { _mm512_loadu_ps(p.cast()) }
}
/// # Safety
/// `p` is valid for `LANES` reads.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn iload(p: *const i32) -> I {
    // SAFETY: as the caller promises.
    unsafe { _mm512_loadu_si512(p.cast()) }
}
/// # Safety
/// `p` is valid for `LANES` writes.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn fstore(p: *mut f32, v: F) {
    // SAFETY: as the caller promises.
    unsafe { _mm512_storeu_ps(p.cast(), v) }
}
/// # Safety
/// `p` is valid for `LANES` writes.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn istore(p: *mut i32, v: I) {
    // SAFETY: as the caller promises.
    unsafe { _mm512_storeu_si512(p.cast(), v) }
}

super::kernel::packet_kernel!("avx512f");
