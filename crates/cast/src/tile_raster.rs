//! The `tiles` distance source: the bounding volume of a pyramid level rasterized into each
//! screen tile by the job that casts the tile, just before it casts (issue 30).
//!
//! The paper's distance stage (sections 5 and 6.3) rasterizes the level's mesh on a GPU beside
//! the CPU. Without one, a frame-wide pass on the casters' own cores costs a barrier, a second
//! pool of threads and a buffer that leaves the cache before the casts read it. Here each tile
//! finds its own triangles: a front-to-back walk of the max pyramid from its top down to the
//! level, culled by the tile's frustum (four planes through the eye, a pixel wider than the
//! tile's pixel centres) and, once every pixel of the tile has a start, by occlusion (a node
//! no nearer than the tile's farthest start cannot lower any of them — the idea of *Masked
//! Software Occlusion Culling*, Hasselgren, Andersson and Akenine-Möller, HPG 2016, at the
//! granularity of a tile). The node of level `k` over cell `(i, j)` bounds, from above, every
//! level-`L` vertex inside it (its four corners' maximum; see [`crate::BoundLevel`]), so a
//! node's box from the volume's floor to that height holds all the volume it covers.
//!
//! A leaf — one level-`L` cell — is drawn exactly as the `cpu` source sees it: the cell's two
//! triangles (diagonal (0,0)-(1,1)) and, on the level's border, the skirts down to the floor.
//! Rasterization is homogeneous (Olano and Greer 1997): for a triangle `A, B, C` relative to
//! the eye and a pixel's direction `d`, the edge functions `d . (B x C)`, `d . (C x A)`,
//! `d . (A x B)` are linear in the pixel's coordinates, all share the sign of
//! `V = A . (B x C)` exactly when the ray passes through the triangle, and the ray meets the
//! triangle's plane at `t = V / (sum of the three)`. No clipping: a triangle behind or around
//! the eye needs none. Everything is f64 relative to the eye; a pixel is covered when its edge
//! functions pass within `4e-6` of the edge's angular size (more than the f32 rays' rounding,
//! so a ray the casters send through a triangle's edge is never missed), and back faces (the
//! eye on their inner side) are skipped: a ray enters a closed volume through a front face.
//! The start is the nearest entry less [`crate::distance::margin`], as for every source; a
//! pixel no face covers misses the volume (BYPASS). An eye inside the volume starts every ray
//! at 0 (INSIDE); an eye below the floor (rays may enter through it) takes the `cpu` source's
//! per-ray walk for the tile, its exact twin.

use glam::DVec3;
use hc_field::{Grid, GridView, MaxPyramid};

use crate::camera::Camera;
use crate::distance::{BoundLevel, Bounding, INSIDE, fill_cpu_tile, start_of_entry};
use crate::tile::Tile;
use crate::traverse::y_slack;

/// A pyramid level, ready to be rasterized tile by tile. Made once per level and kept: it
/// holds views of the pyramid's levels, nothing per frame.
pub struct TileRaster<'a> {
    /// The same volume for the per-ray walk (an eye below the floor) and the eye-inside test.
    bound: BoundLevel<'a>,
    /// Levels `L..=top`.
    levels: Vec<GridView<'a>>,
    level: usize,
    cell: f64,
    /// The volume's floor: below the field's lowest point by the same slack as the `cpu`
    /// source's box.
    floor: f64,
    /// The level's footprint: `[0, extent]` in x and z (world units).
    extent: [f64; 2],
    /// Level-`L` cells along x and z.
    cells: [u32; 2],
    /// Per relative level `k`, row-major over its cells: the lowest level-`L` vertex under
    /// each (the boxes' bottoms away from the skirts; the max pyramid gives their tops).
    mins: Vec<Vec<f32>>,
}

/// What rasterizing one tile did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RasterStats {
    /// Pyramid nodes tested against the tile.
    pub nodes: u64,
    /// Triangles set up (front faces whose box meets the tile).
    pub triangles: u64,
}

