//! The field as casters see it, rays in grid units, box clipping and the cell DDA.
//!
//! Casters work in *grid units*: `x / cell` and `z / cell` horizontally (one cell = 1), `y` in
//! world units, and `t` still the distance along the unit world ray, so distances never need
//! converting. Cell `(c, r)` covers `[c, c+1] x [r, r+1]`.
//!
//! World-scale coordinates: an f32 ray's positions are *relative to the corner of the cell its
//! origin lies in* ([`GridRay::base`]), while cells stay absolute integers. A point along the
//! ray is then `o + d t` with `o` in `[0, 1)`, so its rounding grows with the distance walked,
//! not with how far from the field's corner the eye is: the f32 casters keep the tolerance
//! they have near the origin at 2e6 m and beyond (at 2e5 cells an absolute f32 position is a
//! 64th of a cell coarse). Every integer that meets a float here (cell faces, box sides) is the
//! difference `cell - base`, converted exactly below 2^24 cells.

use glam::{DVec3, Vec3};
use hc_field::{CellMipmap, Grid, GridView, HeightField, Sample, TypedView};

use crate::camera::{Ray, RayD};
use crate::surface::{CellRay, Real};

/// A height field and its cell mipmap, typed, for casting.
pub struct CastField<'a, S: Sample> {
    /// Heights.
    pub h: TypedView<'a, S>,
    /// Stored cell-mipmap levels 1.. (`mips[0]` is level 1); level 0 is the heights' cell max.
    pub mips: Vec<TypedView<'a, S>>,
    /// Horizontal spacing of samples.
    pub cell: f32,
    /// Lowest height.
    pub h_min: f32,
    /// Highest height.
    pub h_max: f32,
    /// Baked normals (`hc_field::NormalMap::words`, row-major, `h.width()` a row), when the
    /// pack has them: what the `baked` normal source reads.
    pub normals: Option<&'a [u32]>,
}

impl<S: Sample> CastField<'_, S> {
    /// `[t0, t1]` of the ray inside the field's box (from `t_from`, with the vertical slack of
    /// [`y_slack`]), or `None` when it misses the box or the field has no cell.
    #[inline]
    pub fn clip(&self, g: &GridRay<f32>, t_from: f32) -> Option<(f32, f32)> {
        let (w, d) = (self.h.width(), self.h.depth());
        if w < 2 || d < 2 {
            return None;
        }
        let slack = y_slack(self.h_min, self.h_max);
        let lo = [0.0, self.h_min - slack, 0.0];
        let hi = [(w - 1) as f32, self.h_max + slack, (d - 1) as f32];
        clip_box(g, lo, hi, t_from.max(0.0))
    }
}

/// A [`CastField`] of either sample type; match once per frame or tile, not per ray.
pub enum AnyField<'a> {
    /// 16-bit samples.
    U16(CastField<'a, u16>),
    /// f32 samples.
    F32(CastField<'a, f32>),
}

impl<'a> AnyField<'a> {
    /// Wraps a field and its mipmap (which is stored as the field is).
    pub fn new(field: &'a HeightField, mipmap: &'a CellMipmap) -> AnyField<'a> {
        fn typed<'a, S: Sample>(
            h: TypedView<'a, S>,
            field: &HeightField,
            mipmap: &'a CellMipmap,
        ) -> CastField<'a, S> {
            let (h_min, h_max) = field.height_range();
            let mips = mipmap
                .levels()
                .iter()
                .filter_map(Grid::typed::<S>)
                .collect();
            CastField {
                h,
                mips,
                cell: field.cell() as f32,
                h_min,
                h_max,
                normals: None,
            }
        }
        match field.grid().view() {
            GridView::U16(h) => AnyField::U16(typed(h, field, mipmap)),
            GridView::F32(h) => AnyField::F32(typed(h, field, mipmap)),
        }
    }
}

impl<'a> AnyField<'a> {
    /// The same field with its baked normals (the pack's `normals` section).
    ///
    /// # Panics
    /// If the map's size differs from the field's (the pack reader checks it).
    pub fn with_normals(mut self, map: &'a hc_field::NormalMap) -> Self {
        let (w, d, normals) = match &mut self {
            AnyField::U16(f) => (f.h.width(), f.h.depth(), &mut f.normals),
            AnyField::F32(f) => (f.h.width(), f.h.depth(), &mut f.normals),
        };
        assert_eq!((map.width(), map.depth()), (w, d), "normal map size");
        *normals = Some(map.words());
        self
    }
}

