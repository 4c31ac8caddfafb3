//! Shading a packet's hits: normals (cell, smooth, baked), sun light, fog and the sky, into RGBA8
//! (the scalar `Frame::finish`, lane for lane).
//!
//! Part of the packet kernel (`super`): expanded by each backend through `packet_kernel!`.

macro_rules! packet_kernel_shade {
    ($feat:literal) => {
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
    };
}

pub(crate) use packet_kernel_shade;
