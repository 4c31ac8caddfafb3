//! Distance buffers and the `cpu` distance source.
//!
//! A distance buffer holds, per pixel, where the primary ray may safely start: `t_start <=
//! t_hit` always (the design's contract), or [`BYPASS`] when the ray misses the bounding
//! volume (sky), or [`INSIDE`] when the eye is inside it (start at 0).
//!
//! The `cpu` source computes the exact first entry of each pixel's ray into the bounding
//! volume of pyramid level `L`: the region under the level's two-triangle surface, over its
//! footprint, closed by vertical skirts at the borders. Every level bounds the full-resolution
//! surface from above (see `hc_prep::pyramid`), so the ray meets the volume at or before it
//! meets the surface. A conservative TIN ([`crate::BoundTin`]) is the other volume it casts
//! against ([`Bounding`]). It is the CPU twin of the GPU module's depth pass and the fallback when
//! there is no Vulkan device.

use hc_field::{Grid, GridView, MaxPyramid, Sample, TypedView, cell_max};

use crate::camera::Camera;
use crate::surface::hit_triangles;
use crate::traverse::{Dda, GridRay, NodeWalk, clip_box, y_slack};

/// The ray misses the bounding volume: nothing to cast, sky.
pub const BYPASS: f32 = f32::INFINITY;
/// The eye is inside the bounding volume: start at `t = 0`.
pub const INSIDE: f32 = -1.0;

/// Safety margin subtracted from a computed entry distance: the entry is computed in f32 in
/// the level's grid frame, where coordinates and `t` carry a relative error of a few units of
/// 2^-24 each; 1e-5 of the distance plus a hundredth of a cell covers that with room to spare
/// (a start a little early costs a few cell steps, a start late would lose the pixel).
pub fn margin(t: f32, cell: f32) -> f32 {
    1e-5 * t + 0.01 * cell
}

/// One f32 per pixel, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct DistanceBuffer {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `t_start`, [`BYPASS`] or [`INSIDE`], row-major.
    pub t: Vec<f32>,
    /// Where each pixel's ray may first meet a scene's objects: the start at their proxies,
    /// [`BYPASS`] (no proxy on the ray: the objects' BVH is not searched) or [`INSIDE`],
    /// row-major; empty when no proxies were folded in (the search then starts at the eye).
    /// Kept apart from `t`, so the terrain's walk starts at its own bound and pixels that see
    /// no proxy skip the BVH (`crate::objects::fold_proxies`).
    pub objects: Vec<f32>,
    /// `Some(L)`: the terrain's starts are not in `t` — each tile's casting job rasterizes
    /// pyramid level `L` into the tile's own buffer first (the `tiles` source,
    /// [`crate::TileRaster`]); `t` is then stale and not to be read.
    pub in_tiles: Option<usize>,
}

impl DistanceBuffer {
    /// A buffer of BYPASS for `width x height` pixels.
    pub fn new(width: u32, height: u32) -> Self {
        DistanceBuffer {
            width,
            height,
            t: vec![BYPASS; width as usize * height as usize],
            objects: Vec::new(),
            in_tiles: None,
        }
    }
    /// The value for pixel `(px, py)`.
    #[inline(always)]
    pub fn get(&self, px: u32, py: u32) -> f32 {
        self.t[py as usize * self.width as usize + px as usize]
    }
}

/// A bounding volume the `cpu` source casts against: a pyramid level ([`BoundLevel`]) or a
/// conservative TIN ([`crate::BoundTin`]).
pub trait Bounding: Sync {
    /// Entry distance of one ray into the volume, before the margin: from `eye`, an origin
    /// placed at the field's cell ([`GridRay::eye`]; once a frame, the rays share it), along
    /// the world unit direction `d`; `<= 0` when the origin is inside it, `None` when the ray
    /// misses it.
    fn entry_from(&self, eye: &GridRay<f32>, d: glam::Vec3) -> Option<f32>;
    /// The field's cell size (the margin's scale).
    fn cell(&self) -> f32;
    /// [`Bounding::entry_from`] of a world origin (exact).
    fn entry(&self, o: glam::DVec3, d: glam::Vec3) -> Option<f32> {
        self.entry_from(&GridRay::eye(o, self.cell()), d)
    }
}

impl Bounding for BoundLevel<'_> {
    fn entry_from(&self, eye: &GridRay<f32>, d: glam::Vec3) -> Option<f32> {
        self.entry_in(eye, d, None)
    }
    fn cell(&self) -> f32 {
        self.cell
    }
}