/// Runs `$body` with `$f` bound to the typed [`CastField`] inside an [`AnyField`].
#[macro_export]
macro_rules! with_field {
    ($any:expr, $f:ident => $body:expr) => {
        match $any {
            $crate::AnyField::U16($f) => $body,
            $crate::AnyField::F32($f) => $body,
        }
    };
}

/// A ray in grid units (see the module docs), positions relative to cell `base`.
#[derive(Clone, Copy, Debug)]
pub struct GridRay<R: Real> {
    /// Origin, relative to the corner of cell `base`.
    pub o: [R; 3],
    /// Direction: per unit of `t`.
    pub d: [R; 3],
    /// The cell (column, row) positions are relative to: the origin's own for f32 rays, `[0, 0]`
    /// for the f64 reference's (absolute).
    pub base: [i64; 2],
}

/// Largest base cell magnitude: cell faces `c - base` stay exact in f32 for fields below 2^24
/// cells a side; an origin farther out than that is placed relative to this cell instead.
const BASE_LIMIT: f64 = 16_777_216.0;

impl GridRay<f32> {
    /// From a ray for the f32 casters: its f64 origin placed relative to its own cell (in f64,
    /// then rounded), the direction in grid units. [`GridRay::eye`] then
    /// [`GridRay::toward`]: rays sharing an origin (a frame's primary rays) place it once.
    #[inline]
    pub fn new(ray: &Ray, cell: f32) -> Self {
        Self::eye(ray.o, cell).toward(ray.d, cell)
    }

    /// The origin `o` alone (no direction), relative to the cell it lies in: what every ray
    /// from it shares.
    pub fn eye(o: DVec3, cell: f32) -> Self {
        let c = f64::from(cell);
        let of = |v: f64| {
            let b = (v / c).floor();
            // NaN stays 0; beyond the limit, clamped (rounding grows there, nothing breaks).
            if b.is_nan() {
                0
            } else {
                b.clamp(-BASE_LIMIT, BASE_LIMIT) as i64
            }
        };
        let base = [of(o.x), of(o.z)];
        let local = Vec3::new(
            (o.x - base[0] as f64 * c) as f32,
            o.y as f32,
            (o.z - base[1] as f64 * c) as f32,
        );
        Self::from_local(local, Vec3::ZERO, cell, base)
    }

    /// The origin (and direction) in the grid of cells `s` times as large, placed relative to
    /// the coarse cell it lies in — integer arithmetic and two f32 operations an axis, no f64:
    /// how a bounding volume over a coarser grid (a pyramid level, TIN buckets, chunks) takes
    /// a frame's eye placed once at the field's cell.
    #[inline]
    pub fn coarser(&self, s: u32) -> Self {
        let s64 = i64::from(s);
        let base = [self.base[0].div_euclid(s64), self.base[1].div_euclid(s64)];
        let rest = [
            (self.base[0] - base[0] * s64) as f32,
            (self.base[1] - base[1] * s64) as f32,
        ];
        let inv = 1.0 / s as f32;
        GridRay {
            o: [
                (self.o[0] + rest[0]) * inv,
                self.o[1],
                (self.o[2] + rest[1]) * inv,
            ],
            d: [self.d[0] * inv, self.d[1], self.d[2] * inv],
            base,
        }
    }

    /// The absolute f64 ray of this origin (grid units, `base` 0) along the world direction
    /// `d`: the TIN's exact tests.
    #[inline]
    pub fn absolute_f64(&self, d: Vec3, cell: f32) -> GridRay<f64> {
        let c = f64::from(cell);
        GridRay {
            o: [
                self.base[0] as f64 + f64::from(self.o[0]),
                f64::from(self.o[1]),
                self.base[1] as f64 + f64::from(self.o[2]),
            ],
            d: [f64::from(d.x) / c, f64::from(d.y), f64::from(d.z) / c],
            base: [0, 0],
        }
    }

    /// The ray from this one's origin along the world direction `d` (scaled to grid units as
    /// [`GridRay::from_local`] does).
    #[inline(always)]
    pub fn toward(&self, d: Vec3, cell: f32) -> Self {
        let inv = 1.0 / cell;
        GridRay {
            d: [d.x * inv, d.y, d.z * inv],
            ..*self
        }
    }

    /// From an origin `o` in world units relative to the corner of cell `base` (world
    /// `base * cell`) and a world direction `d`: `o` and `d` scaled to grid units in f32, the
    /// operations the packet kernels repeat lane by lane.
    #[inline(always)]
    pub fn from_local(o: Vec3, d: Vec3, cell: f32, base: [i64; 2]) -> Self {
        let inv = 1.0 / cell;
        GridRay {
            o: [o.x * inv, o.y, o.z * inv],
            d: [d.x * inv, d.y, d.z * inv],
            base,
        }
    }

