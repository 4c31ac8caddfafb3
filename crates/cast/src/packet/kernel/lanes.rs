//! The kernel's state: the per-lane ray and DDA (`Lanes`), the gather state of a stored grid
//! (`Level`), what a tile's lanes share (`Ctx`), and the few operations made of the backend's.
//!
//! Part of the packet kernel (`super`): expanded by each backend through `packet_kernel!`.

macro_rules! packet_kernel_lanes {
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
    };
}

pub(crate) use packet_kernel_lanes;
