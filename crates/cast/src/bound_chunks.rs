//! View-dependent chunks (issue 15, item 2): the field cut into square chunks of `2^s`
//! level-0 cells, each drawing, per frame, the window of one pyramid level over its footprint
//! — fine near the eye, coarse far away — and none outside the view frustum.
//!
//! **The volume.** Each drawn chunk contributes its *column*: the region under its level's
//! triangles over the chunk's footprint, down to a floor below the field's lowest point. The
//! frame's volume is the union of the columns. It holds every point under the full-resolution
//! surface that a ray of the frame can reach: such a point lies over some chunk's footprint,
//! and every pyramid level is on or above the surface everywhere (`hc_prep::pyramid`), so it
//! lies in that chunk's column whatever level the chunk draws; a culled chunk's column box
//! (footprint times floor to its highest vertex) lies outside the frustum, so no pixel's ray
//! reaches any point under its part of the surface. So the ray's first entry into the union
//! is at or before its hit, with chunks of any levels side by side: no stitching is needed,
//! and the GPU module closes each column by walls where its neighbour differs
//! (`hc_gpu::ChunkMesh`).
//!
//! **The rule.** A chunk draws the coarsest level `L` whose cells (`2^L * cell` wide) project to
//! at most the frame's threshold `tau` pixels at the chunk's nearest point: `2^L <= tau * d /
//! (cell * f)`, `f` the focal length in pixels, clamped to the levels the chunks keep. The
//! threshold is the knob (`--bound chunks --level K`: `tau = 2^((K - 2) / 2)` pixels, so each
//! step about doubles or halves the triangles).
//!
//! **Finding the entry (the `cpu` source).** The ray's footprint walks the chunk grid in order
//! of `t` (a DDA over chunks); in each drawn chunk the level's max-mipmap walk
//! ([`BoundLevel::entry_in`]) runs inside the chunk's column box; the first chunk with an
//! entry has the union's entry, since chunks are met in order. [`BoundChunks::entry_brute`],
//! every drawn chunk's column cell by cell, is the exact twin a test holds it to.

use glam::DVec3;
use hc_field::{Grid, MaxPyramid};

use crate::camera::Camera;
use crate::distance::{BoundLevel, Bounding, Column};
use crate::traverse::{Dda, GridRay, clip_box, y_slack};

/// Threshold steps `--bound chunks --level K` takes (`1..=CHUNK_STEPS`).
pub const CHUNK_STEPS: usize = 16;

/// The projected size, in pixels, that step `step` lets a chunk's level cells reach:
/// `2^((step - 2) / 2)` (step 2: one pixel; step 16: 128).
pub fn chunk_threshold(step: usize) -> f64 {
    ((step as f64 - 2.0) * 0.5).exp2()
}

/// The finest level the chunks draw is the finest whose vertices number at most this (the
/// GPU module keeps every chunk level resident: 12 bytes a vertex, 96 MiB at most).
const VERTEX_BUDGET: u64 = 1 << 23;

/// About how many chunks along the field's longer side.
const CHUNKS_PER_SIDE: u64 = 32;

/// How a pyramid's field is cut into chunks: arithmetic on the levels' sizes, nothing read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChunkLayout {
    /// The finest and coarsest levels chunks draw.
    pub levels: (usize, usize),
    /// A chunk is `2^shift` level-0 cells a side.
    pub shift: u32,
    /// Chunks along x and z.
    pub chunks: (u32, u32),
}

/// The chunk layout of a field and the levels it may draw.
pub struct ChunkGrid<'a> {
    /// Levels `lmin..=lmax`, by `L - lmin`.
    levels: Vec<BoundLevel<'a>>,
    lmin: usize,
    /// A chunk is `2^shift` level-0 cells a side.
    shift: u32,
    nx: u32,
    nz: u32,
    /// `tops[L - lmin][chunk]`: the highest vertex of level `L`'s window over the chunk.
    tops: Vec<Vec<f32>>,
    cell: f32,
    floor: f32,
    slack: f32,
    top: f32,
}

impl<'a> ChunkGrid<'a> {
    /// The chunks of the field whose max pyramid is `pyramid` (cell size `cell`, lowest height
    /// `h_min`); `None` for a pyramid without levels.
    pub fn new(pyramid: &'a MaxPyramid, cell: f32, h_min: f32) -> Option<Self> {
        Self::with_shift(pyramid, cell, h_min, None)
    }

