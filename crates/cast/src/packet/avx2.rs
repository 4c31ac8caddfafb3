//! The 8-lane backend: AVX2 (with F16C for the baked normals' half floats). Masks are kept
//! as bits, like AVX-512's mask registers, so the kernel's mask logic is plain integer
//! logic on both; a blend or a masked gather widens the bits to a lane mask first (three
//! instructions), and compress-stores and expands, which AVX2 lacks, go lane by lane through
//! the bits. Every arithmetic operation is the same IEEE operation as AVX-512's, so the lanes
//! agree with the 16-lane kernel and the scalar walk bit for bit.

use std::arch::x86_64::{
    __m256, __m256i, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_LT_OQ, _CMP_NGT_UQ,
    _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEG_INF, _mm_packus_epi32, _mm256_add_epi32, _mm256_add_ps,
    _mm256_and_si256, _mm256_andnot_si256, _mm256_blendv_epi8, _mm256_blendv_ps,
    _mm256_castps_si256, _mm256_castsi256_ps, _mm256_castsi256_si128, _mm256_cmp_ps,
    _mm256_cmpeq_epi32, _mm256_cmpgt_epi32, _mm256_cvtepi32_ps, _mm256_cvtepu32_epi64,
    _mm256_cvtph_ps, _mm256_cvttps_epi32, _mm256_div_ps, _mm256_extracti128_si256, _mm256_loadu_ps,
    _mm256_loadu_si256, _mm256_mask_i32gather_epi32, _mm256_mask_i32gather_ps,
    _mm256_mask_i64gather_epi32, _mm256_max_epi32, _mm256_max_ps, _mm256_min_epi32,
    _mm256_min_epu32, _mm256_min_ps, _mm256_movemask_ps, _mm256_mul_ps, _mm256_mullo_epi32,
    _mm256_or_si256, _mm256_round_ps, _mm256_set_m128i, _mm256_set1_epi32, _mm256_set1_ps,
    _mm256_setr_epi32, _mm256_setzero_ps, _mm256_setzero_si256, _mm256_slli_epi32,
    _mm256_sllv_epi32, _mm256_sqrt_ps, _mm256_srav_epi32, _mm256_srli_epi32, _mm256_srlv_epi32,
    _mm256_storeu_ps, _mm256_storeu_si256, _mm256_sub_epi32, _mm256_sub_ps, _mm256_xor_si256,
};

/// f32 lanes.
type F = __m256;
/// i32 lanes.
type I = __m256i;
/// One bit a lane.
type M = u8;

/// Packets in flight per thread.
const PACKETS: usize = 1;

/// Lanes per packet.
pub(super) const LANES: usize = 8;

/// A DDA packet's idle lanes are refilled once this many are idle: here only when the whole
/// packet has finished. Set-up is a fixed cost per refill whatever the number of fresh lanes
/// (the direction, the box clip and the DDA's divisions for all eight), and on this ISA it
/// outweighs the idle lanes: `raster` on the 2-core EPYC (AVX2), Puget Sound's flight (normals,
/// fog, traced shadows) cast 51.6 ms refilling at 2 idle lanes, 49.9 at 4, 48.4 at 6, 46.9 at 8
/// (two interleaved rounds); the 1024^2 race camera 55.5, 52.1, -, 47.3.
const REFILL_AT: u32 = LANES as u32;

/// Defines the operations that are one intrinsic each.
macro_rules! ops {
    ($( $name:ident ( $($a:ident : $t:ty),* ) -> $r:ty = $f:ident ; )*) => {$(
        #[target_feature(enable = "avx2,f16c")]
        #[inline]
        fn $name($($a: $t),*) -> $r {
            $f($($a),*)
        }
    )*};
}

ops! {
    fadd(a: F, b: F) -> F = _mm256_add_ps;
    fsub(a: F, b: F) -> F = _mm256_sub_ps;
    fmul(a: F, b: F) -> F = _mm256_mul_ps;
    fdiv(a: F, b: F) -> F = _mm256_div_ps;
    fmin(a: F, b: F) -> F = _mm256_min_ps;
    fmax(a: F, b: F) -> F = _mm256_max_ps;
    fsqrt(a: F) -> F = _mm256_sqrt_ps;
    fset(x: f32) -> F = _mm256_set1_ps;
    iset(x: i32) -> I = _mm256_set1_epi32;
    iadd(a: I, b: I) -> I = _mm256_add_epi32;
    isub(a: I, b: I) -> I = _mm256_sub_epi32;
    imul(a: I, b: I) -> I = _mm256_mullo_epi32;
    imin(a: I, b: I) -> I = _mm256_min_epi32;
    imax(a: I, b: I) -> I = _mm256_max_epi32;
    iand(a: I, b: I) -> I = _mm256_and_si256;
    ior(a: I, b: I) -> I = _mm256_or_si256;
    ixor(a: I, b: I) -> I = _mm256_xor_si256;
    iandnot(a: I, b: I) -> I = _mm256_andnot_si256;
    isllv(a: I, n: I) -> I = _mm256_sllv_epi32;
    isrlv(a: I, n: I) -> I = _mm256_srlv_epi32;
    israv(a: I, n: I) -> I = _mm256_srav_epi32;
    itof(a: I) -> F = _mm256_cvtepi32_ps;
    ftoi(a: F) -> I = _mm256_cvttps_epi32;
    fbits(a: F) -> I = _mm256_castps_si256;
    ffrom_bits(a: I) -> F = _mm256_castsi256_ps;
}

