//! The packet kernel, written once for every instruction set: a macro that each backend
//! ([`super::avx512`], [`super::avx2`]) expands after defining its vector types (`F`: f32
//! lanes, `I`: i32 lanes, `M`: a bit mask, one bit a lane), `LANES`, and the operations
//! below by name (`fadd`, `gather_f`, `icompress`, ...), each an exact IEEE operation with the
//! same result in every lane as the scalar code's (no fused multiply-add anywhere). So both
//! backends are the same kernel, lane for lane, and both are the scalar walk bit for bit.
//! `$feat` is the backend's `target_feature` list: every function is compiled for it, so the
//! operations inline into one another.

macro_rules! packet_kernel {
    ($feat:literal) => {
        use hc_field::{Sample, SampleKind};

        use super::{Emit, MAX_MIPS, PacketShade, Starts, Walk};
        use crate::camera::RayGen32;
        use crate::distance::{BYPASS, INSIDE};
        use crate::params::Recon;
        use crate::surface::SurfaceKind;
        use crate::tile::Tile;
        use crate::traverse::{CastField, GridRay, Hit, RayStats, y_slack};

        /// One packet's per-lane state: the ray (grid units; the origin is the eye, shared) and
        /// the DDA of [`crate::traverse::Dda`].
        #[derive(Clone, Copy)]
        struct Lanes {
            pix: I,
            dx: F,
            dy: F,
            dz: F,
            c: I,
            r: I,
            sx: I,
            sz: I,
            t: F,
            tmx: F,
            tmz: F,
            tdx: F,
            tdz: F,
            tend: F,
            /// Cells walked.
            n: I,
            active: M,
        }

        impl Lanes {
            /// No lane active, everything zero.
            #[target_feature(enable = $feat)]
            #[inline]
            fn empty() -> Self {
                let (z, zi) = (fzero(), izero());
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
        #[derive(Clone, Copy)]
        struct Level<S> {
            data: *const S,
            quant: hc_field::Quant,
            /// Index of the last pair of 16-bit samples (`storage().len() - 2`, at least 0).
            last_pair: I,
            /// The only sample of a 16-bit grid that stores one (no pair to gather a word of).
            single: Option<f32>,
            shift: I,
            shift2: I,
            low: I,
            tiles_x: I,
            /// Indices are read as unsigned and byte offsets formed in 64 bits (grids of at
            /// least [`super::wide_gathers_from`] samples: past 2^29, 32-bit offsets overflow).
            wide: bool,
        }

        impl<S: Sample> Level<S> {
            /// The gather state of `v`, whose gathers are wide from `wide_from` samples.
            #[target_feature(enable = $feat)]
            #[inline]
            fn of(v: &hc_field::TypedView<'_, S>, wide_from: usize) -> Self {
                let layout = v.layout();
                let s = layout.shift() as i32;
                let n = v.storage().len();
                Level {
                    data: v.storage().as_ptr(),
                    quant: v.quant(),
                    // Up to 2^32 samples (`supports`): the bits of the u32 index.
                    last_pair: iset(n.saturating_sub(2) as u32 as i32),
                    wide: n >= wide_from,
                    single: (n < 2 && S::KIND == SampleKind::U16).then(|| v.get(0, 0)),
                    shift: iset(s),
                    shift2: iset(2 * s),
                    low: iset((1 << s) - 1),
                    tiles_x: iset(layout.tiles_x() as i32),
                }
            }
        }

        /// What is the same for every lane of a tile.
        struct Ctx<'a, S> {
            /// The heights.
            h: Level<S>,
            /// The cell mipmap's levels 1.. (`CastField::mips`), read by shadow rays.
            mips: &'a [hc_field::TypedView<'a, S>],
            /// Their gather states, made once a tile (`levels[i]` is `mips[i]`'s; the heights'
            /// past `mips.len()`, never read).
            levels: [Level<S>; MAX_MIPS],
            /// Max-mipmap walks' work (shadow rays, `hybrid`): nodes visited, surface tests.
            walk_work: std::cell::Cell<[u64; 2]>,
            /// Shadow rays cast.
            shadow_rays: std::cell::Cell<u64>,
            cells_x: I,
            cells_z: I,
            /// The eye in grid units relative to its cell (`GridRay::eye`): the origin
            /// of every lane's ray.
            og: [f32; 3],
            /// That cell (`GridRay::base`), and splatted: positions are relative to it, cells
            /// absolute.
            base: [i64; 2],
            bx: I,
            bz: I,
            /// The field's box relative to `base` (`clip_box`'s `local_box`).
            lo: [f32; 3],
            hi: [f32; 3],
            inv_cell: f32,
            recon: Recon,
            rays: &'a RayGen32,
            starts: Starts<'a>,
            tile: Tile,
            shade: Option<&'a PacketShade>,
            /// Water's RGBA8 when flat, and albedo.
            water_rgba: u32,
            /// The baked normals (`CastField::normals`), row-major, `width` words a row.
            normals: Option<&'a [u32]>,
            width: I,
            /// The normals' gathers are wide.
            normals_wide: bool,
        }

        #[target_feature(enable = $feat)]
        #[inline]
        fn splat(x: f32) -> F {
            fset(x)
        }
        /// `-x` (the sign flipped, as Rust's `-` does; not `0 - x`, which differs on zeros).
        #[target_feature(enable = $feat)]
        #[inline]
        fn neg(x: F) -> F {
            ffrom_bits(ixor(fbits(x), iset(i32::MIN)))
        }

        /// `a < b`, ordered.
        #[target_feature(enable = $feat)]
        #[inline]
        fn lt(a: F, b: F) -> M {
            fcmp::<_CMP_LT_OQ>(a, b)
        }
        #[target_feature(enable = $feat)]
        #[inline]
        fn le(a: F, b: F) -> M {
            fcmp::<_CMP_LE_OQ>(a, b)
        }

        impl<S: Sample> Level<S> {
            /// [`hc_field::TileLayout::index`] of `(c, r)`, lane by lane.
            #[target_feature(enable = $feat)]
            #[inline]
            fn index(&self, c: I, r: I) -> I {
                let tile = iadd(
                    imul(isrlv(r, self.shift), self.tiles_x),
                    isrlv(c, self.shift),
                );
                let within = ior(isllv(iand(r, self.low), self.shift), iand(c, self.low));
                ior(isllv(tile, self.shift2), within)
            }

            /// Heights at `idx` for the lanes of `k` (0 elsewhere), decoded as `Sample::decode`.
            #[target_feature(enable = $feat)]
            #[inline]
            unsafe fn fetch(&self, k: M, idx: I) -> F {
                match S::KIND {
                    // SAFETY (every arm): the caller's indices are of samples inside the grid, so
                    // inside `storage()`; a 16-bit grid of one sample is not read at all.
                    SampleKind::F32 if self.wide => unsafe {
                        ffrom_bits(gather_i_wide::<4>(izero(), k, idx, self.data.cast()))
                    },
                    SampleKind::F32 => unsafe { gather_f(fzero(), k, idx, self.data.cast()) },
                    SampleKind::U16 if self.single.is_some() => {
                        sel(k, z(), splat(self.single.unwrap_or(0.0)))
                    }
                    SampleKind::U16 => {
                        // The 32-bit word at sample min(idx, n - 2) holds the sample (low half) or,
                        // for the last sample only, its predecessor and it (high half): never a
                        // byte outside the storage, and no alignment needed.
                        let (at, words) = if self.wide {
                            let at = imin_u(idx, self.last_pair);
                            (at, unsafe {
                                gather_i_wide::<2>(izero(), k, at, self.data.cast())
                            })
                        } else {
                            let at = imin(idx, self.last_pair);
                            (at, unsafe {
                                gather_i::<2>(izero(), k, at, self.data.cast())
                            })
                        };
                        let half = islli::<4>(isub(idx, at));
                        let q = iand(isrlv(words, half), iset(0xffff));
                        fadd(
                            splat(self.quant.offset),
                            fmul(splat(self.quant.scale), itof(q)),
                        )
                    }
                }
            }
        }

        /// The RGBA8 colours of the lanes as `Frame`'s scalar shading makes them (see
        /// [`PacketShade`]): misses (`hit` none) the sky or black, hits at `t` in cells with
        /// corners `h` flat or lit by the patch normal.
        #[target_feature(enable = $feat)]
        #[inline]
        unsafe fn colours<S: Sample>(
            ctx: &Ctx<'_, S>,
            sh: &PacketShade,
            l: &Lanes,
            k: M,
            hit: Option<(F, [F; 4])>,
        ) -> I {
            let tb = crate::shade::tables();
            let black = iset(u32::from_le_bytes([0, 0, 0, 255]) as i32);
            let lut = |x: F| {
                // shade::lut_index
                let i = ftoi(fadd(
                    fmul(clamp01(x), splat((crate::shade::COLOUR_LUT - 1) as f32)),
                    splat(0.5),
                ));
                imin(i, iset(crate::shade::COLOUR_LUT as i32 - 1))
            };
            // SAFETY (every gather): indices are table entries (clamped into 0..COLOUR_LUT, times
            // 3 plus 0..3 for the albedo's three channels).
            let Some((t, h)) = hit else {
                if !sh.sky {
                    return black;
                }
                return unsafe { gather_i::<4>(black, k, lut(l.dy), tb.sky.as_ptr().cast()) };
            };
            let s = &sh.shading;
            let y = fadd(splat(ctx.og[1]), fmul(l.dy, t));
            let water = match s.sea_level {
                Some(sea) => le(y, splat(sea + 0.05)),
                None => 0,
            };
            let idx = lut(fdiv(fsub(y, splat(s.ramp.0)), splat(s.ramp.1 - s.ramp.0)));
            let px = fadd(splat(ctx.og[0]), fmul(l.dx, t));
            let pz = fadd(splat(ctx.og[2]), fmul(l.dz, t));
            // The light a hit's albedo is multiplied by (none without normals: shade_hit's albedo
            // alone).
            let light = match sh.normals {
                None if sh.fog.is_none() => {
                    // Flat albedo: one table entry a pixel (Frame::finish's flat_rgba).
                    let flat = unsafe { gather_i::<4>(black, k, idx, tb.flat.as_ptr().cast()) };
                    return imov(flat, water, iset(ctx.water_rgba as i32));
                }
                None => None,
                Some(source) => {
                    // SAFETY: the hit lanes' cells are cells of the grid.
                    let n = unsafe { normal(ctx, source, l, k, px, pz, h, splat(sh.cell)) };
                    let mut diffuse = fmax(
                        fadd(
                            fadd(fmul(n[0], splat(s.sun.x)), fmul(n[1], splat(s.sun.y))),
                            fmul(n[2], splat(s.sun.z)),
                        ),
                        z(),
                    );
                    if sh.traced_shadows {
                        // Frame::in_shadow: from just above the hit (along the normal) to the sun.
                        let lit = k & lt(z(), diffuse);
                        if lit != 0 {
                            let cell = sh.cell;
                            let lift = fadd(splat(1e-3 * cell), fmul(splat(1e-5), fabs(y)));
                            let inv = splat(1.0 / cell);
                            let world =
                                |p: F, scale: f32, n: F| fadd(fmul(p, splat(scale)), fmul(n, lift));
                            let o = [
                                fmul(world(px, cell, n[0]), inv),
                                fadd(y, fmul(n[1], lift)),
                                fmul(world(pz, cell, n[2]), inv),
                            ];
                            let sun = [s.sun.x * (1.0 / cell), s.sun.y, s.sun.z * (1.0 / cell)];
                            let hidden = occluded(ctx, lit, o, sun);
                            diffuse = sel(hidden, diffuse, z());
                            ctx.shadow_rays
                                .set(ctx.shadow_rays.get() + u64::from(lit.count_ones()));
                        }
                    }
                    Some(fadd(
                        splat(s.ambient),
                        fmul(splat(1.0 - s.ambient), diffuse),
                    ))
                }
            };
            // shade::fog_amount, and the lerp towards the fog's colour.
            let fog = sh.fog.map(|fog| {
                let k = fsub(splat(1.0), exp_neg(fdiv(t, splat(fog))));
                (k, fsub(splat(1.0), k))
            });
            let water_albedo = crate::shade::WATER.to_array();
            let fog_colour = crate::shade::FOG.to_array();
            let idx3 = imul(idx, iset(3));
            let mut out = iset(i32::from_le_bytes([0, 0, 0, 255]));
            for (ch, &w) in water_albedo.iter().enumerate() {
                let a = unsafe {
                    gather_f(
                        z(),
                        k,
                        iadd(idx3, iset(ch as i32)),
                        tb.albedo.as_ptr().cast(),
                    )
                };
                let a = sel(water, a, splat(w));
                let mut lin = match light {
                    Some(light) => fmul(a, light),
                    None => a,
                };
                if let Some((k, keep)) = fog {
                    lin = fadd(fmul(lin, keep), fmul(splat(fog_colour[ch]), k));
                }
                // shade::to_srgb8
                let si = ftoi(fmul(
                    clamp01(lin),
                    splat(crate::shade::COLOUR_LUT as f32 - 1.0),
                ));
                let byte = unsafe { gather_i::<4>(izero(), k, si, tb.srgb.as_ptr().cast()) };
                out = ior(out, isllv(byte, iset(8 * ch as i32)));
            }
            out
        }

        /// The unit normal at the hit lanes `k` (hit points `px, pz` in grid units, in cells with
        /// corners `h`) from `source`: `shade::normal` or `shade::smooth_normal`.
        #[allow(clippy::too_many_arguments)]
        #[target_feature(enable = $feat)]
        #[inline]
        unsafe fn normal<S: Sample>(
            ctx: &Ctx<'_, S>,
            source: crate::params::NormalSource,
            l: &Lanes,
            k: M,
            px: F,
            pz: F,
            h: [F; 4],
            cell: F,
        ) -> [F; 3] {
            let u = clamp01(fsub(px, itof(isub(l.c, ctx.bx))));
            let v = clamp01(fsub(pz, itof(isub(l.r, ctx.bz))));
            let (nx, nz) = match source {
                crate::params::NormalSource::Cell => {
                    // shade::normal: the patch's gradient at the hit point.
                    let b = fsub(h[1], h[0]);
                    let c = fsub(h[2], h[0]);
                    let e = fadd(fsub(fsub(h[0], h[1]), h[2]), h[3]);
                    (
                        neg(fdiv(fadd(b, fmul(e, v)), cell)),
                        neg(fdiv(fadd(c, fmul(e, u)), cell)),
                    )
                }
                source => {
                    // shade::smooth_normal: central-difference gradients at the four corners,
                    // blended; shade::baked_normal: the same blend of the baked gradients.
                    let one = iset(1);
                    let (c1, r1) = (iadd(l.c, one), iadd(l.r, one));
                    let corners = [(l.c, l.r), (c1, l.r), (l.c, r1), (c1, r1)];
                    let g = match (source, ctx.normals) {
                        (crate::params::NormalSource::Baked, Some(words)) => {
                            corners.map(|(c, r)| {
                                // SAFETY: a hit cell's corners are samples of the grid, and the map
                                // has one word a sample, `width` a row.
                                unsafe { baked_gradient(ctx, words, k, c, r) }
                            })
                        }
                        // SAFETY: every sample is clamped into the grid.
                        _ => corners.map(|(c, r)| unsafe { vertex_gradient(ctx, k, c, r, cell) }),
                    };
                    let [g00, g10, g01, g11] = g;
                    let lerp = |a: F, b: F, t: F| fadd(a, fmul(fsub(b, a), t));
                    let gx = lerp(lerp(g00.0, g10.0, u), lerp(g01.0, g11.0, u), v);
                    let gz = lerp(lerp(g00.1, g10.1, u), lerp(g01.1, g11.1, u), v);
                    (neg(gx), neg(gz))
                }
            };
            let one = splat(1.0);
            let len = fsqrt(fadd(fadd(fmul(nx, nx), fmul(one, one)), fmul(nz, nz)));
            let inv = fdiv(one, len);
            [fmul(nx, inv), fmul(one, inv), fmul(nz, inv)]
        }

        /// `shade::exp_neg`, lane by lane (the same operations in the same order).
        #[target_feature(enable = $feat)]
        #[inline]
        fn exp_neg(x: F) -> F {
            use crate::shade::{EXP_P, LN2_HI, LN2_LO};
            const LOG2E: f32 = std::f32::consts::LOG2_E;
            let v = fmin(fmax(neg(x), splat(-87.0)), z());
            let n = floor(fadd(fmul(v, splat(LOG2E)), splat(0.5)));
            let r = fsub(fsub(v, fmul(n, splat(LN2_HI))), fmul(n, splat(LN2_LO)));
            let zz = fmul(r, r);
            let mut p = splat(EXP_P[0]);
            for &c in &EXP_P[1..] {
                p = fadd(fmul(p, r), splat(c));
            }
            let scale = ffrom_bits(islli::<23>(iadd(ftoi(n), iset(127))));
            let e = fmul(fadd(fadd(fmul(p, zz), r), splat(1.0)), scale);
            sel(fcmp::<_CMP_GT_OQ>(x, splat(87.0)), e, z())
        }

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

        /// `shade::vertex_gradient` at samples `(c, r)`, lane by lane: `(dy/dx, dy/dz)` by central
        /// differences, one-sided at the field's edges.
        #[target_feature(enable = $feat)]
        #[inline]
        unsafe fn vertex_gradient<S: Sample>(
            ctx: &Ctx<'_, S>,
            k: M,
            c: I,
            r: I,
            cell: F,
        ) -> (F, F) {
            let one = iset(1);
            let zero = izero();
            // The last sample's column and row: W-1 and D-1, the DDA's cell counts.
            let c0 = imax(isub(c, one), zero);
            let c1 = imin(iadd(c, one), ctx.cells_x);
            let r0 = imax(isub(r, one), zero);
            let r1 = imin(iadd(r, one), ctx.cells_z);
            // SAFETY: 0 <= c0..c1 <= W-1 and 0 <= r0..r1 <= D-1: samples of the grid.
            let (hx1, hx0, hz1, hz0) = unsafe {
                (
                    ctx.h.fetch(k, ctx.h.index(c1, r)),
                    ctx.h.fetch(k, ctx.h.index(c0, r)),
                    ctx.h.fetch(k, ctx.h.index(c, r1)),
                    ctx.h.fetch(k, ctx.h.index(c, r0)),
                )
            };
            let span = |a: I, b: I| fmul(itof(imax(isub(b, a), one)), cell);
            (
                fdiv(fsub(hx1, hx0), span(c0, c1)),
                fdiv(fsub(hz1, hz0), span(r0, r1)),
            )
        }

        /// `hc_field::decode_gradient` of the baked word at sample `(c, r)`, lanes `k`: the two
        /// half floats widened exactly, each clamped with `max` then `min` (a NaN to the low end),
        /// as the scalar decoder does.
        ///
        /// # Safety
        /// Every lane of `k` is a sample of the grid; `words` has one word a sample, `ctx.width` a
        /// row.
        #[target_feature(enable = $feat)]
        #[inline]
        unsafe fn baked_gradient<S: Sample>(
            ctx: &Ctx<'_, S>,
            words: &[u32],
            k: M,
            c: I,
            r: I,
        ) -> (F, F) {
            let idx = iadd(imul(r, ctx.width), c);
            // SAFETY: as the caller promises, every index of `k` is inside `words`.
            let w = unsafe {
                match ctx.normals_wide {
                    true => gather_i_wide::<4>(izero(), k, idx, words.as_ptr().cast()),
                    false => gather_i::<4>(izero(), k, idx, words.as_ptr().cast()),
                }
            };
            let m = hc_field::MAX_GRADIENT;
            let widen = |halves: I| {
                let x = half_to_f(halves);
                fmin(fmax(x, splat(-m)), splat(m))
            };
            (widen(w), widen(isrli::<16>(w)))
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

pub(super) use packet_kernel;