    /// [`ChunkGrid::new`] with chunks of `2^shift` level-0 cells a side (at least two of the
    /// finest chunk level's cells) instead of about 32 chunks along the longer side.
    pub fn with_shift(
        pyramid: &'a MaxPyramid,
        cell: f32,
        h_min: f32,
        shift: Option<u32>,
    ) -> Option<Self> {
        let ChunkLayout {
            levels: (lmin, lmax),
            shift,
            chunks: (nx, nz),
        } = ChunkGrid::layout(pyramid, shift)?;
        let levels: Vec<BoundLevel<'a>> = (lmin..=lmax)
            .map(|l| BoundLevel::new(pyramid, l, cell, h_min))
            .collect::<Option<_>>()?;
        let top = levels.iter().map(BoundLevel::top).fold(h_min, f32::max);
        let slack = y_slack(h_min, top);
        let mut grid = ChunkGrid {
            levels,
            lmin,
            shift,
            nx,
            nz,
            tops: Vec::new(),
            cell,
            floor: h_min - 2.0 * slack,
            slack,
            top,
        };
        grid.tops = (lmin..=lmax)
            .map(|l| {
                (0..nx * nz)
                    .map(|k| {
                        let [i0, j0, i1, j1] = grid.window(k, l);
                        let g = grid.level_grid(l);
                        let mut m = f32::NEG_INFINITY;
                        for j in j0..=j1.min(g.depth() - 1) {
                            for i in i0..=i1.min(g.width() - 1) {
                                m = m.max(g.get(i, j));
                            }
                        }
                        m
                    })
                    .collect()
            })
            .collect();
        Some(grid)
    }

    /// The layout [`ChunkGrid::with_shift`] uses for `pyramid` (`None`: no levels): the
    /// finest chunk level is the finest with at most 2^23 vertices, chunks of `2^shift` cells
    /// (at least two of that level's cells) or about 32 along the longer side (at least
    /// four).
    pub fn layout(pyramid: &MaxPyramid, shift: Option<u32>) -> Option<ChunkLayout> {
        let len = pyramid.len();
        let lmin = (1..=len)
            .find(|&l| {
                pyramid
                    .level(l)
                    .is_some_and(|g| u64::from(g.width()) * u64::from(g.depth()) <= VERTEX_BUDGET)
            })
            .or((len >= 1).then_some(len))?;
        let g = pyramid.level(lmin)?;
        // Level-0 cells the finest chunk level reaches (at least the field's).
        let cells_x = u64::from(g.width().max(2) - 1) << lmin;
        let cells_z = u64::from(g.depth().max(2) - 1) << lmin;
        let per_chunk = cells_x.max(cells_z).div_ceil(CHUNKS_PER_SIDE).max(1);
        let shift = match shift {
            Some(s) => s.max(lmin as u32 + 1),
            None => (per_chunk.next_power_of_two().trailing_zeros()).max(lmin as u32 + 2),
        };
        Some(ChunkLayout {
            levels: (lmin, (shift as usize).min(len)),
            shift,
            chunks: (
                cells_x.div_ceil(1 << shift) as u32,
                cells_z.div_ceil(1 << shift) as u32,
            ),
        })
    }

    /// The finest and coarsest levels chunks draw.
    pub fn levels(&self) -> (usize, usize) {
        (self.lmin, self.lmin + self.levels.len() - 1)
    }

    /// Chunks along x and z (chunk `k` is `(k % nx, k / nx)`).
    pub fn chunks(&self) -> (u32, u32) {
        (self.nx, self.nz)
    }

    /// A chunk's side in level-0 cells is `2^shift`.
    pub fn shift(&self) -> u32 {
        self.shift
    }

