//! Casting a tile: the queues that fill whole vectors (hits to shade, rays to walk), the DDA's
//! set-up and step, and `cast_tile`, the kernel's entry.
//!
//! Part of the packet kernel (`super`): expanded by each backend through `packet_kernel!`.

macro_rules! packet_kernel_cast {
    ($feat:literal) => {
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
            #[target_feature(enable = $feat)]
            #[inline]
            fn push<S: Sample>(
                &mut self,
                ctx: &Ctx<'_, S>,
                l: &Lanes,
                k: M,
                t: F,
                h: [F; 4],
                emit: &mut impl Emit,
            ) {
                let n = self.n;
                // SAFETY: n < 16 before a push and a push adds at most 16: inside the 32 entries.
                unsafe {
                    icompress(self.pix.as_mut_ptr().add(n).cast(), k, l.pix);
                    icompress(self.c.as_mut_ptr().add(n).cast(), k, l.c);
                    icompress(self.r.as_mut_ptr().add(n).cast(), k, l.r);
                    fcompress(self.t.as_mut_ptr().add(n), k, t);
                    for (dst, v) in self.d.iter_mut().zip([l.dx, l.dy, l.dz]) {
                        fcompress(dst.as_mut_ptr().add(n), k, v);
                    }
                    for (dst, v) in self.h.iter_mut().zip(h) {
                        fcompress(dst.as_mut_ptr().add(n), k, v);
                    }
                }
                self.n += k.count_ones() as usize;
                if self.n >= LANES {
                    self.flush(ctx, emit);
                }
            }

            /// Shades and emits the first (up to) 16 queued hits, moving the rest up.
            #[target_feature(enable = $feat)]
            #[inline]
            fn flush<S: Sample>(&mut self, ctx: &Ctx<'_, S>, emit: &mut impl Emit) {
                let m = self.n.min(LANES);
                if m == 0 {
                    return;
                }
                let k = first_lanes(m);
                // SAFETY: loads of 16 entries from arrays of 32.
                let (l, t, h) = unsafe {
                    let li = |a: &[i32; 2 * LANES]| iload(a.as_ptr().cast());
                    let lf = |a: &[f32; 2 * LANES]| fload(a.as_ptr());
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
            #[target_feature(enable = $feat)]
            #[inline]
            fn push<S: Sample>(
                &mut self,
                ctx: &Ctx<'_, S>,
                l: &Lanes,
                k: M,
                q: &mut HitQueue,
                emit: &mut impl Emit,
            ) {
                let n = self.n;
                // SAFETY: n < 16 before a push and a push adds at most 16: inside the 32 entries.
                unsafe {
                    icompress(self.pix.as_mut_ptr().add(n).cast(), k, l.pix);
                    for (dst, v) in self.d.iter_mut().zip([l.dx, l.dy, l.dz]) {
                        fcompress(dst.as_mut_ptr().add(n), k, v);
                    }
                    fcompress(self.t.as_mut_ptr().add(n), k, l.t);
                    fcompress(self.tend.as_mut_ptr().add(n), k, l.tend);
                }
                self.n += k.count_ones() as usize;
                if self.n >= LANES {
                    self.run(ctx, q, emit);
                }
            }

            /// Walks the first (up to) 16 queued rays to their ends (`mip_walk` from
            /// `raster::MIPMAP_FROM_LEVEL`), hands hits to `q` (or emits them unshaded) and emits
            /// misses, moving the rest up.
            #[target_feature(enable = $feat)]
            #[inline]
            fn run<S: Sample>(&mut self, ctx: &Ctx<'_, S>, q: &mut HitQueue, emit: &mut impl Emit) {
                let m = self.n.min(LANES);
                if m == 0 {
                    return;
                }
                let k = first_lanes(m);
                // SAFETY: loads of 16 entries from arrays of 32.
                let (mut l, t, tend) = unsafe {
                    let lf = |a: &[f32; 2 * LANES]| fload(a.as_ptr());
                    (
                        Lanes {
                            pix: iload(self.pix.as_ptr().cast()),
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
                    iset(crate::raster::MIPMAP_FROM_LEVEL as i32),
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
        #[target_feature(enable = $feat)]
        #[inline]
        fn emit_lanes<S: Sample>(
            ctx: &Ctx<'_, S>,
            l: &Lanes,
            k: M,
            hit: Option<(F, [F; 4])>,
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
                istore(pix.as_mut_ptr().cast(), l.pix);
                istore(c.as_mut_ptr().cast(), l.c);
                istore(r.as_mut_ptr().cast(), l.r);
                fstore(dx.as_mut_ptr(), l.dx);
                fstore(dy.as_mut_ptr(), l.dy);
                fstore(dz.as_mut_ptr(), l.dz);
                if let Some((h, _)) = hit {
                    fstore(t.as_mut_ptr(), h);
                }
                if let Some(sh) = ctx.shade {
                    istore(rgba.as_mut_ptr().cast(), colours(ctx, sh, l, k, hit));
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
                    base: ctx.base,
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
        #[target_feature(enable = $feat)]
        pub(super) unsafe fn cast_tile<S: Sample>(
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
            let (w, d) = (f.h.width(), f.h.depth());
            let slack = y_slack(f.h_min, f.h_max);
            // Every lane's origin: the eye, relative to its cell (`GridRay::eye`).
            let eye = GridRay::eye(rays.eye, f.cell);
            let (lo, hi) = (
                eye.local_box([0.0, f.h_min - slack, 0.0]),
                eye.local_box([(w - 1) as f32, f.h_max + slack, (d - 1) as f32]),
            );
            let wide_from = super::wide_gathers_from();
            let h = Level::of(&f.h, wide_from);
            let mut levels = [h; MAX_MIPS];
            for (dst, m) in levels.iter_mut().zip(&f.mips) {
                *dst = Level::of(m, wide_from);
            }
            let ctx = Ctx {
                h,
                levels,
                mips: &f.mips,
                walk_work: std::cell::Cell::new([0; 2]),
                shadow_rays: std::cell::Cell::new(0),
                cells_x: iset(w as i32 - 1),
                cells_z: iset(d as i32 - 1),
                lo,
                hi,
                og: eye.o,
                base: eye.base,
                bx: iset(eye.base[0] as i32),
                bz: iset(eye.base[1] as i32),
                inv_cell: 1.0 / f.cell,
                recon,
                rays,
                starts,
                tile,
                shade,
                water_rgba: u32::from_le_bytes(crate::shade::srgb8(crate::shade::WATER)),
                normals: f.normals,
                normals_wide: f.normals.is_some_and(|n| n.len() >= wide_from),
                width: iset(w as i32),
            };
            let n = (tile.w * tile.h) as i32;
            let iota = iota();
            let mut packets = [Lanes::empty(); PACKETS];
            let mut queue = HitQueue::new();
            let mut mip_queue = MipQueue::new();
            let mut next = 0i32;
            if walk == Walk::Mipmap {
                // Where each lane's walk begins (`raster::hybrid_from_level`): at
                // `HYBRID_FROM_LEVEL` for a start from a distance buffer, at the root from the
                // eye.
                let (top, near) = (
                    iset(f.mips.len() as i32),
                    iset(crate::raster::HYBRID_FROM_LEVEL.min(f.mips.len()) as i32),
                );
                // `hybrid`: 16 rays set up together walk the max mipmap from their starts until
                // all have finished (no refill: a lane's walk has no step to refill between).
                while next < n {
                    let l = &mut packets[0];
                    *l = Lanes::empty();
                    let ids = iadd(iota, iset(next));
                    let fresh = ilt(ids, iset(n));
                    next = (next + LANES as i32).min(n);
                    // SAFETY: the lanes of `fresh` hold pixels of the tile.
                    let past_eye = unsafe { setup(&ctx, l, fresh, ids, emit) };
                    if l.active != 0 {
                        let from = imov(top, past_eye, near);
                        let og = ctx.og;
                        let w = mip_walk(
                            &ctx,
                            l.active,
                            [splat(og[0]), splat(og[1]), splat(og[2])],
                            [l.dx, l.dy, l.dz],
                            l.t,
                            l.tend,
                            from,
                        );
                        l.c = imov(l.c, w.hit, w.c);
                        l.r = imov(l.r, w.hit, w.r);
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
                        let ids = iexpand(idle, iadd(iota, iset(next)));
                        let fresh = idle & ilt(ids, iset(n));
                        next = (next + idle.count_ones() as i32).min(n);
                        // SAFETY: the lanes of `fresh` hold pixels of the tile.
                        let _ = unsafe { setup(&ctx, l, fresh, ids, emit) };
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
        /// Returns the lanes started whose `t_start` lies past the eye (a distance buffer's
        /// start, not `INSIDE` or the eye's 0).
        #[target_feature(enable = $feat)]
        #[inline]
        unsafe fn setup<S: Sample>(
            ctx: &Ctx<'_, S>,
            l: &mut Lanes,
            fresh: M,
            ids: I,
            emit: &mut impl Emit,
        ) -> M {
            if fresh == 0 {
                return 0;
            }
            let tile = ctx.tile;
            // Pixel of each id: row = floor((id + 0.5) / tw), exact for ids far below 2^22.
            let fid = itof(ids);
            let row = ftoi(floor(fmul(
                fadd(fid, splat(0.5)),
                splat(1.0 / tile.w as f32),
            )));
            let col = isub(ids, imul(row, iset(tile.w as i32)));
            let gx = iadd(col, iset(tile.x0 as i32));
            let gy = iadd(row, iset(tile.y0 as i32));
            // t_start from the distance buffer, the tile's own, or the eye.
            let ts = match ctx.starts {
                Starts::Frame(dist) => {
                    let di = iadd(imul(gy, iset(dist.width as i32)), gx);
                    // SAFETY: gx < width and gy < height (the tile lies in the buffer,
                    // asserted by the caller), so every index is inside `dist.t`.
                    unsafe { gather_f(z(), fresh, di, dist.t.as_ptr()) }
                }
                // SAFETY: the lanes of `fresh` hold ids below tile.w * tile.h, and the
                // caller asserted the buffer holds that many.
                Starts::Tile(t) => unsafe { gather_f(z(), fresh, ids, t.as_ptr()) },
                Starts::Eye => z(),
            };
            let bypass = fresh & fcmp::<_CMP_EQ_OQ>(ts, splat(BYPASS));
            let inside = fcmp::<_CMP_EQ_OQ>(ts, splat(INSIDE));
            let t_from = sel(inside, ts, z());
            // The direction, as RayGen32::dir.
            let g = ctx.rays;
            let x = fsub(
                fmul(fadd(itof(gx), splat(0.5)), splat(g.two_inv_w)),
                splat(1.0),
            );
            let y = fsub(
                splat(1.0),
                fmul(fadd(itof(gy), splat(0.5)), splat(g.two_inv_h)),
            );
            let comp = |k: usize| {
                fadd(
                    fadd(splat(g.forward[k]), fmul(splat(g.right[k]), x)),
                    fmul(splat(g.up[k]), y),
                )
            };
            let (d0, d1, d2) = (comp(0), comp(1), comp(2));
            let len2 = fadd(fadd(fmul(d0, d0), fmul(d1, d1)), fmul(d2, d2));
            let inv = fdiv(splat(1.0), fsqrt(len2));
            // Grid units, as GridRay::new.
            let ic = splat(ctx.inv_cell);
            let dg = [
                fmul(fmul(d0, inv), ic),
                fmul(d1, inv),
                fmul(fmul(d2, inv), ic),
            ];
            let og = ctx.og;
            // The lane's pixel, packed as (y << 16) | x (image sides are below 2^16).
            let packed = ior(islli::<16>(gy), gx);
            l.pix = imov(l.pix, fresh, packed);
            l.dx = sel(fresh, l.dx, dg[0]);
            l.dy = sel(fresh, l.dy, dg[1]);
            l.dz = sel(fresh, l.dz, dg[2]);
            // clip_box from max(t_from, 0).
            let mut t0 = fmax(t_from, z());
            let mut t1 = splat(f32::INFINITY);
            let mut out: M = 0;
            for k in 0..3 {
                let dk = dg[k];
                let zero = fcmp::<_CMP_EQ_OQ>(dk, z());
                if og[k] < ctx.lo[k] || og[k] > ctx.hi[k] {
                    out |= zero;
                }
                let a = fdiv(fsub(splat(ctx.lo[k]), splat(og[k])), dk);
                let b = fdiv(fsub(splat(ctx.hi[k]), splat(og[k])), dk);
                let ab = lt(a, b);
                let (amin, amax) = (sel(ab, b, a), sel(ab, a, b));
                let amin = sel(zero, amin, splat(f32::NEG_INFINITY));
                let amax = sel(zero, amax, splat(f32::INFINITY));
                t0 = fmax(t0, amin);
                t1 = fmin(t1, amax);
            }
            let cast = fresh & !bypass;
            let start = cast & !out & le(t0, t1);
            // Dda::new.
            let (cx, cz) = (ctx.cells_x, ctx.cells_z);
            let cell_of = |o: f32, dk: F, b: I, n: I| {
                let p = fadd(splat(o), fmul(dk, t0));
                imin(imax(iadd(ftoi(floor(p)), b), izero()), isub(n, iset(1)))
            };
            let c = cell_of(og[0], dg[0], ctx.bx, cx);
            let r = cell_of(og[2], dg[2], ctx.bz, cz);
            let axis = |o: f32, dk: F, cell: I, b: I| {
                let pos = fcmp::<_CMP_GT_OQ>(dk, z());
                let neg = fcmp::<_CMP_LT_OQ>(dk, z());
                let cell = isub(cell, b);
                let face = sel(pos, itof(cell), itof(iadd(cell, iset(1))));
                let tmax = fdiv(fsub(face, splat(o)), dk);
                let one = sel(pos, splat(-1.0), splat(1.0));
                let tdelta = fdiv(one, dk);
                let inf = splat(f32::INFINITY);
                let moving = pos | neg;
                let step = imov(imov(izero(), pos, iset(1)), neg, iset(-1));
                (step, sel(moving, inf, tmax), sel(moving, inf, tdelta))
            };
            let (sx, tmx, tdx) = axis(og[0], dg[0], c, ctx.bx);
            let (sz, tmz, tdz) = axis(og[2], dg[2], r, ctx.bz);
            l.c = imov(l.c, start, c);
            l.r = imov(l.r, start, r);
            l.sx = imov(l.sx, start, sx);
            l.sz = imov(l.sz, start, sz);
            l.t = sel(start, l.t, t0);
            l.tend = sel(start, l.tend, t1);
            l.tmx = sel(start, l.tmx, tmx);
            l.tmz = sel(start, l.tmz, tmz);
            l.tdx = sel(start, l.tdx, tdx);
            l.tdz = sel(start, l.tdz, tdz);
            l.n = imov(l.n, start, izero());
            l.active |= start;
            emit_lanes(ctx, l, bypass, None, false, emit);
            emit_lanes(ctx, l, cast & !start, None, true, emit);
            start & lt(z(), t_from)
        }

        #[target_feature(enable = $feat)]
        #[inline]
        fn z() -> F {
            fzero()
        }

        /// One DDA step of every active lane: the cell test of `cast_dda`, the hits emitted, then
        /// the advance of `Dda::next`, rays that leave emitted as misses.
        #[target_feature(enable = $feat)]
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
            let one = iset(1);
            let (c1, r1) = (iadd(l.c, one), iadd(l.r, one));
            // SAFETY: active lanes have 0 <= c < W-1 and 0 <= r < D-1.
            let (h00, h10, h01, h11) = unsafe {
                (
                    ctx.h.fetch(a, ctx.h.index(l.c, l.r)),
                    ctx.h.fetch(a, ctx.h.index(c1, l.r)),
                    ctx.h.fetch(a, ctx.h.index(l.c, r1)),
                    ctx.h.fetch(a, ctx.h.index(c1, r1)),
                )
            };
            let tb = fmin(fmin(l.tmx, l.tmz), l.tend);
            let seg_end = fmax(tb, l.t);
            let top = fmax(fmax(h00, h10), fmax(h01, h11));
            let oy = splat(ctx.og[1]);
            let ya = fadd(oy, fmul(l.dy, l.t));
            let yb = fadd(oy, fmul(l.dy, seg_end));
            let need = a & fcmp::<_CMP_NGT_UQ>(fmin(ya, yb), top);
            stats.cells += u64::from(a.count_ones());
            stats.tests += u64::from(need.count_ones());
            l.n = imask_add(l.n, a, l.n, one);
            if need != 0 {
                let ta = l.t;
                let px = fadd(splat(ctx.og[0]), fmul(l.dx, ta));
                let pz = fadd(splat(ctx.og[2]), fmul(l.dz, ta));
                let seg = Seg {
                    // Held inside the cell, as `GridRay::in_cell`.
                    u0: clamp01(fsub(px, itof(isub(l.c, ctx.bx)))),
                    v0: clamp01(fsub(pz, itof(isub(l.r, ctx.bz)))),
                    y0: ya,
                    du: l.dx,
                    dv: l.dz,
                    dy: l.dy,
                    s_max: fsub(seg_end, ta),
                };
                let h = [h00, h10, h01, h11];
                let (found, s) = surface_hit(ctx.recon, h, &seg, ta, need);
                let hit = need & found;
                if hit != 0 {
                    let t_hit = fadd(ta, s);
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
            l.c = imask_add(l.c, mx, l.c, l.sx);
            l.t = sel(mx, l.t, l.tmx);
            l.tmx = fmask_add(l.tmx, mx, l.tmx, l.tdx);
            l.r = imask_add(l.r, mz, l.r, l.sz);
            l.t = sel(mz, l.t, l.tmz);
            l.tmz = fmask_add(l.tmz, mz, l.tmz, l.tdz);
            let ended = none | (a & fcmp::<_CMP_GE_OQ>(tb, l.tend));
            l.t = sel(ended, l.t, inf);
            let zi = izero();
            let left = ilt(l.c, zi)
                | ilt(l.r, zi)
                | ige(l.c, ctx.cells_x)
                | ige(l.r, ctx.cells_z)
                | fcmp::<_CMP_GT_OQ>(l.t, l.tend);
            let done = a & left;
            if done != 0 {
                emit_lanes(ctx, l, done, None, true, emit);
                l.active &= !done;
            }
            // raster::cast_raster: rays still walking after CELLS_BEFORE_MIPMAP cells go on
            // through the max mipmap, 16 at a time.
            let long = l.active & ige(l.n, iset(crate::raster::CELLS_BEFORE_MIPMAP as i32));
            if long != 0 {
                mq.push(ctx, l, long, q, emit);
                l.active &= !long;
            }
        }
    };
}

pub(crate) use packet_kernel_cast;