impl<'a> TileRaster<'a> {
    /// Level `level >= 1` of `pyramid` for a field of cell size `cell` and lowest height
    /// `h_min`; `None` when the pyramid has no such level.
    pub fn new(pyramid: &'a MaxPyramid, level: usize, cell: f32, h_min: f32) -> Option<Self> {
        let bound = BoundLevel::new(pyramid, level, cell, h_min)?;
        let levels: Vec<GridView<'a>> = (level..=pyramid.len())
            .filter_map(|k| pyramid.level(k))
            .map(Grid::view)
            .collect();
        let grid = pyramid.level(level)?;
        let cells = [grid.width().max(2) - 1, grid.depth().max(2) - 1];
        let spacing = f64::from(cell) * f64::from(1u32 << level);
        let top = bound.top();
        let mins = min_levels(&levels);
        Some(TileRaster {
            bound,
            levels,
            level,
            cell: f64::from(cell),
            floor: f64::from(h_min - 2.0 * y_slack(h_min, top)),
            extent: [f64::from(cells[0]) * spacing, f64::from(cells[1]) * spacing],
            cells,
            mins,
        })
    }

    /// The level it rasterizes.
    pub fn level(&self) -> usize {
        self.level
    }

    /// The frame's setup for camera `cam`, the margin multiplied by `margin_scale` (at least
    /// 1): what every tile of the frame shares.
    pub fn frame(&self, cam: &Camera, margin_scale: f32) -> RasterFrame<'_, 'a> {
        let rays = cam.rays();
        let (forward, right, up) = rays.basis();
        let (d0, dx, dy) = rays.linear();
        let (tiw, tih) = (2.0 / f64::from(cam.width), 2.0 / f64::from(cam.height));
        let (w, d) = dims(&self.levels[0]);
        let degenerate = w < 2 || d < 2;
        let mode = if self
            .bound
            .entry(cam.eye, glam::Vec3::NEG_Y)
            .is_some_and(|t| t <= 0.0)
        {
            Mode::Inside
        } else if cam.eye.y < self.floor || degenerate {
            Mode::PerRay
        } else {
            Mode::Raster
        };
        RasterFrame {
            r: self,
            cam: *cam,
            d0,
            dx,
            dy,
            forward,
            right_s: right / right.length_squared(),
            up_s: up / up.length_squared(),
            tiw,
            tih,
            mode,
            margin_scale: margin_scale.max(1.0),
            pad: {
                // The slack is an angle of EDGE_SLACK * sqrt(3) * (longest / shortest
                // direction) at most; a pixel is at least min(|dx|, |dy|) / longest wide.
                let (w, h) = (f64::from(cam.width), f64::from(cam.height));
                let longest = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
                    .map(|(x, y)| (d0 + dx * x + dy * y).length())
                    .into_iter()
                    .fold(1.0, f64::max);
                let px = dx.length().min(dy.length()) / longest;
                0.05 + 4.0 * EDGE_SLACK * longest * longest / px
            },
        }
    }

    /// The highest of the four corners of level-`k` cell `(i, j)` (`k` relative to `L`).
    #[inline]
    fn node_max(&self, k: usize, i: u32, j: u32) -> f64 {
        let h = corners(&self.levels[k], i, j);
        f64::from(h[0].max(h[1]).max(h[2].max(h[3])))
    }

    /// Cells of relative level `k` along x and z.
    #[inline]
    fn cells_at(&self, k: usize) -> (u32, u32) {
        let (w, d) = dims(&self.levels[k]);
        (w.max(2) - 1, d.max(2) - 1)
    }
}

/// The lowest level-`L` vertex under every cell of each level (`levels[0]` is level `L`): a
/// min pyramid over the level's cells, built once per level rasterized (a quarter of a float a
/// level-`L` cell).
fn min_levels(levels: &[GridView<'_>]) -> Vec<Vec<f32>> {
    let cells = |v: &GridView<'_>| {
        let (w, d) = dims(v);
        (w.max(2) - 1, d.max(2) - 1)
    };
    let (w0, d0) = dims(&levels[0]);
    if w0 < 2 || d0 < 2 {
        return Vec::new();
    }
    let (cx, cz) = cells(&levels[0]);
    let mut first = Vec::with_capacity((cx * cz) as usize);
    for j in 0..cz {
        for i in 0..cx {
            let h = corners(&levels[0], i, j);
            first.push(h[0].min(h[1]).min(h[2].min(h[3])));
        }
    }
    let mut out = vec![first];
    let mut below = (cx, cz);
    for v in &levels[1..] {
        let (nx, nz) = cells(v);
        let prev = &out[out.len() - 1];
        let mut m = vec![f32::INFINITY; (nx * nz) as usize];
        for j in 0..below.1 {
            for i in 0..below.0 {
                let (pi, pj) = (i / 2, j / 2);
                if pi < nx && pj < nz {
                    let slot = &mut m[(pj * nx + pi) as usize];
                    *slot = slot.min(prev[(j * below.0 + i) as usize]);
                }
            }
        }
        out.push(m);
        below = (nx, nz);
    }
    out
}

