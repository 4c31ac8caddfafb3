//! Ray-surface tests over one cell (paper section 6.4): the bilinear patch intersected
//! analytically, the two-triangle split, and the height-plane test used beyond the
//! reconstruction distance.
//!
//! Every test takes the ray in the cell's own frame — `u, v` in [0, 1] across the cell, `y` in
//! world units — as the point at the segment start `s = 0` plus `s` times the direction, and
//! the segment length `s_max` over which the ray is inside the cell's footprint. It returns
//! the first `s` in `[0, s_max]` at which the ray is on or below the surface.

/// Which surface the samples define between them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SurfaceKind {
    /// A bilinear patch per cell (the default).
    #[default]
    Bilinear,
    /// Two triangles per cell, split on the diagonal (c, r)-(c+1, r+1).
    Triangles,
}

/// The float types the tests run in: f32 for the fast casters, f64 for the reference — the
/// same formulas in both, so the reference differs only in precision and exhaustiveness.
pub trait Real:
    Copy
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// Threshold below which the quadratic term counts as zero, relative to the others.
    const LINEAR_EPS: Self;
    /// From an f64 constant.
    fn c(v: f64) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// `self` with the sign of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// Larger of the two.
    fn max(self, o: Self) -> Self;
    /// Positive infinity.
    fn inf() -> Self;
    /// Largest integer at or below.
    fn floor(self) -> Self;
    /// Truncation to i64 (saturating).
    fn to_i64(self) -> i64;
    /// From an integer.
    fn from_i64(v: i64) -> Self;
    /// Smaller of the two.
    fn min(self, o: Self) -> Self;
}

macro_rules! real {
    ($t:ty, $eps:expr) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const LINEAR_EPS: Self = $eps;
            #[inline(always)]
            fn c(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn copysign(self, sign: Self) -> Self {
                <$t>::copysign(self, sign)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                <$t>::max(self, o)
            }
            #[inline(always)]
            fn inf() -> Self {
                <$t>::INFINITY
            }
            #[inline(always)]
            fn floor(self) -> Self {
                <$t>::floor(self)
            }
            #[inline(always)]
            fn to_i64(self) -> i64 {
                self as i64
            }
            #[inline(always)]
            fn from_i64(v: i64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                <$t>::min(self, o)
            }
        }
    };
}
real!(f32, 1e-7);
real!(f64, 1e-15);

/// A ray segment in a cell's frame.
#[derive(Clone, Copy, Debug)]
pub struct CellRay<R = f32> {
    /// Position across the cell at `s = 0` (0..1 along columns).
    pub u0: R,
    /// Position across the cell at `s = 0` (0..1 along rows).
    pub v0: R,
    /// Height at `s = 0`.
    pub y0: R,
    /// d u / d s.
    pub du: R,
    /// d v / d s.
    pub dv: R,
    /// d y / d s.
    pub dy: R,
    /// Length of the segment inside the cell.
    pub s_max: R,
}

/// Corner heights `[h(c,r), h(c+1,r), h(c,r+1), h(c+1,r+1)]` as `a + b u + c v + e u v`.
#[inline(always)]
fn coeffs<R: Real>(h: [R; 4]) -> (R, R, R, R) {
    (h[0], h[1] - h[0], h[2] - h[0], h[0] - h[1] - h[2] + h[3])
}

/// Smallest root of `A s^2 + B s + C` in `[0, s_max]` given `C > 0` (the ray starts above),
/// using the cancellation-free form of the quadratic formula; degenerate (linear, constant)
/// cases handled.
#[inline(always)]
fn first_root<R: Real>(a: R, b: R, c: R, s_max: R) -> Option<R> {
    // Linear when the quadratic term changes f by less than the precision over the whole
    // segment; the stable formula below is accurate for small `a`, so this is only to avoid
    // dividing by (nearly) zero. Judging `a` against `b` and `c` alone would be wrong for long
    // segments (near-vertical rays stay in a cell for a long way).
    if a.abs() * s_max * s_max <= R::LINEAR_EPS * (b.abs() * s_max + c.abs()) {
        // Linear: b s + c = 0.
        return (b < R::ZERO).then(|| -c / b).filter(|&s| s <= s_max);
    }
    let disc = b * b - R::c(4.0) * a * c;
    if disc < R::ZERO {
        return None;
    }
    let q = R::c(-0.5) * (b + disc.sqrt().copysign(b));
    let (r1, r2) = (q / a, if q != R::ZERO { c / q } else { R::inf() });
    let (lo, hi) = if r1 < r2 { (r1, r2) } else { (r2, r1) };
    [lo, hi].into_iter().find(|&s| s >= R::ZERO && s <= s_max)
}

/// First hit of the ray with the bilinear patch over the cell.
#[inline]
pub fn hit_bilinear<R: Real>(h: [R; 4], r: &CellRay<R>) -> Option<R> {
    let (a, b, c, e) = coeffs(h);
    // f(s) = y(s) - B(u(s), v(s)); hit where f <= 0.
    let f0 = r.y0 - (a + b * r.u0 + c * r.v0 + e * r.u0 * r.v0);
    if f0 <= R::ZERO {
        return Some(R::ZERO);
    }
    let qa = -e * r.du * r.dv;
    let qb = r.dy - b * r.du - c * r.dv - e * (r.u0 * r.dv + r.v0 * r.du);
    match first_root(qa, qb, f0, r.s_max) {
        Some(s) => Some(s),
        None => {
            // Rounding can leave the end below the surface with no root found: hit there.
            let (u, v) = (r.u0 + r.du * r.s_max, r.v0 + r.dv * r.s_max);
            let f1 = r.y0 + r.dy * r.s_max - (a + b * u + c * v + e * u * v);
            (f1 <= R::ZERO).then_some(r.s_max)
        }
    }
}