/// A box in a level's grid frame (x and z in that level's cells, y in world units) that
/// [`BoundLevel::entry_in`] confines the volume to: a chunk's column.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Column {
    /// Lowest corner `[x, y, z]`.
    pub lo: [f32; 3],
    /// Highest corner.
    pub hi: [f32; 3],
}

/// The level-`L` bounding surface of a field, for the `cpu` source.
///
/// The entry is found by a max-mipmap walk whose hierarchy is the pyramid itself: the node of
/// relative level `m` over level-`L` cell `(c, r)` is cell `(c >> m, r >> m)` of pyramid level
/// `L + m`, and the largest of that cell's four corners bounds every level-`L` vertex inside it
/// (each level-`L+1` vertex is the max of the 3x3 level-`L` vertices around it, and the 3x3
/// windows of a cell's two end vertices cover the three level-`L` vertices along that side;
/// by induction for larger `m`). So a node the ray passes above cannot hold the level's
/// triangles, and no extra storage is needed. [`BoundLevel::entry_dda`] is the slow exact twin
/// (every level-`L` cell along the ray), and a test keeps the two equal.
pub struct BoundLevel<'a> {
    grid: &'a Grid,
    above: Above<'a>,
    /// Cells of the full-resolution field per cell of this level (`2^L`).
    spacing: u32,
    cell: f32,
    h_min: f32,
    top: f32,
}