#[target_feature(enable = "avx2,f16c")]
#[inline]
fn fzero() -> F {
    _mm256_setzero_ps()
}
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn izero() -> I {
    _mm256_setzero_si256()
}
/// `|a|` (the sign bit cleared, as `_mm512_abs_ps` does).
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn fabs(a: F) -> F {
    ffrom_bits(iand(fbits(a), iset(i32::MAX)))
}
/// The lanes whose sign bit is set, as bits.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn bits_of(v: I) -> M {
    _mm256_movemask_ps(_mm256_castsi256_ps(v)) as M
}
/// The bits of `k` widened to lanes of all ones or all zeros.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn lanes_of(k: M) -> I {
    let bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(i32::from(k)), bit), bit)
}
/// `a <P> b`, one bit a lane (`P` one of `_CMP_*`).
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn fcmp<const P: i32>(a: F, b: F) -> M {
    _mm256_movemask_ps(_mm256_cmp_ps::<P>(a, b)) as M
}
/// `a < b`, signed.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn ilt(a: I, b: I) -> M {
    bits_of(_mm256_cmpgt_epi32(b, a))
}
/// `a >= b`, signed.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn ige(a: I, b: I) -> M {
    !ilt(a, b)
}
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn ieq(a: I, b: I) -> M {
    bits_of(_mm256_cmpeq_epi32(a, b))
}
/// `k ? b : a`, lane by lane.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn sel(k: M, a: F, b: F) -> F {
    _mm256_blendv_ps(a, b, _mm256_castsi256_ps(lanes_of(k)))
}
/// `k ? a : src`, lane by lane.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn imov(src: I, k: M, a: I) -> I {
    _mm256_blendv_epi8(src, a, lanes_of(k))
}
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn imask_add(src: I, k: M, a: I, b: I) -> I {
    imov(src, k, iadd(a, b))
}
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn imask_sub(src: I, k: M, a: I, b: I) -> I {
    imov(src, k, isub(a, b))
}
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn fmask_add(src: F, k: M, a: F, b: F) -> F {
    sel(k, src, fadd(a, b))
}
/// The lanes of `k` get `a`'s elements 0, 1, ... in order; the others 0.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn iexpand(k: M, a: I) -> I {
    let (mut v, mut out) = ([0i32; LANES], [0i32; LANES]);
    // SAFETY: stores and loads of whole registers to and from arrays of their size.
    unsafe { _mm256_storeu_si256(v.as_mut_ptr().cast(), a) };
    let (mut bits, mut j) = (k, 0);
    while bits != 0 {
        out[bits.trailing_zeros() as usize] = v[j];
        j += 1;
        bits &= bits - 1;
    }
    // SAFETY: as above.
    unsafe { _mm256_loadu_si256(out.as_ptr().cast()) }
}
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn islli<const N: i32>(a: I) -> I {
    _mm256_slli_epi32::<N>(a)
}
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn isrli<const N: i32>(a: I) -> I {
    _mm256_srli_epi32::<N>(a)
}
/// Floor (exact, no exceptions).
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn floor(a: F) -> F {
    _mm256_round_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(a)
}
/// 0, 1, 2, ... in the lanes.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn iota() -> I {
    _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)
}
/// The half float in each lane's low 16 bits, widened exactly.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn half_to_f(a: I) -> F {
    // Each lane's low half, packed into eight 16-bit words (no saturation: all in range).
    let low = _mm256_and_si256(a, _mm256_set1_epi32(0xffff));
    let words = _mm_packus_epi32(
        _mm256_castsi256_si128(low),
        _mm256_extracti128_si256::<1>(low),
    );
    _mm256_cvtph_ps(words)
}

