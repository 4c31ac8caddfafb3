//! A frame, tile by tile: each tile is a pure function of the camera, the field, the distance
//! buffer and the method, writes only its own pixels and records its own statistics.

use hc_field::Sample;
use hc_scene::BvhStats;

use crate::camera::{Camera, Ray, RayGen32};
use crate::distance::DistanceBuffer;
use crate::methods::{naive, quadtree, raster};
use crate::objects::{ObjectStart, Objects};
use crate::packet::Kernel;
use crate::params::Recon;
use crate::reference::cast_reference;
use crate::shade::{Drape, EffectStats, Effects, Shading, flat_rgba, shade_hit, sky_rgba, srgb8};
use crate::tile::{Tile, frame_tiles};
use crate::traverse::{CastField, GridRay, Hit, RayStats};

/// Traversal methods selectable by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Cell DDA over the whole grid.
    Naive,
    /// Vertical ray coherence up image columns (approximate when the camera is pitched).
    Coherence,
    /// Max-mipmap traversal from the camera.
    Quadtree,
    /// The paper: DDA from the distance buffer's `t_start`.
    Raster,
    /// Max-mipmap traversal from `t_start`.
    Hybrid,
    /// The f64 exhaustive oracle.
    Reference,
    /// Starts at the exact hit of a previous exact pass (the distance buffer holds it): the
    /// floor — shading plus one intersection — no traversal can beat. Benchmark only.
    Oracle,
}

impl Method {
    /// All methods, in the order benchmarks list them.
    pub const ALL: [Method; 7] = [
        Method::Naive,
        Method::Coherence,
        Method::Quadtree,
        Method::Raster,
        Method::Hybrid,
        Method::Oracle,
        Method::Reference,
    ];
    /// Every method's name, in [`Method::ALL`] order.
    pub const NAMES: [&'static str; 7] = [
        "naive",
        "coherence",
        "quadtree",
        "raster",
        "hybrid",
        "oracle",
        "reference",
    ];
    /// Parses a method name.
    pub fn from_name(s: &str) -> Option<Method> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }
    /// The method's name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Naive => "naive",
            Method::Coherence => "coherence",
            Method::Quadtree => "quadtree",
            Method::Raster => "raster",
            Method::Hybrid => "hybrid",
            Method::Reference => "reference",
            Method::Oracle => "oracle",
        }
    }
    /// Whether the method carries state up whole image columns (`coherence`), and so casts
    /// in full-height strips rather than square tiles.
    pub fn columns(self) -> bool {
        self == Method::Coherence
    }
    /// Whether the method reads a distance buffer.
    pub fn needs_distance(self) -> bool {
        matches!(self, Method::Raster | Method::Hybrid | Method::Oracle)
    }
    /// Whether the method runs in SIMD packets where the kernel and the CPU allow
    /// ([`crate::packet`]); the others cast one ray at a time.
    pub fn has_packets(self) -> bool {
        matches!(
            self,
            Method::Raster | Method::Oracle | Method::Hybrid | Method::Quadtree
        )
    }
}

impl std::str::FromStr for Method {
    type Err = UnknownMethod;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::from_name(s).ok_or_else(|| UnknownMethod(s.to_string()))
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is no traversal method.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown method '{0}' (naive, coherence, quadtree, raster, hybrid, oracle, reference)")]
pub struct UnknownMethod(pub String);

/// What casting one tile cost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TileStats {
    /// Rays cast (BYPASS pixels are not).
    pub rays: u64,
    /// Rays that hit.
    pub hits: u64,
    /// Cells or nodes visited, tests run (primary and shadow rays).
    pub work: RayStats,
    /// What the effects did.
    pub effects: EffectStats,
    /// Work of primary rays in the objects' BVH (nodes visited, triangles tested).
    pub object_work: BvhStats,
    /// Work of shadow rays in the objects' BVH.
    pub object_shadow_work: BvhStats,
    /// Pixels whose nearest hit is an object.
    pub object_hits: u64,
    /// Wall time of the tile in nanoseconds (the starts' rasterization included).
    pub nanos: u64,
    /// Of which rasterizing the tile's own starts (the `tiles` source; 0 for the others).
    pub start_nanos: u64,
    /// Triangles rasterized for the tile's own starts.
    pub start_triangles: u64,
}