/// Levels `L+1..` as typed views of the level's own sample type (`Mixed`: they differ, and
/// the walk falls back to the cell-by-cell DDA).
enum Above<'a> {
    U16(Vec<TypedView<'a, u16>>),
    F32(Vec<TypedView<'a, f32>>),
    Mixed,
}

impl<'a> BoundLevel<'a> {
    /// Level `level >= 1` of `pyramid` for a field with cell size `cell` and lowest height
    /// `h_min`; `None` when the pyramid has no such level.
    pub fn new(pyramid: &'a MaxPyramid, level: usize, cell: f32, h_min: f32) -> Option<Self> {
        let grid = pyramid.level(level)?;
        let (_, top) = grid.min_max();
        let coarser = || (level + 1..=pyramid.len()).filter_map(|k| pyramid.level(k));
        let above = match grid.view() {
            GridView::U16(_) => coarser()
                .map(Grid::typed::<u16>)
                .collect::<Option<Vec<_>>>()
                .map_or(Above::Mixed, Above::U16),
            GridView::F32(_) => coarser()
                .map(Grid::typed::<f32>)
                .collect::<Option<Vec<_>>>()
                .map_or(Above::Mixed, Above::F32),
        };
        Some(BoundLevel {
            grid,
            above,
            spacing: 1 << level,
            cell,
            h_min,
            top,
        })
    }

    /// [`Bounding::entry`] by visiting every level-`L` cell along the ray: the exact twin.
    pub fn entry_dda(&self, o: glam::DVec3, d: glam::Vec3) -> Option<f32> {
        self.entry_in_dda(&GridRay::eye(o, self.cell), d, None)
    }

    /// The entry into the part of the volume inside `column` (the whole volume for `None`):
    /// a chunk's column of [`crate::BoundChunks`]. `eye` as [`Bounding::entry_from`] takes it.
    pub fn entry_in(
        &self,
        eye: &GridRay<f32>,
        d: glam::Vec3,
        column: Option<&Column>,
    ) -> Option<f32> {
        match (self.grid.view(), &self.above) {
            (GridView::U16(v), Above::U16(a)) => self.entry_walk(&v, a, eye, d, column),
            (GridView::F32(v), Above::F32(a)) => self.entry_walk(&v, a, eye, d, column),
            _ => self.entry_in_dda(eye, d, column),
        }
    }

    /// [`BoundLevel::entry_in`] cell by cell: its exact twin.
    pub fn entry_in_dda(
        &self,
        eye: &GridRay<f32>,
        d: glam::Vec3,
        column: Option<&Column>,
    ) -> Option<f32> {
        match self.grid.view() {
            GridView::U16(v) => self.entry_typed(&v, eye, d, column),
            GridView::F32(v) => self.entry_typed(&v, eye, d, column),
        }
    }

    /// The level's grid: vertex `(i, j)` at world `(i, j) * 2^L * cell`.
    pub fn grid(&self) -> &'a Grid {
        self.grid
    }

    /// The level's highest vertex.
    pub fn top(&self) -> f32 {
        self.top
    }

    /// The ray in this level's grid frame and its span inside the volume's box; `Err` holds
    /// the answer when there is no walk to do.
    #[allow(clippy::type_complexity)]
    fn clip<S: Sample>(
        &self,
        v: &TypedView<'_, S>,
        eye: &GridRay<f32>,
        d: glam::Vec3,
        column: Option<&Column>,
    ) -> Result<(GridRay<f32>, f32, f32), Option<f32>> {
        let (w, dd) = (v.width(), v.depth());
        let g = eye
            .coarser(self.spacing)
            .toward(d, self.cell * self.spacing as f32);
        // The volume: the level's footprint, from below the field's lowest point up to the
        // level's highest vertex; or the column asked for.
        let (lo, hi) = match column {
            Some(c) => (c.lo, c.hi),
            None => {
                let top = self.top;
                let slack = y_slack(self.h_min, top);
                (
                    [0.0, self.h_min - 2.0 * slack, 0.0],
                    [(w.max(2) - 1) as f32, top + slack, (dd.max(2) - 1) as f32],
                )
            }
        };
        let (t0, t1) = clip_box(&g, lo, hi, 0.0).ok_or(None)?;
        if w < 2 || dd < 2 {
            return Err(Some(t0)); // a degenerate level: its box is the volume
        }
        Ok((g, t0, t1))
    }

    fn entry_typed<S: Sample>(
        &self,
        v: &TypedView<'_, S>,
        eye: &GridRay<f32>,
        d: glam::Vec3,
        column: Option<&Column>,
    ) -> Option<f32> {
        let (g, t0, t1) = match self.clip(v, eye, d, column) {
            Ok(x) => x,
            Err(answer) => return answer,
        };
        for (c, r, ta, tb) in Dda::new(&g, t0, t1, v.width() - 1, v.depth() - 1) {
            if let Some(s) = hit_triangles(v.cell_corners(c, r), &g.in_cell(c, r, ta, tb)) {
                return Some(ta + s);
            }
        }
        None
    }

    /// The max-mipmap walk over this level and the coarser ones (the integer-cell walk of
    /// `methods::quadtree`, `traverse::NodeWalk`).
    fn entry_walk<S: Sample>(
        &self,
        v: &TypedView<'_, S>,
        above: &[TypedView<'_, S>],
        eye: &GridRay<f32>,
        d: glam::Vec3,
        column: Option<&Column>,
    ) -> Option<f32> {
        let (g, t0, t_end) = match self.clip(v, eye, d, column) {
            Ok(x) => x,
            Err(answer) => return answer,
        };
        let (cells_x, cells_z) = (i64::from(v.width() - 1), i64::from(v.depth() - 1));
        let mut walk = NodeWalk::new(&g, t0, cells_x, cells_z, above.len());
        loop {
            if walk.done(t_end) {
                return None;
            }
            let node = walk.node(&g, t_end);
            let (m, t, t_exit) = (walk.m, walk.t, node.t_exit);
            let node_max = if m == 0 {
                cell_max(v, walk.c as u32, walk.r as u32)
            } else {
                cell_max(&above[m - 1], node.nc as u32, node.nr as u32)
            };
            let y_low = (g.o[1] + g.d[1] * t).min(g.o[1] + g.d[1] * t_exit);
            if y_low <= node_max {
                if m > 0 {
                    walk.m -= 1;
                    continue;
                }
                let (cu, ru) = (walk.c as u32, walk.r as u32);
                if let Some(s) =
                    hit_triangles(v.cell_corners(cu, ru), &g.in_cell(cu, ru, t, t_exit))
                {
                    return Some(t + s);
                }
            }
            if t_exit >= t_end {
                return None;
            }
            walk.skip(&g, &node);
        }
    }
}

/// Fills `out` for `cam` from `bound`: the `cpu` distance source with the derived margin.
pub fn fill_cpu<B: Bounding + ?Sized>(out: &mut DistanceBuffer, cam: &Camera, bound: &B) {
    fill_cpu_scaled(out, cam, bound, 1.0);
}

/// [`fill_cpu`] with the margin multiplied by `margin_scale` (at least 1).
pub fn fill_cpu_scaled<B: Bounding + ?Sized>(
    out: &mut DistanceBuffer,
    cam: &Camera,
    bound: &B,
    margin_scale: f32,
) {
    debug_assert_eq!((out.width, out.height), (cam.width, cam.height));
    fill_cpu_rows(&mut out.t, 0, cam, bound, margin_scale);
}

/// A distance buffer's value for a ray whose entry into the bounding volume is `entry`
/// (`None`: it misses, BYPASS; at most 0: the eye is inside, INSIDE): the entry less the
/// margin times `scale`, never below 0. Every source ends in it.
#[inline]
pub fn start_of_entry(entry: Option<f32>, cell: f32, scale: f32) -> f32 {
    match entry {
        None => BYPASS,
        Some(t) if t <= 0.0 => INSIDE,
        Some(t) => (t - scale * margin(t, cell)).max(0.0),
    }
}

/// The rows of a distance buffer from row `y0` on, as many as `rows` holds (`rows` is
/// row-major, `cam.width` values a row): a band of [`fill_cpu_scaled`], for running bands on
/// several threads.
pub fn fill_cpu_rows<B: Bounding + ?Sized>(
    rows: &mut [f32],
    y0: u32,
    cam: &Camera,
    bound: &B,
    margin_scale: f32,
) {
    let band = crate::Tile {
        x0: 0,
        y0,
        w: cam.width,
        h: (rows.len() / cam.width.max(1) as usize) as u32,
    };
    fill_cpu_tile(rows, band, cam, bound, margin_scale);
}

/// The `cpu` source over the pixels of `tile` into `out` (row-major, `tile.w` wide).
pub fn fill_cpu_tile<B: Bounding + ?Sized>(
    out: &mut [f32],
    tile: crate::Tile,
    cam: &Camera,
    bound: &B,
    margin_scale: f32,
) {
    let scale = margin_scale.max(1.0);
    let rays = cam.rays();
    // The rays' shared origin, placed once.
    let eye = GridRay::eye(cam.eye, bound.cell());
    let w = tile.w as usize;
    for (k, row) in out.chunks_exact_mut(w).take(tile.h as usize).enumerate() {
        let py = tile.y0 + k as u32;
        for (x, v) in row.iter_mut().enumerate() {
            let ray = rays.ray(tile.x0 + x as u32, py);
            *v = start_of_entry(bound.entry_from(&eye, ray.d), bound.cell(), scale);
        }
    }
}

/// Which kind of bounding volume a frame's distance stage draws (`--bound`): a level of the
/// max pyramid, or one of the pack's conservative TINs (issue 15).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum BoundKind {
    /// Pyramid level `L` (paper section 5).
    #[default]
    Pyramid,
    /// The pack's TIN number `L` (`tin[L]`, 1 the finest).
    Tin,
    /// View-dependent chunks of the pyramid's levels (`crate::BoundChunks`), at threshold
    /// step `L` (`crate::chunk_threshold`).
    Chunks,
}