/// First hit with the two triangles over the cell (diagonal (0,0)-(1,1)).
#[inline]
pub fn hit_triangles<R: Real>(h: [R; 4], r: &CellRay<R>) -> Option<R> {
    // Lower-right triangle (u >= v): a + (h10 - h00) u + (h11 - h10) v; other: a + (h11 - h01) u + (h01 - h00) v.
    let plane = |pu: R, pv: R| -> (R, R) {
        // f(s) = y - (h00 + pu u + pv v) = f0 + g s.
        (
            r.y0 - (h[0] + pu * r.u0 + pv * r.v0),
            r.dy - pu * r.du - pv * r.dv,
        )
    };
    let lower = plane(h[1] - h[0], h[3] - h[1]);
    let upper = plane(h[3] - h[2], h[2] - h[0]);
    // The segment crosses the diagonal at most once: split it there.
    let w0 = r.u0 - r.v0;
    let dw = r.du - r.dv;
    let s_cross = if dw != R::ZERO { -w0 / dw } else { R::inf() };
    let first_is_lower = if w0 != R::ZERO {
        w0 > R::ZERO
    } else {
        dw >= R::ZERO
    };
    let mut pieces = [
        (R::ZERO, r.s_max, first_is_lower),
        (R::ZERO, R::ZERO, false),
    ];
    let mut n = 1;
    if s_cross > R::ZERO && s_cross < r.s_max {
        pieces = [
            (R::ZERO, s_cross, first_is_lower),
            (s_cross, r.s_max, !first_is_lower),
        ];
        n = 2;
    }
    for &(sa, sb, is_lower) in &pieces[..n] {
        let (f0, g) = if is_lower { lower } else { upper };
        let fa = f0 + g * sa;
        if fa <= R::ZERO {
            return Some(sa);
        }
        if g < R::ZERO {
            let s = -f0 / g;
            if s <= sb {
                return Some(s.max(sa));
            }
        }
    }
    None
}

/// First hit with a horizontal plane at the mean of the corners (the far-field test).
#[inline]
pub fn hit_plane<R: Real>(h: [R; 4], r: &CellRay<R>) -> Option<R> {
    let level = R::c(0.25) * (h[0] + h[1] + h[2] + h[3]);
    let f0 = r.y0 - level;
    if f0 <= R::ZERO {
        return Some(R::ZERO);
    }
    (r.dy < R::ZERO)
        .then(|| -f0 / r.dy)
        .filter(|&s| s <= r.s_max)
}

/// The test for a surface kind.
#[inline(always)]
pub fn hit_cell<R: Real>(kind: SurfaceKind, h: [R; 4], r: &CellRay<R>) -> Option<R> {
    match kind {
        SurfaceKind::Bilinear => hit_bilinear(h, r),
        SurfaceKind::Triangles => hit_triangles(h, r),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(u0: f32, v0: f32, y0: f32, du: f32, dv: f32, dy: f32) -> CellRay<f32> {
        CellRay {
            u0,
            v0,
            y0,
            du,
            dv,
            dy,
            s_max: 10.0,
        }
    }

    #[test]
    fn flat_patch_is_a_plane() {
        let h = [2.0; 4];
        let r = ray(0.1, 0.1, 5.0, 0.05, 0.05, -1.0);
        assert_eq!(hit_bilinear(h, &r), Some(3.0));
        assert_eq!(hit_triangles(h, &r), Some(3.0));
        assert_eq!(hit_plane(h, &r), Some(3.0));
        // Horizontal ray above: no hit; at the height: hit at once.
        assert_eq!(hit_bilinear(h, &ray(0.1, 0.1, 2.5, 0.05, 0.0, 0.0)), None);
        assert_eq!(
            hit_bilinear(h, &ray(0.1, 0.1, 2.0, 0.05, 0.0, 0.0)),
            Some(0.0)
        );
    }

    #[test]
    fn saddle_is_hit_where_the_quadratic_says() {
        // h = u v (a saddle): a ray along the diagonal at height 0.2 descending slowly.
        let h = [0.0, 0.0, 0.0, 1.0];
        let r = CellRay {
            u0: 0.0,
            v0: 0.0,
            y0: 0.2,
            du: 0.1,
            dv: 0.1,
            dy: 0.0,
            s_max: 10.0,
        };
        // u v = 0.01 s^2 = 0.2 -> s = sqrt(20).
        let s = hit_bilinear(h, &r).unwrap();
        assert!((s - 20f32.sqrt()).abs() < 1e-4, "{s}");
        // The triangles are higher on the diagonal (t = 0.1 s): hit at 0.1 s = 0.2.
        let s = hit_triangles(h, &r).unwrap();
        assert!((s - 2.0).abs() < 1e-5, "{s}");
    }
}