/// A level's vertices along x and z.
fn dims(v: &GridView<'_>) -> (u32, u32) {
    match v {
        GridView::U16(v) => (v.width(), v.depth()),
        GridView::F32(v) => (v.width(), v.depth()),
    }
}

/// The four corners of cell `(i, j)`: `[(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)]`.
#[inline(always)]
fn corners(v: &GridView<'_>, i: u32, j: u32) -> [f32; 4] {
    match v {
        GridView::U16(v) => v.cell_corners(i, j),
        GridView::F32(v) => v.cell_corners(i, j),
    }
}

/// How a frame's tiles get their starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    /// The eye is inside the volume: INSIDE everywhere.
    Inside,
    /// The eye is below the floor (or the level is degenerate): the `cpu` source's walk.
    PerRay,
    /// Rasterize.
    Raster,
}

/// One frame of a [`TileRaster`]: the camera's rays as linear functions of the pixel.
pub struct RasterFrame<'r, 'a> {
    r: &'r TileRaster<'a>,
    /// The camera: its eye, and its rays for the per-ray fallback.
    cam: Camera,
    /// Direction (unnormalised) through pixel (0, 0)'s centre, and its steps per pixel.
    d0: DVec3,
    dx: DVec3,
    dy: DVec3,
    forward: DVec3,
    /// `right / |right|^2` and `up / |up|^2`: a point's image coordinates from its depth.
    right_s: DVec3,
    up_s: DVec3,
    tiw: f64,
    tih: f64,
    mode: Mode,
    margin_scale: f32,
    /// How far (pixels) a covered centre may lie outside a triangle's projected bounds: the
    /// edges' slack in pixels, and then some.
    pad: f64,
}

/// The largest stack a walk can need: each pop of a node pushes at most four children, so at
/// most three wait per level, plus the root's cells (one: the pyramid's top level has one
/// cell); 40 levels are more than a u32-sided field has.
const STACK: usize = 3 * 40 + 8;

/// Relative angular slack of an edge test (see the module's documentation).
const EDGE_SLACK: f64 = 4e-6;

impl RasterFrame<'_, '_> {
    #[inline(always)]
    fn dir(&self, px: f64, py: f64) -> DVec3 {
        self.d0 + self.dx * px + self.dy * py
    }

    /// The starts of `tile`'s pixels into `out` (row-major, `tile.w` wide): `t_start`,
    /// [`BYPASS`] or [`INSIDE`], as [`crate::fill_cpu`] gives them.
    pub fn fill(&self, tile: Tile, out: &mut [f32], st: &mut RasterStats) {
        let n = (tile.w * tile.h) as usize;
        let out = &mut out[..n];
        match self.mode {
            Mode::Inside => out.fill(INSIDE),
            Mode::PerRay => fill_cpu_tile(out, tile, &self.cam, &self.r.bound, self.margin_scale),
            Mode::Raster => self.fill_raster(tile, out, st),
        }
    }

    /// Every tile of a `width x height` frame into `dist` (tiles of `size`): the whole frame
    /// from this source, for tests, benchmarks and the frame-wide path.
    pub fn fill_buffer(&self, dist: &mut crate::DistanceBuffer, size: u32) -> RasterStats {
        let mut st = RasterStats::default();
        let mut local = Vec::new();
        for tile in crate::frame_tiles(dist.width, dist.height, size, false) {
            local.resize((tile.w * tile.h) as usize, 0.0);
            self.fill(tile, &mut local, &mut st);
            for y in 0..tile.h {
                let row = ((tile.y0 + y) * dist.width + tile.x0) as usize;
                let src = (y * tile.w) as usize;
                dist.t[row..row + tile.w as usize]
                    .copy_from_slice(&local[src..src + tile.w as usize]);
            }
        }
        st
    }