impl BoundKind {
    /// The name `--bound` takes.
    pub fn name(self) -> &'static str {
        match self {
            BoundKind::Pyramid => "pyramid",
            BoundKind::Tin => "tin",
            BoundKind::Chunks => "chunks",
        }
    }
}

/// One bounding volume: its kind and its number (the pyramid level, or the TIN's).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct BoundSel {
    /// Pyramid level or TIN.
    pub kind: BoundKind,
    /// The level, the TIN's number (from 1), or the chunks' threshold step.
    pub level: usize,
}

impl From<usize> for BoundSel {
    /// Pyramid level `level`.
    fn from(level: usize) -> Self {
        BoundSel {
            kind: BoundKind::Pyramid,
            level,
        }
    }
}

impl std::fmt::Display for BoundSel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.kind {
            BoundKind::Pyramid => write!(f, "level {}", self.level),
            BoundKind::Tin => write!(f, "TIN {}", self.level),
            BoundKind::Chunks => write!(
                f,
                "chunks at {} px",
                (crate::chunk_threshold(self.level) * 10.0).round() / 10.0
            ),
        }
    }
}

/// A frame asks for a bounding volume the pack lacks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NoBound {
    /// No such pyramid level.
    #[error("no pyramid level {level} (levels 1..={levels} exist)")]
    Level {
        /// The level asked for.
        level: usize,
        /// The pyramid's levels.
        levels: usize,
    },
    /// No such TIN.
    #[error("no TIN {level} (the pack has {tins}; `heightcast prep --tin N` builds them)")]
    Tin {
        /// The TIN asked for.
        level: usize,
        /// The pack's TINs.
        tins: usize,
    },
    /// No such threshold step, or no pyramid to cut into chunks.
    #[error(
        "no chunk threshold step {step} (steps 1..={steps} exist; the pyramid has {levels} levels)"
    )]
    Chunks {
        /// The step asked for.
        step: usize,
        /// The steps there are.
        steps: usize,
        /// The pyramid's levels.
        levels: usize,
    },
}