    /// The world point at `t` (f64: exact where the ray's positions are).
    #[inline]
    pub fn world(&self, t: f32, cell: f32) -> DVec3 {
        let p = self.at(t);
        self.world_of(Vec3::new(p[0] * cell, p[1], p[2] * cell), cell)
    }

    /// The world point of `local`, world units relative to the corner of cell `base` (as
    /// [`GridRay::from_local`] takes them).
    #[inline]
    pub fn world_of(&self, local: Vec3, cell: f32) -> DVec3 {
        let c = f64::from(cell);
        DVec3::new(
            self.base[0] as f64 * c + f64::from(local.x),
            f64::from(local.y),
            self.base[1] as f64 * c + f64::from(local.z),
        )
    }
}

impl GridRay<f64> {
    /// From an f64 world ray (absolute: `base` is `[0, 0]`).
    pub fn new_f64(ray: &RayD, cell: f64) -> Self {
        let (o, d) = (ray.o, ray.d);
        GridRay {
            o: [o.x / cell, o.y, o.z / cell],
            d: [d.x / cell, d.y, d.z / cell],
            base: [0, 0],
        }
    }
}

impl<R: Real> GridRay<R> {
    /// A box corner in absolute grid coordinates, relative to cell `base` (exact for the
    /// integer sides of cells and nodes below 2^24 cells).
    #[inline(always)]
    pub fn local_box(&self, p: [R; 3]) -> [R; 3] {
        let k = self.corner(0, 0);
        [p[0] + k[0], p[1], p[2] + k[1]]
    }

    /// Point at `t`, relative to cell `base`.
    #[inline(always)]
    pub fn at(&self, t: R) -> [R; 3] {
        [
            self.o[0] + self.d[0] * t,
            self.o[1] + self.d[1] * t,
            self.o[2] + self.d[2] * t,
        ]
    }

    /// The corner of cell `(c, r)` relative to cell `base` (exact below 2^24 cells).
    #[inline(always)]
    pub fn corner(&self, c: i64, r: i64) -> [R; 2] {
        [R::from_i64(c - self.base[0]), R::from_i64(r - self.base[1])]
    }

    /// The point at `t` in the frame of cell `(c, r)`: `(u, v)`, 0..1 across it when inside.
    #[inline(always)]
    pub fn uv(&self, c: u32, r: u32, t: R) -> (R, R) {
        let p = self.at(t);
        let k = self.corner(i64::from(c), i64::from(r));
        (p[0] - k[0], p[2] - k[1])
    }

    /// Absolute grid coordinates `(x, z)` of the point at `t` (rounded to the precision of
    /// their magnitude: for lookups such as a texture's, never for the walk).
    #[inline(always)]
    pub fn grid_xz(&self, t: R) -> [R; 2] {
        let p = self.at(t);
        let k = self.corner(0, 0);
        [p[0] - k[0], p[2] - k[1]]
    }

    /// The ray over `[ta, tb]` in the frame of cell `(c, r)`, its start held inside the cell.
    /// `ta` comes from a walk whose `t` is rounded (the DDA adds a rounding for every cell it
    /// crosses), so the point at `ta` can lie a hair outside the cell, where the cell's surface,
    /// extrapolated, rises by the wall's slope times the hair: a 50 m terrace wall across a 1 m
    /// cell stands 2.5 cm higher 5e-4 of a cell beyond the edge, above a ray that clears the
    /// wall's top by 1 cm (a false hit at the start, found by `tests/world_scale.rs` 240 cells
    /// from the eye). Held inside, the start errs by the ray's own slope times the hair.
    #[inline(always)]
    pub fn in_cell(&self, c: u32, r: u32, ta: R, tb: R) -> CellRay<R> {
        let (u0, v0) = self.uv(c, r, ta);
        let inside = |x: R| x.max(R::ZERO).min(R::ONE);
        CellRay {
            u0: inside(u0),
            v0: inside(v0),
            y0: self.o[1] + self.d[1] * ta,
            du: self.d[0],
            dv: self.d[2],
            dy: self.d[1],
            s_max: tb - ta,
        }
    }
}

/// Vertical slack of the field's bounding box. A ray that meets the surface exactly at the
/// lowest height would otherwise do so exactly where the clipped segment ends, and rounding
/// decides whether it is found; a little room below makes the crossing interior.
#[inline(always)]
pub fn y_slack<R: Real>(h_min: R, h_max: R) -> R {
    (R::ONE + h_min.abs().max(h_max.abs())) * R::c(1e-5)
}