/// `base[idx]` (f32) in the lanes of `k`, `src` elsewhere (lanes outside `k` are not read).
///
/// # Safety
/// Every index of `k` is an element of the allocation at `base`.
#[target_feature(enable = "avx2,f16c")]
#[inline]
unsafe fn gather_f(src: F, k: M, idx: I, base: *const f32) -> F {
    // SAFETY: as the caller promises.
    unsafe {
        _mm256_mask_i32gather_ps::<4>(src, base.cast(), idx, _mm256_castsi256_ps(lanes_of(k)))
    }
}
/// The 32-bit word at byte `idx * SCALE` from `base` in the lanes of `k`, `src` elsewhere.
///
/// # Safety
/// Every such word of `k`'s lanes lies inside the allocation at `base`.
#[target_feature(enable = "avx2,f16c")]
#[inline]
unsafe fn gather_i<const SCALE: i32>(src: I, k: M, idx: I, base: *const i32) -> I {
    // SAFETY: as the caller promises.
    unsafe { _mm256_mask_i32gather_epi32::<SCALE>(src, base.cast(), idx, lanes_of(k)) }
}
/// [`gather_i`] with each lane's index read as unsigned and its byte offset formed in 64 bits
/// (grids past 2^29 samples, up to 2^32): two gathers of four lanes.
///
/// # Safety
/// As [`gather_i`].
#[target_feature(enable = "avx2,f16c")]
#[inline]
unsafe fn gather_i_wide<const SCALE: i32>(src: I, k: M, idx: I, base: *const i32) -> I {
    let m = lanes_of(k);
    let (lo, hi) = (
        _mm256_castsi256_si128(idx),
        _mm256_extracti128_si256::<1>(idx),
    );
    // SAFETY: as the caller promises.
    unsafe {
        let lo = _mm256_mask_i64gather_epi32::<SCALE>(
            _mm256_castsi256_si128(src),
            base,
            _mm256_cvtepu32_epi64(lo),
            _mm256_castsi256_si128(m),
        );
        let hi = _mm256_mask_i64gather_epi32::<SCALE>(
            _mm256_extracti128_si256::<1>(src),
            base,
            _mm256_cvtepu32_epi64(hi),
            _mm256_extracti128_si256::<1>(m),
        );
        _mm256_set_m128i(hi, lo)
    }
}
/// `min(a, b)` of the lanes read as unsigned.
#[target_feature(enable = "avx2,f16c")]
#[inline]
fn imin_u(a: I, b: I) -> I {
    _mm256_min_epu32(a, b)
}
/// Stores the lanes of `k`, in order, to `dst`, `dst + 1`, ...
///
/// # Safety
/// `dst` is valid for `k.count_ones()` writes.
#[target_feature(enable = "avx2,f16c")]
#[inline]
unsafe fn fcompress(dst: *mut f32, k: M, v: F) {
    let mut a = [0f32; LANES];
    // SAFETY: a whole register into an array of its size; then, as the caller promises, one
    // write a set bit.
    unsafe {
        _mm256_storeu_ps(a.as_mut_ptr(), v);
        let (mut bits, mut j) = (k, 0);
        while bits != 0 {
            *dst.add(j) = a[bits.trailing_zeros() as usize];
            j += 1;
            bits &= bits - 1;
        }
    }
}
/// [`fcompress`] for i32 lanes.
///
/// # Safety
/// `dst` is valid for `k.count_ones()` writes.
#[target_feature(enable = "avx2,f16c")]
#[inline]
unsafe fn icompress(dst: *mut i32, k: M, v: I) {
    // SAFETY: as the caller promises.
    unsafe { fcompress(dst.cast(), k, _mm256_castsi256_ps(v)) }
}
/// # Safety
/// `p` is valid for `LANES` reads.
#[target_feature(enable = "avx2,f16c")]
#[inline]
unsafe fn fload(p: *const f32) -> F {
    // SAFETY: as the caller promises.
    unsafe { _mm256_loadu_ps(p) }
}
/// # Safety
/// `p` is valid for `LANES` reads.
#[target_feature(enable = "avx2,f16c")]
#[inline]
unsafe fn iload(p: *const i32) -> I {
    // SAFETY: as the caller promises.
    unsafe { _mm256_loadu_si256(p.cast()) }
}
/// # Safety
/// `p` is valid for `LANES` writes.
#[target_feature(enable = "avx2,f16c")]
#[inline]
unsafe fn fstore(p: *mut f32, v: F) {
    // SAFETY: as the caller promises.
    unsafe { _mm256_storeu_ps(p, v) }
}
/// # Safety
/// `p` is valid for `LANES` writes.
#[target_feature(enable = "avx2,f16c")]
#[inline]
unsafe fn istore(p: *mut i32, v: I) {
    // SAFETY: as the caller promises.
    unsafe { _mm256_storeu_si256(p.cast(), v) }
}

super::kernel::packet_kernel!("avx2,f16c");