    /// The grid of level `level` (`lmin..=lmax`).
    pub fn level_grid(&self, level: usize) -> &'a Grid {
        self.levels[level - self.lmin].grid()
    }

    /// The floor under every column (below the field's lowest point by the `cpu` source's
    /// slack), world y.
    pub fn floor(&self) -> f32 {
        self.floor
    }

    /// The field's cell size.
    pub fn cell(&self) -> f32 {
        self.cell
    }

    /// Chunk `k`'s window of level `level`: vertices `i0..=i1` along x and `j0..=j1` along z of
    /// the level's grid (`[i0, j0, i1, j1]`; the last chunks' windows end at the level's last
    /// vertex, which reaches at least the field's edge).
    pub fn window(&self, k: u32, level: usize) -> [u32; 4] {
        let g = self.level_grid(level);
        let m = 1u32 << (self.shift - level as u32);
        let (cx, cz) = (k % self.nx, k / self.nx);
        let last = |n: u32| n.max(2) - 1;
        [
            (cx * m).min(last(g.width())),
            (cz * m).min(last(g.depth())),
            ((cx + 1) * m).min(last(g.width())),
            ((cz + 1) * m).min(last(g.depth())),
        ]
    }

    /// The highest vertex of level `level`'s window over chunk `k`.
    pub fn window_top(&self, k: u32, level: usize) -> f32 {
        self.tops[level - self.lmin][k as usize]
    }

    /// Chunk `k`'s column at `level` as a box of that level's grid frame.
    fn column(&self, k: u32, level: usize) -> Column {
        let [i0, j0, i1, j1] = self.window(k, level);
        Column {
            lo: [i0 as f32, self.floor, j0 as f32],
            hi: [i1 as f32, self.window_top(k, level) + self.slack, j1 as f32],
        }
    }

    /// Chunk `k`'s box in world space for culling: its coarsest window's footprint (which
    /// holds every level's), from the floor to the highest vertex of any of its levels.
    fn world_box(&self, k: u32) -> (DVec3, DVec3) {
        let (lmin, lmax) = self.levels();
        let side = f64::from(self.cell) * f64::from(1u32 << self.shift);
        let (cx, cz) = (f64::from(k % self.nx), f64::from(k / self.nx));
        let [_, _, i1, j1] = self.window(k, lmax);
        let reach = f64::from(self.cell) * f64::from(1u32 << lmax);
        let top = (lmin..=lmax)
            .map(|l| self.window_top(k, l))
            .fold(self.floor, f32::max);
        (
            DVec3::new(cx * side, f64::from(self.floor), cz * side),
            DVec3::new(
                f64::from(i1) * reach,
                f64::from(top + self.slack),
                f64::from(j1) * reach,
            ),
        )
    }

    /// The plan for `cam` at threshold step `step` (`1..=CHUNK_STEPS`), into `plan`.
    pub fn plan(&self, cam: &Camera, step: usize, plan: &mut ChunkPlan) {
        // The frustum's four side planes, through the eye and the image's corner rays.
        let (f, right, up) = cam.basis();
        let t = (cam.fov_y * 0.5).tan();
        let (r, u) = (
            right * (t * f64::from(cam.width) / f64::from(cam.height)),
            up * t,
        );
        let corners = [f + r + u, f - r + u, f - r - u, f + r - u];
        let planes: [DVec3; 4] = std::array::from_fn(|k| {
            let n = corners[k].cross(corners[(k + 1) % 4]);
            if n.dot(f) < 0.0 { -n } else { n }
        });
        let tau = chunk_threshold(step);
        let focal = 0.5 * f64::from(cam.height) / (cam.fov_y * 0.5).tan();
        let per_level = f64::from(self.cell) * focal / tau;
        let (lmin, lmax) = self.levels();
        plan.step = step;
        plan.below_floor = cam.eye.y < f64::from(self.floor);
        plan.levels.clear();
        plan.levels.extend((0..self.nx * self.nz).map(|k| {
            let (lo, hi) = self.world_box(k);
            let xs = [lo.x, hi.x];
            let ys = [lo.y, hi.y];
            let zs = [lo.z, hi.z];
            let outside = planes.iter().any(|n| {
                (0..8).all(|c| {
                    let p = DVec3::new(xs[c & 1], ys[(c >> 1) & 1], zs[c >> 2]);
                    n.dot(p - cam.eye) < 0.0
                })
            });
            if outside {
                return 0;
            }
            let d = (cam.eye.clamp(lo, hi) - cam.eye).length();
            // The coarsest L with 2^L <= d / per_level.
            let ratio = d / per_level;
            let l = if ratio >= 1.0 {
                (ratio.log2().floor() as usize).clamp(lmin, lmax)
            } else {
                lmin
            };
            l as u8
        }));
    }
}