/// `[t0, t1]` (with `t0 >= t_min`) where the ray is inside the box `lo..hi` (closed, absolute
/// grid coordinates), or `None`.
#[inline]
pub fn clip_box<R: Real>(ray: &GridRay<R>, lo: [R; 3], hi: [R; 3], t_min: R) -> Option<(R, R)> {
    let (lo, hi) = (ray.local_box(lo), ray.local_box(hi));
    let mut t0 = t_min;
    let mut t1 = R::inf();
    for k in 0..3 {
        let (o, d) = (ray.o[k], ray.d[k]);
        if d == R::ZERO {
            if o < lo[k] || o > hi[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((lo[k] - o) / d, (hi[k] - o) / d);
        let (a, b) = if a < b { (a, b) } else { (b, a) };
        t0 = t0.max(a);
        t1 = t1.min(b);
    }
    (t0 <= t1).then_some((t0, t1))
}

/// Cell-by-cell walk of a ray's footprint over the `(W-1) x (D-1)` cells, from `t0` to `t1`
/// (Amanatides & Woo), yielding `(c, r, ta, tb)` segments in order of `t`.
pub struct Dda<R: Real> {
    c: i64,
    r: i64,
    step: [i64; 2],
    t_max: [R; 2],
    t_delta: [R; 2],
    t: R,
    t_end: R,
    cells: [i64; 2],
}

impl<R: Real> Dda<R> {
    /// A walk over `cells_x x cells_z` cells from `t0` (inside or on the box) to `t1`.
    pub fn new(ray: &GridRay<R>, t0: R, t1: R, cells_x: u32, cells_z: u32) -> Self {
        let p = ray.at(t0);
        let clamp = |v: R, b: i64, n: u32| (v.floor().to_i64() + b).clamp(0, i64::from(n) - 1);
        let (c, r) = (
            clamp(p[0], ray.base[0], cells_x),
            clamp(p[2], ray.base[1], cells_z),
        );
        let axis = |o: R, d: R, cell: i64, b: i64| -> (i64, R, R) {
            if d > R::ZERO {
                (1, (R::from_i64(cell + 1 - b) - o) / d, R::ONE / d)
            } else if d < R::ZERO {
                (-1, (R::from_i64(cell - b) - o) / d, -R::ONE / d)
            } else {
                (0, R::inf(), R::inf())
            }
        };
        let (sx, tx, dx) = axis(ray.o[0], ray.d[0], c, ray.base[0]);
        let (sz, tz, dz) = axis(ray.o[2], ray.d[2], r, ray.base[1]);
        Dda {
            c,
            r,
            step: [sx, sz],
            t_max: [tx, tz],
            t_delta: [dx, dz],
            t: t0,
            t_end: t1,
            cells: [i64::from(cells_x), i64::from(cells_z)],
        }
    }
}

impl<R: Real> Dda<R> {
    /// Where the next cell begins, or `None` when the walk is over (the next [`Iterator::next`]
    /// would return `None`).
    #[inline]
    pub fn next_start(&self) -> Option<R> {
        let done = self.c < 0
            || self.r < 0
            || self.c >= self.cells[0]
            || self.r >= self.cells[1]
            || self.t > self.t_end;
        (!done).then_some(self.t)
    }
}

impl<R: Real> Iterator for Dda<R> {
    type Item = (u32, u32, R, R);
    #[inline]
    fn next(&mut self) -> Option<Self::Item> {
        self.next_start()?;
        let tb = self.t_max[0].min(self.t_max[1]).min(self.t_end);
        let item = (self.c as u32, self.r as u32, self.t, tb.max(self.t));
        if self.t_max[0] < self.t_max[1] {
            self.c += self.step[0];
            self.t = self.t_max[0];
            self.t_max[0] = self.t_max[0] + self.t_delta[0];
        } else if self.t_max[1] < R::inf() {
            self.r += self.step[1];
            self.t = self.t_max[1];
            self.t_max[1] = self.t_max[1] + self.t_delta[1];
        } else {
            // Vertical ray: one cell, done after it.
            self.t = R::inf();
        }
        if tb >= self.t_end {
            self.t = R::inf();
        }
        Some(item)
    }
}

/// Per-ray work counters, summed per tile for the profiler.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayStats {
    /// Cells (or hierarchy nodes) visited.
    pub cells: u64,
    /// Exact surface tests run.
    pub tests: u64,
}

/// A hit: distance along the ray and the cell it lies in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the unit ray.
    pub t: f32,
    /// Cell column.
    pub c: u32,
    /// Cell row.
    pub r: u32,
}