/// Every bounding volume of a pack as the `cpu` source casts against it, each opened on first
/// use (a level reads its highest vertex once; a TIN builds its buckets): the `cpu` source's
/// volumes and the GPU module's eye-inside test share this one cache.
pub struct Bounds<'a> {
    pyramid: &'a MaxPyramid,
    tins: &'a [hc_field::Tin],
    cell: f32,
    h_min: f32,
    levels: Vec<Option<BoundLevel<'a>>>,
    tin: Vec<Option<crate::BoundTin>>,
    chunks: Option<crate::BoundChunks<'a>>,
}

impl<'a> Bounds<'a> {
    /// The volumes of `pyramid` and `tins` (checked by `hc_field::Tin::check`) for a field of
    /// cell size `cell` whose lowest height is `h_min`.
    pub fn new(pyramid: &'a MaxPyramid, tins: &'a [hc_field::Tin], cell: f32, h_min: f32) -> Self {
        Bounds {
            pyramid,
            tins,
            cell,
            h_min,
            levels: (0..=pyramid.len()).map(|_| None).collect(),
            tin: (0..=tins.len()).map(|_| None).collect(),
            chunks: None,
        }
    }

    /// How many volumes of `kind` there are (numbered from 1).
    pub fn count(&self, kind: BoundKind) -> usize {
        match kind {
            BoundKind::Pyramid => self.pyramid.len(),
            BoundKind::Tin => self.tins.len(),
            BoundKind::Chunks if self.pyramid.is_empty() => 0,
            BoundKind::Chunks => crate::CHUNK_STEPS,
        }
    }

    /// The chunks as last planned by [`Bounds::get`] (`None` before a frame asked for them).
    pub fn chunks(&self) -> Option<&crate::BoundChunks<'a>> {
        self.chunks.as_ref()
    }

    /// The volume `sel` for a frame seen by `cam` (the chunks are planned for it), opened if
    /// needed.
    pub fn get(&mut self, sel: BoundSel, cam: &Camera) -> Result<&dyn Bounding, NoBound> {
        let level = sel.level;
        match sel.kind {
            BoundKind::Pyramid => {
                let (pyramid, cell, h_min) = (self.pyramid, self.cell, self.h_min);
                let missing = NoBound::Level {
                    level,
                    levels: pyramid.len(),
                };
                let slot = self
                    .levels
                    .get_mut(level)
                    .filter(|_| level >= 1)
                    .ok_or(missing)?;
                if slot.is_none() {
                    *slot = BoundLevel::new(pyramid, level, cell, h_min);
                }
                slot.as_ref().map(|b| b as &dyn Bounding).ok_or(missing)
            }
            BoundKind::Tin => {
                let missing = NoBound::Tin {
                    level,
                    tins: self.tins.len(),
                };
                let tin = level
                    .checked_sub(1)
                    .and_then(|k| self.tins.get(k))
                    .ok_or(missing)?;
                let slot = &mut self.tin[level];
                if slot.is_none() {
                    *slot = Some(crate::BoundTin::new(tin, self.cell, self.h_min));
                }
                slot.as_ref().map(|b| b as &dyn Bounding).ok_or(missing)
            }
            BoundKind::Chunks => {
                let missing = NoBound::Chunks {
                    step: level,
                    steps: crate::CHUNK_STEPS,
                    levels: self.pyramid.len(),
                };
                if !(1..=crate::CHUNK_STEPS).contains(&level) {
                    return Err(missing);
                }
                if self.chunks.is_none() {
                    self.chunks = crate::ChunkGrid::new(self.pyramid, self.cell, self.h_min)
                        .map(crate::BoundChunks::new);
                }
                let chunks = self.chunks.as_mut().ok_or(missing)?;
                chunks.replan(cam, level);
                Ok(chunks as &dyn Bounding)
            }
        }
    }
}
