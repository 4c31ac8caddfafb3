//! The max-mipmap walk (`quadtree`'s, `hybrid`'s and the shadow rays'), lane by lane.
//!
//! Part of the packet kernel (`super`): expanded by each backend through `packet_kernel!`.

macro_rules! packet_kernel_walk {
    ($feat:literal) => {
        /// Which of the shadow rays of lanes `k` — origins `o` and the shared direction `d`, grid
        /// units — something hides: `quadtree::occluded` lane by lane (the clip to the field's
        /// box, then [`mip_walk`] from each origin's own cell).
        #[target_feature(enable = $feat)]
        #[inline]
        fn occluded<S: Sample>(ctx: &Ctx<'_, S>, k: M, o: [F; 3], d: [f32; 3]) -> M {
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
                let p = fdiv(fsub(lo, o[i]), dk);
                let q = fdiv(fsub(hi, o[i]), dk);
                let pq = lt(p, q);
                t0 = fmax(t0, sel(pq, q, p));
                t1 = fmin(t1, sel(pq, p, q));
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
                izero(),
            )
            .hit
        }

        /// Where [`mip_walk`]'s rays hit.
        struct WalkHits {
            /// The lanes that hit.
            hit: M,
            /// Their distances.
            t: F,
            /// Their cells.
            c: I,
            r: I,
            /// Their cells' corner heights.
            h: [F; 4],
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
        #[target_feature(enable = $feat)]
        #[inline]
        fn mip_walk<S: Sample>(
            ctx: &Ctx<'_, S>,
            mut a: M,
            o: [F; 3],
            d: [F; 3],
            t0: F,
            t1: F,
            start: I,
        ) -> WalkHits {
            let (cells_x, cells_z) = (ctx.cells_x, ctx.cells_z);
            let (one, zi) = (iset(1), izero());
            // NodeWalk::new.
            let cell_of = |i: usize, b: I, n: I| {
                let p = fadd(o[i], fmul(d[i], t0));
                imin(imax(iadd(ftoi(floor(p)), b), zi), isub(n, one))
            };
            let (mut c, mut r) = (cell_of(0, ctx.bx, cells_x), cell_of(2, ctx.bz, cells_z));
            let top = iset(ctx.mips.len() as i32);
            let mut m = imin(start, top);
            let mut t = t0;
            let tend = t1;
            // Per axis: moving (d != 0), forward (d > 0), and 1/d (0 when not moving).
            let axis = |di: F| {
                let moving = !fcmp::<_CMP_EQ_OQ>(di, z());
                let forward = fcmp::<_CMP_GT_OQ>(di, z());
                (moving, forward, sel(moving, z(), fdiv(splat(1.0), di)))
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
                let done = ilt(c, zi)
                    | ilt(r, zi)
                    | ige(c, cells_x)
                    | ige(r, cells_z)
                    | fcmp::<_CMP_GT_OQ>(t, tend);
                a &= !done;
                if a == 0 {
                    break;
                }
                work[0] += u64::from(a.count_ones());
                // NodeWalk::node: the node and the planes of its far faces.
                let (nc, nr) = (israv(c, m), israv(r, m));
                let face = |n: I, moving: M, forward: M, oi: F, b: I, inv| {
                    let n = imask_add(n, forward, n, one);
                    let t = fmul(fsub(itof(isub(isllv(n, m), b)), oi), inv);
                    sel(moving, splat(f32::INFINITY), t)
                };
                let t_x = face(nc, mx, fx, o[0], ctx.bx, inv_x);
                let t_z = face(nr, mz, fz, o[2], ctx.bz, inv_z);
                let t_exit = fmax(fmin(fmin(t_x, t_z), tend), t);
                // The node's maximum: the cell's corners at level 0, the stored levels above.
                let cells = a & ieq(m, zi);
                let mut node_max = z();
                let mut h = [z(); 4];
                if cells != 0 {
                    let (c1, r1) = (iadd(c, one), iadd(r, one));
                    // SAFETY: the walk's cells are cells of the grid (not done).
                    h = unsafe {
                        [
                            ctx.h.fetch(cells, ctx.h.index(c, r)),
                            ctx.h.fetch(cells, ctx.h.index(c1, r)),
                            ctx.h.fetch(cells, ctx.h.index(c, r1)),
                            ctx.h.fetch(cells, ctx.h.index(c1, r1)),
                        ]
                    };
                    node_max = fmax(fmax(h[0], h[1]), fmax(h[2], h[3]));
                }
                let mut nodes = a & !cells;
                for (i, level) in ctx.levels[..ctx.mips.len()].iter().enumerate() {
                    if nodes == 0 {
                        break;
                    }
                    let at = nodes & ieq(m, iset(i as i32 + 1));
                    if at != 0 {
                        // SAFETY: a node of level i + 1 containing a cell of the grid is a sample
                        // of that level.
                        let v = unsafe { level.fetch(at, level.index(nc, nr)) };
                        node_max = sel(at, node_max, v);
                        nodes &= !at;
                    }
                }
                let ya = fadd(o[1], fmul(d[1], t));
                let y_low = fmin(ya, fadd(o[1], fmul(d[1], t_exit)));
                let below = a & le(y_low, node_max);
                let down = below & !cells;
                m = imask_sub(m, down, m, one);
                let test = below & cells;
                let mut hit: M = 0;
                if test != 0 {
                    work[1] += u64::from(test.count_ones());
                    let seg = Seg {
                        // Held inside the cell, as `GridRay::in_cell`.
                        u0: clamp01(fsub(fadd(o[0], fmul(d[0], t)), itof(isub(c, ctx.bx)))),
                        v0: clamp01(fsub(fadd(o[2], fmul(d[2], t)), itof(isub(r, ctx.bz)))),
                        y0: ya,
                        du: d[0],
                        dv: d[2],
                        dy: d[1],
                        s_max: fsub(t_exit, t),
                    };
                    let (found, s) = surface_hit(ctx.recon, h, &seg, t, test);
                    hit = test & found;
                    if hit != 0 {
                        out.hit |= hit;
                        out.t = sel(hit, out.t, fadd(t, s));
                        out.c = imov(out.c, hit, c);
                        out.r = imov(out.r, hit, r);
                        for (dst, v) in out.h.iter_mut().zip(h) {
                            *dst = sel(hit, *dst, v);
                        }
                    }
                }
                // Past the hits and descents: lanes whose node ends the ray are done, the rest
                // skip it (NodeWalk::skip).
                let rest = a & !down & !hit;
                let sk = rest & !fcmp::<_CMP_GE_OQ>(t_exit, tend);
                if sk != 0 {
                    let span = isub(isllv(one, m), one);
                    let (bc, br) = (isllv(nc, m), isllv(nr, m));
                    let across = |n: I, b: I, forward: M| {
                        imov(isub(b, one), forward, isllv(iadd(n, one), m))
                    };
                    let along = |i: usize, base: I, b: I, n: I| {
                        let p = fadd(o[i], fmul(d[i], t_exit));
                        let f = iadd(ftoi(floor(p)), base);
                        imin(imin(imax(f, b), iadd(b, span)), isub(n, one))
                    };
                    let xf = sk & le(t_x, t_z);
                    let zf = sk & !xf;
                    c = imov(c, xf, across(nc, bc, fx));
                    r = imov(r, xf, along(2, ctx.bz, br, cells_z));
                    r = imov(r, zf, across(nr, br, fz));
                    c = imov(c, zf, along(0, ctx.bx, bc, cells_x));
                    t = sel(sk, t, t_exit);
                    m = imov(m, sk, imin(iadd(m, one), top));
                }
                a = sk | down;
            }
            ctx.walk_work.set(work);
            out
        }

        /// `x.clamp(0.0, 1.0)`.
        #[target_feature(enable = $feat)]
        #[inline]
        fn clamp01(x: F) -> F {
            fmin(fmax(x, z()), splat(1.0))
        }

        /// The mask of lanes `0..m` (`m <= LANES`).
        #[inline]
        fn first_lanes(m: usize) -> M {
            if m >= LANES {
                M::MAX
            } else {
                ((1 as M) << m) - 1
            }
        }
    };
}

pub(crate) use packet_kernel_walk;