/// The integer-cell state of a max-mipmap walk, shared by `quadtree` (and so `hybrid`) and
/// the `cpu` distance source: the current cell `(c, r)`, the level `m` (the node is
/// `(c >> m, r >> m)`) and `t`. Tracking integer cells rather than re-deriving them from
/// positions means a rounding error can only put the walk in a cell it leaves at once through
/// the face already behind it, never skip one.
pub(crate) struct NodeWalk {
    /// Current cell column.
    pub c: i64,
    /// Current cell row.
    pub r: i64,
    /// Current level.
    pub m: usize,
    /// Distance along the ray where the walk is.
    pub t: f32,
    cells_x: i64,
    cells_z: i64,
    top: usize,
    inv_x: f32,
    inv_z: f32,
}

/// The node a walk is in and where the ray leaves it.
pub(crate) struct Node {
    /// Node column at the walk's level.
    pub nc: i64,
    /// Node row.
    pub nr: i64,
    /// Where the ray crosses the x face it is heading for (infinite if it never does).
    t_x: f32,
    /// The same for the z face.
    t_z: f32,
    /// Where the ray leaves the node (never before the walk's `t`, never after `t_end`).
    pub t_exit: f32,
}

impl NodeWalk {
    /// A walk over `cells_x x cells_z` cells with `top` levels above the cells, starting at
    /// `t0` at the top level.
    #[inline]
    pub fn new(g: &GridRay<f32>, t0: f32, cells_x: i64, cells_z: i64, top: usize) -> Self {
        let p = g.at(t0);
        NodeWalk {
            c: (p[0].floor() as i64 + g.base[0]).clamp(0, cells_x - 1),
            r: (p[2].floor() as i64 + g.base[1]).clamp(0, cells_z - 1),
            m: top,
            t: t0,
            cells_x,
            cells_z,
            top,
            inv_x: if g.d[0] != 0.0 { 1.0 / g.d[0] } else { 0.0 },
            inv_z: if g.d[2] != 0.0 { 1.0 / g.d[2] } else { 0.0 },
        }
    }

    /// Whether the walk has left the grid or gone past `t_end`.
    #[inline]
    pub fn done(&self, t_end: f32) -> bool {
        self.c < 0
            || self.r < 0
            || self.c >= self.cells_x
            || self.r >= self.cells_z
            || self.t > t_end
    }

    /// The current node and where the ray leaves it (the planes of its far faces).
    #[inline]
    pub fn node(&self, g: &GridRay<f32>, t_end: f32) -> Node {
        let m = self.m;
        let (nc, nr) = (self.c >> m, self.r >> m);
        let t_x = if g.d[0] != 0.0 {
            let x = if g.d[0] > 0.0 { (nc + 1) << m } else { nc << m };
            ((x - g.base[0]) as f32 - g.o[0]) * self.inv_x
        } else {
            f32::INFINITY
        };
        let t_z = if g.d[2] != 0.0 {
            let z = if g.d[2] > 0.0 { (nr + 1) << m } else { nr << m };
            ((z - g.base[1]) as f32 - g.o[2]) * self.inv_z
        } else {
            f32::INFINITY
        };
        Node {
            nc,
            nr,
            t_x,
            t_z,
            t_exit: t_x.min(t_z).min(t_end).max(self.t),
        }
    }

    /// Skips `node`: into the neighbour across its exit face (staying within the node's span
    /// on the other axis), one level up.
    #[inline]
    pub fn skip(&mut self, g: &GridRay<f32>, node: &Node) {
        let m = self.m;
        let (nc, nr) = (node.nc, node.nr);
        let span = (1i64 << m) - 1;
        let p = g.at(node.t_exit);
        if node.t_x <= node.t_z {
            self.c = if g.d[0] > 0.0 {
                (nc + 1) << m
            } else {
                (nc << m) - 1
            };
            self.r = (p[2].floor() as i64 + g.base[1])
                .clamp(nr << m, (nr << m) + span)
                .min(self.cells_z - 1);
        } else {
            self.r = if g.d[2] > 0.0 {
                (nr + 1) << m
            } else {
                (nr << m) - 1
            };
            self.c = (p[0].floor() as i64 + g.base[0])
                .clamp(nc << m, (nc << m) + span)
                .min(self.cells_x - 1);
        }
        self.t = node.t_exit;
        self.m = (m + 1).min(self.top);
    }
}