    fn fill_raster(&self, tile: Tile, out: &mut [f32], st: &mut RasterStats) {
        // Raw entries along the unnormalised directions; +inf where nothing covers yet.
        out.fill(f32::INFINITY);
        let r = self.r;
        let (x0, y0) = (f64::from(tile.x0), f64::from(tile.y0));
        let (x1, y1) = (x0 + f64::from(tile.w - 1), y0 + f64::from(tile.h - 1));
        // The tile's frustum: four planes through the eye, half a pixel outside the centres.
        let corner = [
            self.dir(x0 - 0.5, y0 - 0.5),
            self.dir(x1 + 0.5, y0 - 0.5),
            self.dir(x1 + 0.5, y1 + 0.5),
            self.dir(x0 - 0.5, y1 + 0.5),
        ];
        let centre = self.dir(0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let planes: [DVec3; 4] = std::array::from_fn(|k| {
            let n = corner[k].cross(corner[(k + 1) % 4]);
            if n.dot(centre) < 0.0 { -n } else { n }
        });
        // The longest direction in the tile (|d|^2 is convex: at a corner).
        let d_max = [
            self.dir(x0, y0),
            self.dir(x1, y0),
            self.dir(x0, y1),
            self.dir(x1, y1),
        ]
        .iter()
        .map(|d| d.length())
        .fold(0.0, f64::max);
        let mut t = Tiled {
            out,
            tile,
            uncovered: (tile.w * tile.h) as usize,
            far: f64::INFINITY,
            dirty: false,
            d_max,
        };
        let top = r.levels.len() - 1;
        // Nodes to visit: relative level, cell, and which frustum planes their parent was not
        // wholly inside (a box inside a plane has its children inside it).
        let mut stack = [(0u8, 0u8, 0u32, 0u32); STACK];
        let mut sp = 0;
        let (tcx, tcz) = r.cells_at(top);
        for j in 0..tcz {
            for i in 0..tcx {
                stack[sp] = (top as u8, 0b1111, i, j);
                sp += 1;
            }
        }
        while sp > 0 {
            sp -= 1;
            let (k, mut mask, i, j) = stack[sp];
            let k = usize::from(k);
            st.nodes += 1;
            let size = r.cell * f64::from(1u32 << (r.level + k));
            // The box: from the lowest vertex under it (down to the floor where it holds
            // skirts) to the highest.
            let (ncx, _) = r.cells_at(k);
            let border =
                i == 0 || j == 0 || ((i + 1) << k) >= r.cells[0] || ((j + 1) << k) >= r.cells[1];
            let bottom = if border {
                r.floor
            } else {
                f64::from(r.mins[k][(j * ncx + i) as usize])
            };
            let lo = DVec3::new(f64::from(i) * size, bottom, f64::from(j) * size);
            let hi = DVec3::new(
                (lo.x + size).min(r.extent[0]),
                r.node_max(k, i, j),
                (lo.z + size).min(r.extent[1]),
            );
            let (lo, hi) = (lo - self.cam.eye, hi - self.cam.eye);
            // Outside a frustum plane: its farthest corner along the normal is behind it;
            // inside it: its nearest corner is in front.
            let mut outside = false;
            for (b, n) in planes.iter().enumerate() {
                if mask & (1 << b) == 0 {
                    continue;
                }
                let (far, near) = (
                    DVec3::new(
                        if n.x > 0.0 { hi.x } else { lo.x },
                        if n.y > 0.0 { hi.y } else { lo.y },
                        if n.z > 0.0 { hi.z } else { lo.z },
                    ),
                    DVec3::new(
                        if n.x > 0.0 { lo.x } else { hi.x },
                        if n.y > 0.0 { lo.y } else { hi.y },
                        if n.z > 0.0 { lo.z } else { hi.z },
                    ),
                );
                if n.dot(far) < 0.0 {
                    outside = true;
                    break;
                }
                if n.dot(near) >= 0.0 {
                    mask &= !(1 << b);
                }
            }
            if outside {
                continue;
            }
            // Occluded: every pixel starts nearer than the box's nearest point.
            if t.uncovered == 0 {
                let near = DVec3::ZERO.clamp(lo, hi).length();
                if near >= t.farthest() {
                    continue;
                }
            }
            if k == 0 {
                self.leaf(i, j, &mut t, st);
                continue;
            }
            // Children front to back: the quadrant holding the eye's side first.
            let (cx, cz) = r.cells_at(k - 1);
            // 1 where the eye is past the node's middle (`lo` is relative to the eye).
            let (ax, az) = (
                u32::from(-lo.x >= 0.5 * size),
                u32::from(-lo.z >= 0.5 * size),
            );
            let order = [(ax, az), (1 - ax, az), (ax, 1 - az), (1 - ax, 1 - az)];
            for &(a, b) in order.iter().rev() {
                let (ci, cj) = (2 * i + a, 2 * j + b);
                if ci < cx && cj < cz {
                    stack[sp] = ((k - 1) as u8, mask, ci, cj);
                    sp += 1;
                }
            }
        }
        // Raw entries (along the unnormalised directions) to starts.
        let (scale, cell) = (self.margin_scale, r.cell as f32);
        for y in 0..tile.h {
            for x in 0..tile.w {
                let p = (y * tile.w + x) as usize;
                let raw = t.out[p];
                let entry = (raw != f32::INFINITY).then(|| {
                    let d = self.dir(f64::from(tile.x0 + x), f64::from(tile.y0 + y));
                    // An entry of 0 (a widened pixel whose plane met the eye) stays 0, not
                    // INSIDE: the same start.
                    ((f64::from(raw) * d.length()) as f32).max(f32::MIN_POSITIVE)
                });
                t.out[p] = start_of_entry(entry, cell, scale);
            }
        }
    }

    /// Rasterizes level-`L` cell `(i, j)`: its two triangles and its border skirts.
    fn leaf(&self, i: u32, j: u32, t: &mut Tiled<'_>, st: &mut RasterStats) {
        let r = self.r;
        let h = corners(&r.levels[0], i, j);
        let s = r.cell * f64::from(1u32 << r.level);
        let (xa, za) = (
            f64::from(i) * s - self.cam.eye.x,
            f64::from(j) * s - self.cam.eye.z,
        );
        let v = |di: u32, dj: u32, h: f32| {
            DVec3::new(
                xa + f64::from(di) * s,
                f64::from(h) - self.cam.eye.y,
                za + f64::from(dj) * s,
            )
        };
        let (p00, p10, p01, p11) = (v(0, 0, h[0]), v(1, 0, h[1]), v(0, 1, h[2]), v(1, 1, h[3]));
        let q = [p00, p10, p01, p11].map(|p| self.project(p));
        // Upward normals: (00, 11, 10) and (00, 01, 11).
        self.triangle(p00, p11, p10, bounds(q[0], q[3], q[1]), t, st);
        self.triangle(p00, p01, p11, bounds(q[0], q[2], q[3]), t, st);
        let fl = r.floor - self.cam.eye.y;
        let down = |p: DVec3| DVec3::new(p.x, fl, p.z);
        // Skirts, outward: west (-x), east (+x), north (-z), south (+z).
        let mut skirt = |a: DVec3, b: DVec3, out: DVec3| {
            let (c, d) = (down(b), down(a));
            let n = (b - a).cross(c - a);
            let q = [a, b, c, d].map(|p| self.project(p));
            if n.dot(out) >= 0.0 {
                self.triangle(a, b, c, bounds(q[0], q[1], q[2]), t, st);
                self.triangle(a, c, d, bounds(q[0], q[2], q[3]), t, st);
            } else {
                self.triangle(a, c, b, bounds(q[0], q[2], q[1]), t, st);
                self.triangle(a, d, c, bounds(q[0], q[3], q[2]), t, st);
            }
        };
        if i == 0 {
            skirt(p00, p01, DVec3::NEG_X);
        }
        if i + 1 == r.cells[0] {
            skirt(p10, p11, DVec3::X);
        }
        if j == 0 {
            skirt(p00, p10, DVec3::NEG_Z);
        }
        if j + 1 == r.cells[1] {
            skirt(p01, p11, DVec3::Z);
        }
    }

    /// A point's image coordinates (pixel centres at integers), or `None` when it is not in
    /// front of the eye by a safe depth.
    #[inline(always)]
    fn project(&self, p: DVec3) -> Option<(f64, f64)> {
        let depth = p.dot(self.forward);
        (depth > 1e-9 * (p.x.abs() + p.y.abs() + p.z.abs())).then(|| {
            let inv = 1.0 / depth;
            (
                (p.dot(self.right_s) * inv + 1.0) / self.tiw - 0.5,
                (1.0 - p.dot(self.up_s) * inv) / self.tih - 0.5,
            )
        })
    }

    /// Rasterizes triangle `a, b, c` (relative to the eye, counter-clockwise seen from its
    /// outer side) into `t`, keeping each pixel's nearest entry; `bounds` are its vertices'
    /// image bounds ([`bounds`]: `None` when one is not in front: the whole tile).
    #[inline]
    fn triangle(
        &self,
        a: DVec3,
        b: DVec3,
        c: DVec3,
        bounds: Option<[f64; 4]>,
        t: &mut Tiled<'_>,
        st: &mut RasterStats,
    ) {
        let tile = t.tile;
        let (mut xl, mut xh, mut yl, mut yh) = (
            f64::from(tile.x0),
            f64::from(tile.x0 + tile.w - 1),
            f64::from(tile.y0),
            f64::from(tile.y0 + tile.h - 1),
        );
        if let Some([bx0, bx1, by0, by1]) = bounds {
            // The pixel centres within the projection's bounds, widened by more than the
            // edges' slack.
            let pad = self.pad;
            xl = xl.max((bx0 - pad).ceil());
            xh = xh.min((bx1 + pad).floor());
            yl = yl.max((by0 - pad).ceil());
            yh = yh.min((by1 + pad).floor());
            if xl > xh || yl > yh {
                return;
            }
        }
        let (n0, n1, n2) = (b.cross(c), c.cross(a), a.cross(b));
        let vol = a.dot(n0);
        // Front faces only (the eye on the outer side): V < 0. An edge-on face covers no
        // ray's interior; the faces it shares edges with, widened, cover its line.
        if vol >= 0.0
            || vol * vol <= 1e-24 * a.length_squared() * b.length_squared() * c.length_squared()
        {
            return;
        }
        st.triangles += 1;
        // Edge functions at (xl, yl) and their steps; covered where all are <= slack (the
        // 1-norm bounds the edge's normal's length).
        let d = self.dir(xl, yl);
        let e = |n: DVec3| {
            let slack = EDGE_SLACK * (n.x.abs() + n.y.abs() + n.z.abs()) * t.d_max;
            (n.dot(d) - slack, n.dot(self.dx), n.dot(self.dy))
        };
        let (e0, e1, e2) = (e(n0), e(n1), e(n2));
        // The plane's denominator: the sum of the three without slack.
        let ns = n0 + n1 + n2;
        let sum = (ns.dot(d), ns.dot(self.dx), ns.dot(self.dy));
        let (xs, ys) = ((xl as u32) - tile.x0, (yl as u32) - tile.y0);
        let (nx, ny) = ((xh - xl) as u32 + 1, (yh - yl) as u32 + 1);
        for y in 0..ny {
            let fy = f64::from(y);
            let (mut f0, mut f1, mut f2) = (e0.0 + e0.2 * fy, e1.0 + e1.2 * fy, e2.0 + e2.2 * fy);
            let mut den = sum.0 + sum.2 * fy;
            let row = ((ys + y) * tile.w + xs) as usize;
            for x in 0..nx as usize {
                if f0 <= 0.0 && f1 <= 0.0 && f2 <= 0.0 {
                    // V < 0 and den < 0 inside; a widened pixel past an edge may have den
                    // near 0: start it at the eye.
                    let tu = if den < 0.0 { (vol / den) as f32 } else { 0.0 };
                    let slot = &mut t.out[row + x];
                    if tu < *slot {
                        if *slot == f32::INFINITY {
                            t.uncovered -= 1;
                        }
                        *slot = tu;
                        t.dirty = true;
                    }
                }
                f0 += e0.1;
                f1 += e1.1;
                f2 += e2.1;
                den += sum.1;
            }
        }
    }
}

/// The image bounds `[x_min, x_max, y_min, y_max]` of three projected vertices (`None` when
/// one is not in front of the eye).
#[inline(always)]
fn bounds(a: Option<(f64, f64)>, b: Option<(f64, f64)>, c: Option<(f64, f64)>) -> Option<[f64; 4]> {
    let (a, b, c) = (a?, b?, c?);
    Some([
        a.0.min(b.0).min(c.0),
        a.0.max(b.0).max(c.0),
        a.1.min(b.1).min(c.1),
        a.1.max(b.1).max(c.1),
    ])
}

/// A tile's raw entries while its nodes are walked.
struct Tiled<'o> {
    out: &'o mut [f32],
    tile: Tile,
    /// Pixels no face has covered yet.
    uncovered: usize,
    /// The farthest entry (world units, an upper bound), valid unless `dirty`.
    far: f64,
    dirty: bool,
    /// The longest unnormalised direction of the tile's pixels.
    d_max: f64,
}

impl Tiled<'_> {
    /// An upper bound of every pixel's entry in world units.
    fn farthest(&mut self) -> f64 {
        if self.dirty {
            let m = self.out.iter().fold(0.0f32, |m, &v| m.max(v));
            // Rounded to f32 to nearest: one part in 2^23 more covers it.
            self.far = f64::from(m) * (1.0 + 1.0 / 8_388_608.0) * self.d_max;
            self.dirty = false;
        }
        self.far
    }
}