/// Everything a tile needs to know about the frame.
pub struct Frame<'a, S: Sample> {
    /// The field.
    pub field: &'a CastField<'a, S>,
    /// The camera.
    pub cam: &'a Camera,
    /// The method.
    pub method: Method,
    /// The surface, and where the height-plane test takes over.
    pub surface: Recon,
    /// The distance buffer (read by `raster` and `hybrid`).
    pub dist: Option<&'a DistanceBuffer>,
    /// Colours.
    pub shading: Shading,
    /// The camera's rays (`cam.rays()`), computed once per frame.
    pub rays: crate::camera::RayGen,
    /// What to compute beyond the hit.
    pub effects: Effects,
    /// The texture, present only when the `texture` effect is on.
    pub drape: Option<Drape<'a>>,
    /// The baked shadow mask, present only when the `baked-shadows` effect is on.
    pub shadow_mask: Option<&'a hc_field::ShadowMask>,
    /// Which kernel casts the primary rays (never changes the image).
    pub kernel: Kernel,
    /// The scene's objects, cast with the terrain (`None`: the terrain alone).
    pub objects: Option<Objects<'a>>,
}

impl<S: Sample> Frame<'_, S> {
    /// The frame's eye in grid units, relative to its cell ([`GridRay::eye`]): what every
    /// primary ray of `rays` starts from.
    #[inline]
    pub fn eye(&self, rays: &RayGen32) -> GridRay<f32> {
        GridRay::eye(rays.eye, self.field.cell)
    }

    /// First hit of pixel `(px, py)`'s ray `g` (the frame's [`RayGen32`] ray in grid units:
    /// `rays.f32()` once a frame, [`Frame::eye`] once, then `toward` each direction), one ray
    /// at a time.
    #[inline]
    pub fn cast_ray(
        &self,
        px: u32,
        py: u32,
        g: GridRay<f32>,
        work: &mut RayStats,
    ) -> (Option<Hit>, GridRay<f32>, bool) {
        let start = self.dist.map_or(0.0, |d| d.get(px, py));
        self.cast_ray_from(px, py, g, start, work)
    }

    /// [`Frame::cast_ray`] with the pixel's start given (`t_start`, BYPASS or INSIDE, read
    /// by the methods that read a distance buffer): a tile's own starts.
    #[inline]
    pub fn cast_ray_from(
        &self,
        px: u32,
        py: u32,
        g: GridRay<f32>,
        start: f32,
        work: &mut RayStats,
    ) -> (Option<Hit>, GridRay<f32>, bool) {
        let f = self.field;
        let k = self.surface;
        let hit = match self.method {
            // Without the column state a coherent ray is a naive one; `render_tile` carries it.
            Method::Naive | Method::Coherence => naive::cast_dda(f, k, &g, 0.0, work),
            Method::Quadtree => quadtree::cast_quadtree(f, k, &g, 0.0, work),
            Method::Raster | Method::Oracle => match raster::start_of(start) {
                None => return (None, g, false),
                Some(_) => raster::cast_raster(f, k, &g, start, work),
            },
            Method::Hybrid => match raster::start_of(start) {
                None => return (None, g, false),
                Some(_) => raster::cast_hybrid(f, k, &g, start, work),
            },
            Method::Reference => {
                let rd = self.rays.ray_f64(px, py);
                cast_reference(f, k.kind, &rd).map(|t| {
                    let (p, cell) = (rd.o + rd.d * t, f64::from(f.cell));
                    let c = ((p.x / cell).floor().max(0.0) as u32).min(f.h.width() - 2);
                    let r = ((p.z / cell).floor().max(0.0) as u32).min(f.h.depth() - 2);
                    Hit { t: t as f32, c, r }
                })
            }
        };
        (hit, g, true)
    }

    /// Casts and shades one tile into `rgba` (the whole frame's RGBA8 buffer) and `t_hit` (the
    /// whole frame's hit distances, -1 for a miss).
    pub fn render_tile(&self, tile: Tile, rgba: &mut [u8], t_hit: &mut [f32]) -> TileStats {
        let width = self.cam.width as usize;
        self.render_tile_with(tile, None, |px, py, c, t| {
            let i = py as usize * width + px as usize;
            rgba[4 * i..4 * i + 4].copy_from_slice(&c);
            t_hit[i] = t;
        })
    }

    /// Casts and shades one tile into the tile's own buffers (row-major, `tile.w` wide): what
    /// a worker thread owns while its tile is in flight.
    pub fn render_tile_local(&self, tile: Tile, rgba: &mut [u8], t_hit: &mut [f32]) -> TileStats {
        self.render_tile_local_from(tile, None, rgba, t_hit)
    }

    /// [`Frame::render_tile_local`], the rays starting from `starts` where given (the tile's
    /// own, row-major `tile.w` wide: the `tiles` source, [`crate::TileRaster`]) instead of the
    /// frame's distance buffer.
    pub fn render_tile_local_from(
        &self,
        tile: Tile,
        starts: Option<&[f32]>,
        rgba: &mut [u8],
        t_hit: &mut [f32],
    ) -> TileStats {
        debug_assert!(
            rgba.len() >= 4 * (tile.w * tile.h) as usize
                && t_hit.len() >= (tile.w * tile.h) as usize
        );
        self.render_tile_with(tile, starts, |px, py, c, t| {
            let i = ((py - tile.y0) * tile.w + (px - tile.x0)) as usize;
            rgba[4 * i..4 * i + 4].copy_from_slice(&c);
            t_hit[i] = t;
        })
    }

    /// The tile kernel: casts and shades every pixel of `tile` and hands each result to `put`
    /// (pixel, RGBA8, hit distance or -1). No allocation, no locking. The rays start from
    /// `local` where given (the tile's own starts, see [`Frame::render_tile_local_from`]),
    /// else from the frame's distance buffer. `raster`, `oracle`, `hybrid` and `quadtree` run
    /// in SIMD packets where the frame's [`Kernel`] and the CPU allow ([`crate::packet`]),
    /// every other method (and the scalar kernel) one ray at a time.
    pub fn render_tile_with(
        &self,
        tile: Tile,
        local: Option<&[f32]>,
        mut put: impl FnMut(u32, u32, [u8; 4], f32),
    ) -> TileStats {
        debug_assert!(local.is_none_or(|s| s.len() >= (tile.w * tile.h) as usize));
        let start = std::time::Instant::now();
        let mut st = TileStats::default();
        let rays = self.rays.f32();
        let kernel = self.kernel.resolve();
        let packets = self.method.has_packets()
            && kernel.is_packet()
            && crate::packet::supports(self.field)
            && crate::packet::fits(self.cam.width, self.cam.height);
        // `quadtree` is `hybrid` from the eye: the same packet walk with every start at 0.
        let starts = match (self.method, local, self.dist) {
            (Method::Quadtree, _, _) => Some(crate::packet::Starts::Eye),
            (_, Some(s), _) if self.method.needs_distance() => Some(crate::packet::Starts::Tile(s)),
            (_, _, Some(dist)) => Some(crate::packet::Starts::Frame(dist)),
            _ => None,
        };
        match starts {
            Some(starts) if packets => {
                let mut work = RayStats::default();
                let mut effects = EffectStats::default();
                let shade = self.packet_shade();
                crate::packet::cast_tile(
                    kernel,
                    self.field,
                    self.surface,
                    &rays,
                    starts,
                    if matches!(self.method, Method::Hybrid | Method::Quadtree) {
                        crate::packet::Walk::Mipmap
                    } else {
                        crate::packet::Walk::Cells
                    },
                    tile,
                    shade.as_ref(),
                    &mut work,
                    &mut effects,
                    &mut |px, py, hit, g, cast, rgba| {
                        st.rays += u64::from(cast);
                        match rgba {
                            // The packet's colour stands unless an object may be in view or
                            // in the way of the sun; then `finish` shades the pixel again (the
                            // same colour where no object is met).
                            Some(c)
                                if !self.objects.as_ref().is_some_and(|o| {
                                    self.may_meet_objects(o, px, py, hit.as_ref(), g)
                                }) =>
                            {
                                st.hits += u64::from(hit.is_some());
                                put(px, py, c, hit.map_or(-1.0, |h| h.t));
                            }
                            _ => self.finish(px, py, hit.as_ref(), g, &mut st, &mut put),
                        }
                    },
                );
                st.work.cells += work.cells;
                st.work.tests += work.tests;
                st.effects.shadow_rays += effects.shadow_rays;
            }
            _ => self.tile_scalar(tile, starts, &rays, &mut st, &mut put),
        }
        st.nanos = start.elapsed().as_nanos() as u64;
        st
    }

    /// What the packets can shade themselves for this frame's effects (the same colours as
    /// [`Frame::finish`]): flat or sun shading from either normals, traced shadows, fog and
    /// the sky — everything but the texture and the baked shadow mask.
    fn packet_shade(&self) -> Option<crate::packet::PacketShade> {
        let fx = &self.effects;
        let simple = !fx.texture && !fx.baked_shadows;
        (simple && *fx != Effects::NONE).then_some(crate::packet::PacketShade {
            sky: fx.sky,
            normals: fx.normals.then_some(self.shading.normals),
            traced_shadows: fx.traced_shadows && fx.normals,
            fog: fx.fog,
            shading: self.shading,
            cell: self.field.cell,
        })
    }

    /// The scalar kernel over a tile.
    fn tile_scalar(
        &self,
        tile: Tile,
        starts: Option<crate::packet::Starts<'_>>,
        rays: &RayGen32,
        st: &mut TileStats,
        put: &mut impl FnMut(u32, u32, [u8; 4], f32),
    ) {
        // Coherence walks each column of the tile bottom to top, carrying its state.
        let coherent = self.method == Method::Coherence;
        let (eye, cell) = (self.eye(rays), self.field.cell);
        for px in tile.x0..tile.x0 + tile.w {
            let mut column = crate::methods::coherence::Column::default();
            for k in 0..tile.h {
                let py = if coherent {
                    tile.y0 + tile.h - 1 - k
                } else {
                    tile.y0 + k
                };
                let g = eye.toward(glam::Vec3::from_array(rays.dir(px, py)), cell);
                let (hit, g, cast) = if coherent {
                    (
                        crate::methods::coherence::cast_coherent(
                            self.field,
                            self.surface,
                            &g,
                            &mut column,
                            &mut st.work,
                        ),
                        g,
                        true,
                    )
                } else {
                    let start = starts.map_or(0.0, |s| s.at(tile, px, py));
                    self.cast_ray_from(px, py, g, start, &mut st.work)
                };
                st.rays += u64::from(cast);
                self.finish(px, py, hit.as_ref(), &g, st, put);
            }
        }
    }

    /// Shades one pixel's result and hands it to `put`.
    #[inline]
    fn finish(
        &self,
        px: u32,
        py: u32,
        hit: Option<&Hit>,
        g: &GridRay<f32>,
        st: &mut TileStats,
        put: &mut impl FnMut(u32, u32, [u8; 4], f32),
    ) {
        if self.effects == Effects::NONE && self.objects.is_none() {
            // Distances only: no colour work at all.
            st.hits += u64::from(hit.is_some());
            put(px, py, [0, 0, 0, 255], hit.map_or(-1.0, |h| h.t));
            return;
        }
        if let Some(objects) = &self.objects
            && self.finish_object(objects, px, py, hit, st, put)
        {
            return;
        }
        let fx = &self.effects;
        let Some(h) = hit else {
            let rgba = if fx.sky {
                sky_rgba(g.d[1])
            } else {
                [0, 0, 0, 255]
            };
            put(px, py, rgba, -1.0);
            return;
        };
        st.hits += 1;
        let rgba = if !fx.normals && !fx.texture && fx.fog.is_none() {
            // Flat albedo: one table entry a pixel.
            flat_rgba(&self.shading, g.o[1] + g.d[1] * h.t)
        } else {
            let (work, tests) = (&mut st.work, &mut st.object_shadow_work);
            let shadowed = |n: glam::Vec3| self.in_shadow(g, h, n, work, tests);
            srgb8(shade_hit(
                self.field,
                &self.shading,
                fx,
                self.drape.as_ref(),
                self.shadow_mask,
                g,
                h,
                &mut st.effects,
                shadowed,
            ))
        };
        put(px, py, rgba, h.t);
    }

    /// Whether pixel `(px, py)` may see an object or the shadow of one: its ray enters a
    /// proxy (or the search starts at the eye, or no proxies were folded in), or its terrain
    /// hit is lit by the traced sun and an object may stand between them.
    #[inline]
    fn may_meet_objects(
        &self,
        objects: &Objects<'_>,
        px: u32,
        py: u32,
        hit: Option<&Hit>,
        g: &GridRay<f32>,
    ) -> bool {
        let in_view = match (objects.from, self.dist) {
            (ObjectStart::TStart, Some(d)) if !d.objects.is_empty() => {
                d.objects[py as usize * d.width as usize + px as usize] != crate::distance::BYPASS
            }
            _ => true,
        };
        in_view
            || (self.effects.traced_shadows
                && self.effects.normals
                && hit.is_some_and(|h| {
                    let cell = self.field.cell;
                    let w = g.world(h.t, cell);
                    // The shadow ray starts a lift above the hit (`in_shadow`): well inside
                    // a cell's slack.
                    objects
                        .shadows
                        .is_none_or(|b| b.may_shadow(w, f64::from(cell)))
                }))
    }

    /// Meets pixel `(px, py)`'s ray with the objects in `[t_from, terrain hit]`; when an
    /// object is nearer, shades it, hands it to `put` and says so (`false`: the terrain's
    /// result stands). `t_from` is the distance buffer's proxy start under
    /// [`ObjectStart::TStart`] (BYPASS: the ray enters no proxy, so no object), else 0; also 0
    /// where the buffer holds no proxies.
    #[inline]
    fn finish_object(
        &self,
        objects: &Objects<'_>,
        px: u32,
        py: u32,
        hit: Option<&Hit>,
        st: &mut TileStats,
        put: &mut impl FnMut(u32, u32, [u8; 4], f32),
    ) -> bool {
        let t_from = match (objects.from, self.dist) {
            (ObjectStart::TStart, Some(d)) if !d.objects.is_empty() => {
                let i = py as usize * d.width as usize + px as usize;
                match raster::start_of(d.objects[i]) {
                    Some(t) => f64::from(t),
                    None => return false,
                }
            }
            _ => 0.0,
        };
        let r = self.rays.ray_f64(px, py);
        let t_max = hit.map_or(f64::INFINITY, |h| f64::from(h.t));
        let mut bs = BvhStats::default();
        let found = if self.method == Method::Reference {
            objects.scene.reference_hit(r.o, r.d, 0.0, t_max)
        } else {
            objects.nearest(r.o, r.d, t_from, t_max, &mut bs)
        };
        st.object_work.nodes += bs.nodes;
        st.object_work.tests += bs.tests;
        let Some(oh) = found else {
            return false;
        };
        st.hits += 1;
        st.object_hits += 1;
        let rgba = if self.effects == Effects::NONE {
            [0, 0, 0, 255]
        } else {
            let (work, tests) = (&mut st.work, &mut st.object_shadow_work);
            let effects = &mut st.effects;
            srgb8(
                objects.shade(&self.shading, &self.effects, r.o, r.d, &oh, |p| {
                    effects.shadow_rays += 1;
                    self.sun_hidden(p, work, tests)
                }),
            )
        };
        put(px, py, rgba, oh.t as f32);
        true
    }

    /// Whether the sun is hidden from hit `h`: a secondary ray from just above the surface
    /// (along the normal `n`) towards the sun, by max-mipmap traversal (and through the
    /// objects' BVH).
    fn in_shadow(
        &self,
        g: &GridRay<f32>,
        h: &Hit,
        n: glam::Vec3,
        work: &mut RayStats,
        object_work: &mut BvhStats,
    ) -> bool {
        let p = g.at(h.t);
        let cell = self.field.cell;
        let lift = 1e-3 * cell + 1e-5 * p[1].abs();
        // In the primary ray's frame (relative to its base cell), as the packet kernels do.
        let o = glam::Vec3::new(p[0] * cell, p[1], p[2] * cell) + n * lift;
        let sg = GridRay::from_local(o, self.shading.sun, cell, g.base);
        quadtree::occluded(self.field, self.surface, &sg, work)
            || self.objects.as_ref().is_some_and(|objects| {
                objects.occluded(
                    g.world_of(o, cell),
                    self.shading.sun.as_dvec3(),
                    object_work,
                )
            })
    }

    /// Whether the sun is hidden from the world point `p` (an object's surface, lifted):
    /// by the terrain (max-mipmap traversal) or by an object.
    fn sun_hidden(&self, p: glam::DVec3, work: &mut RayStats, object_work: &mut BvhStats) -> bool {
        let ray = Ray {
            o: p,
            d: self.shading.sun,
        };
        let sg = GridRay::new(&ray, self.field.cell);
        if quadtree::occluded(self.field, self.surface, &sg, work) {
            return true;
        }
        self.objects
            .as_ref()
            .is_some_and(|o| o.occluded(p, self.shading.sun.as_dvec3(), object_work))
    }
}

/// The tiles a method casts a frame in ([`frame_tiles`]): `size x size` squares, except
/// `coherence`'s full-height strips ([`Method::columns`]).
pub fn tiles_for(method: Method, width: u32, height: u32, size: u32) -> Vec<Tile> {
    frame_tiles(width, height, size, method.columns())
}