/// One frame's choice: each chunk's level (0: culled), and whether the eye is below the floor
/// (the GPU module then closes the columns underneath too).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ChunkPlan {
    /// The threshold step it was made for.
    pub step: usize,
    /// By chunk (`k = cz * nx + cx`): the level drawn, 0 where culled.
    pub levels: Vec<u8>,
    /// The eye is below the floor.
    pub below_floor: bool,
}

/// The chunks with a frame's plan: the `cpu` source's view-dependent volume.
pub struct BoundChunks<'a> {
    grid: ChunkGrid<'a>,
    plan: ChunkPlan,
}

impl<'a> BoundChunks<'a> {
    /// `grid` with no plan yet (every chunk culled until [`BoundChunks::replan`]).
    pub fn new(grid: ChunkGrid<'a>) -> Self {
        BoundChunks {
            grid,
            plan: ChunkPlan::default(),
        }
    }

    /// Plans the chunks for `cam` at threshold step `step`.
    pub fn replan(&mut self, cam: &Camera, step: usize) {
        let mut plan = std::mem::take(&mut self.plan);
        self.grid.plan(cam, step, &mut plan);
        self.plan = plan;
    }

    /// Takes `plan` (one level or 0 by chunk, as [`ChunkGrid::plan`] makes them) as the
    /// current plan: for tests and measurements that choose the levels themselves.
    pub fn set_plan(&mut self, plan: ChunkPlan) {
        self.plan = plan;
    }

    /// The layout.
    pub fn grid(&self) -> &ChunkGrid<'a> {
        &self.grid
    }

    /// The current plan.
    pub fn plan(&self) -> &ChunkPlan {
        &self.plan
    }

    /// The plan's drawn chunks: `(chunk, level)`.
    pub fn drawn(&self) -> impl Iterator<Item = (u32, usize)> + '_ {
        self.plan
            .levels
            .iter()
            .enumerate()
            .filter(|(_, l)| **l > 0)
            .map(|(k, &l)| (k as u32, usize::from(l)))
    }

    /// The level-0 triangles' count the plan draws on the chunks' tops (walls and floors not
    /// counted).
    pub fn top_triangles(&self) -> usize {
        self.drawn()
            .map(|(k, l)| {
                let [i0, j0, i1, j1] = self.grid.window(k, l);
                2 * (i1 - i0) as usize * (j1 - j0) as usize
            })
            .sum()
    }

    /// [`Bounding::entry`] by every drawn chunk's column, cell by cell: the exact twin.
    pub fn entry_brute(&self, o: DVec3, d: glam::Vec3) -> Option<f32> {
        let eye = GridRay::eye(o, self.grid.cell);
        self.drawn()
            .filter_map(|(k, l)| {
                let column = self.grid.column(k, l);
                self.grid.levels[l - self.grid.lmin].entry_in_dda(&eye, d, Some(&column))
            })
            .reduce(f32::min)
    }
}

impl Bounding for BoundChunks<'_> {
    fn entry_from(&self, eye: &GridRay<f32>, d: glam::Vec3) -> Option<f32> {
        let grid = &self.grid;
        let side = grid.cell * (1u32 << grid.shift) as f32;
        let g = eye.coarser(1 << grid.shift).toward(d, side);
        let lo = [0.0, grid.floor, 0.0];
        let hi = [grid.nx as f32, grid.top + grid.slack, grid.nz as f32];
        let (t0, t1) = clip_box(&g, lo, hi, 0.0)?;
        for (cx, cz, _, _) in Dda::new(&g, t0, t1, grid.nx, grid.nz) {
            let k = cz * grid.nx + cx;
            let l = usize::from(self.plan.levels.get(k as usize).copied().unwrap_or(0));
            if l == 0 {
                continue;
            }
            let column = grid.column(k, l);
            if let Some(t) = grid.levels[l - grid.lmin].entry_in(eye, d, Some(&column)) {
                return Some(t);
            }
        }
        None
    }

    fn cell(&self) -> f32 {
        self.grid.cell
    }
}
