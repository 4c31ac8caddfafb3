//! The surface tests of paper section 6.4 on a cell's segment: triangles, the bilinear patch,
//! the height plane.
//!
//! Part of the packet kernel (`super`): expanded by each backend through `packet_kernel!`.

macro_rules! packet_kernel_surface {
    ($feat:literal) => {
        /// A ray segment in a cell's frame, lane by lane (`surface::CellRay`).
        struct Seg {
            u0: F,
            v0: F,
            y0: F,
            du: F,
            dv: F,
            dy: F,
            s_max: F,
        }

        /// The exact test of a cell's surface for the segments `seg` that begin at `ta` (lanes
        /// `k`): the triangles or the bilinear patch, a height plane from `recon.plane_beyond`
        /// (`surface::hit_cell` and `hit_plane`, as `naive::test_cell` chooses): (found, s).
        #[target_feature(enable = $feat)]
        #[inline]
        fn surface_hit(recon: Recon, h: [F; 4], seg: &Seg, ta: F, k: M) -> (M, F) {
            let (mut found, mut s) = match recon.kind {
                SurfaceKind::Triangles => triangles(h, seg),
                SurfaceKind::Bilinear => bilinear(h, seg),
            };
            if recon.plane_beyond < f32::INFINITY {
                let far = fcmp::<_CMP_GE_OQ>(ta, splat(recon.plane_beyond));
                if far & k != 0 {
                    let (pf, ps) = plane(h, seg);
                    found = (found & !far) | (pf & far);
                    s = sel(far, s, ps);
                }
            }
            (found, s)
        }

        /// `surface::hit_triangles`, lane by lane: (found, s).
        #[target_feature(enable = $feat)]
        #[inline]
        fn triangles(h: [F; 4], r: &Seg) -> (M, F) {
            let plane = |pu: F, pv: F| {
                (
                    fsub(r.y0, fadd(fadd(h[0], fmul(pu, r.u0)), fmul(pv, r.v0))),
                    fsub(fsub(r.dy, fmul(pu, r.du)), fmul(pv, r.dv)),
                )
            };
            let lower = plane(fsub(h[1], h[0]), fsub(h[3], h[1]));
            let upper = plane(fsub(h[3], h[2]), fsub(h[2], h[0]));
            let w0 = fsub(r.u0, r.v0);
            let dw = fsub(r.du, r.dv);
            let zero = z();
            let dw_zero = fcmp::<_CMP_EQ_OQ>(dw, zero);
            let s_cross = sel(dw_zero, fdiv(neg(w0), dw), splat(f32::INFINITY));
            let w0_zero = fcmp::<_CMP_EQ_OQ>(w0, zero);
            let first_lower = (!w0_zero & fcmp::<_CMP_GT_OQ>(w0, zero))
                | (w0_zero & fcmp::<_CMP_GE_OQ>(dw, zero));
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
        #[target_feature(enable = $feat)]
        #[inline]
        fn piece(f0: F, g: F, sa: F, sb: F) -> (M, F) {
            let zero = z();
            let fa = fadd(f0, fmul(g, sa));
            let at_start = le(fa, zero);
            let s = fdiv(neg(f0), g);
            let crossing = !at_start & lt(g, zero) & le(s, sb);
            (at_start | crossing, sel(crossing, sa, fmax(s, sa)))
        }

        /// `surface::hit_bilinear`, lane by lane: (found, s).
        #[target_feature(enable = $feat)]
        #[inline]
        fn bilinear(h: [F; 4], r: &Seg) -> (M, F) {
            let zero = z();
            let (a, b, c) = (h[0], fsub(h[1], h[0]), fsub(h[2], h[0]));
            let e = fadd(fsub(fsub(h[0], h[1]), h[2]), h[3]);
            let surf =
                |u: F, v: F| fadd(fadd(fadd(a, fmul(b, u)), fmul(c, v)), fmul(fmul(e, u), v));
            let f0 = fsub(r.y0, surf(r.u0, r.v0));
            let at_start = le(f0, zero);
            let qa = fmul(fmul(neg(e), r.du), r.dv);
            let qb = fsub(
                fsub(fsub(r.dy, fmul(b, r.du)), fmul(c, r.dv)),
                fmul(e, fadd(fmul(r.u0, r.dv), fmul(r.v0, r.du))),
            );
            // first_root(qa, qb, f0, s_max).
            let s_max = r.s_max;
            let abs = |x: F| fabs(x);
            let linear = le(
                fmul(fmul(abs(qa), s_max), s_max),
                fmul(splat(1e-7), fadd(fmul(abs(qb), s_max), abs(f0))),
            );
            let s_lin = fdiv(neg(f0), qb);
            let k_lin = linear & lt(qb, zero) & le(s_lin, s_max);
            let disc = fsub(fmul(qb, qb), fmul(fmul(splat(4.0), qa), f0));
            let real = !linear & !lt(disc, zero);
            let sign = iset(i32::MIN);
            let root = ffrom_bits(ior(
                iandnot(sign, fbits(fsqrt(disc))),
                iand(sign, fbits(qb)),
            ));
            let q = fmul(splat(-0.5), fadd(qb, root));
            let r1 = fdiv(q, qa);
            let q_zero = fcmp::<_CMP_EQ_OQ>(q, zero);
            let r2 = sel(q_zero, fdiv(f0, q), splat(f32::INFINITY));
            let ordered = lt(r1, r2);
            let (lo, hi) = (sel(ordered, r2, r1), sel(ordered, r1, r2));
            let in_range = |x: F| fcmp::<_CMP_GE_OQ>(x, zero) & le(x, s_max);
            let k_lo = real & in_range(lo);
            let k_hi = real & !k_lo & in_range(hi);
            let s_quad = sel(k_lo, hi, lo);
            let k_root = k_lin | k_lo | k_hi;
            let s_root = sel(k_lin, s_quad, s_lin);
            // No root: rounding may still leave the end below the surface.
            let u1 = fadd(r.u0, fmul(r.du, s_max));
            let v1 = fadd(r.v0, fmul(r.dv, s_max));
            let f1 = fsub(fadd(r.y0, fmul(r.dy, s_max)), surf(u1, v1));
            let k_end = !k_root & le(f1, zero);
            let found = at_start | (k_root | k_end);
            let s = sel(at_start, sel(k_root, s_max, s_root), zero);
            (found, s)
        }

        /// `surface::hit_plane`, lane by lane: (found, s).
        #[target_feature(enable = $feat)]
        #[inline]
        fn plane(h: [F; 4], r: &Seg) -> (M, F) {
            let zero = z();
            let level = fmul(splat(0.25), fadd(fadd(fadd(h[0], h[1]), h[2]), h[3]));
            let f0 = fsub(r.y0, level);
            let at_start = le(f0, zero);
            let s = fdiv(neg(f0), r.dy);
            let falling = !at_start & lt(r.dy, zero) & le(s, r.s_max);
            (at_start | falling, sel(at_start, s, zero))
        }
    };
}

pub(crate) use packet_kernel_surface;
