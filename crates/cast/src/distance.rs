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
//! meets the surface. It is the CPU twin of the GPU module's depth pass and the fallback when
//! there is no Vulkan device.

use hc_field::{Grid, GridView, MaxPyramid, Sample, TypedView};

use crate::camera::Camera;
use crate::surface::hit_triangles;
use crate::traverse::{Dda, GridRay, clip_box, y_slack};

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
}

impl DistanceBuffer {
    /// A buffer of BYPASS for `width x height` pixels.
    pub fn new(width: u32, height: u32) -> Self {
        DistanceBuffer {
            width,
            height,
            t: vec![BYPASS; width as usize * height as usize],
        }
    }
    /// The value for pixel `(px, py)`.
    #[inline(always)]
    pub fn get(&self, px: u32, py: u32) -> f32 {
        self.t[py as usize * self.width as usize + px as usize]
    }
}

/// The level-`L` bounding surface of a field, for the `cpu` source.
pub struct BoundLevel<'a> {
    grid: &'a Grid,
    /// Cells of the full-resolution field per cell of this level (`2^L`).
    spacing: u32,
    cell: f32,
    h_min: f32,
    top: f32,
}

impl<'a> BoundLevel<'a> {
    /// Level `level >= 1` of `pyramid` for a field with cell size `cell` and lowest height
    /// `h_min`; `None` when the pyramid has no such level.
    pub fn new(pyramid: &'a MaxPyramid, level: usize, cell: f32, h_min: f32) -> Option<Self> {
        let grid = pyramid.level(level)?;
        let (_, top) = grid.min_max();
        Some(BoundLevel {
            grid,
            spacing: 1 << level,
            cell,
            h_min,
            top,
        })
    }

    /// Entry distance of one ray (world origin and unit direction), before the margin.
    pub fn entry(&self, o: glam::Vec3, d: glam::Vec3) -> Option<f32> {
        match self.grid.view() {
            GridView::U16(v) => self.entry_typed(&v, o, d),
            GridView::F32(v) => self.entry_typed(&v, o, d),
        }
    }

    fn entry_typed<S: Sample>(
        &self,
        v: &TypedView<'_, S>,
        o: glam::Vec3,
        d: glam::Vec3,
    ) -> Option<f32> {
        let (w, dd) = (v.width(), v.depth());
        let g = GridRay::new(
            &crate::camera::Ray { o, d },
            self.cell * self.spacing as f32,
        );
        // The volume: the level's footprint, from below the field's lowest point up to the
        // level's highest vertex.
        let top = self.top;
        let slack = y_slack(self.h_min, top);
        let lo = [0.0, self.h_min - 2.0 * slack, 0.0];
        let hi = [(w.max(2) - 1) as f32, top + slack, (dd.max(2) - 1) as f32];
        let (t0, t1) = clip_box(&g, lo, hi, 0.0)?;
        if w < 2 || dd < 2 {
            return Some(t0); // a degenerate level: its box is the volume
        }
        for (c, r, ta, tb) in Dda::new(&g, t0, t1, w - 1, dd - 1) {
            if let Some(s) = hit_triangles(v.cell_corners(c, r), &g.in_cell(c, r, ta, tb)) {
                return Some(ta + s);
            }
        }
        None
    }
}

/// Where a frame's distance buffer comes from: the `cpu` source here, the GPU module later.
/// Every source keeps the buffer's contract (`t_start <= t_hit`, BYPASS, INSIDE).
pub trait DistanceSource {
    /// Short name for statistics (`"cpu"`, `"vulkan"`).
    fn name(&self) -> &'static str;
    /// Fills `out` (sized to the camera's viewport) for `cam`.
    fn fill(
        &mut self,
        cam: &Camera,
        out: &mut DistanceBuffer,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>>;
}

/// The `cpu` source: exact entry into a bounding level, less `margin_scale` times the margin.
pub struct CpuDistance<'a> {
    /// The bounding level.
    pub bound: BoundLevel<'a>,
    /// Multiplier of the derived margin, at least 1.
    pub margin_scale: f32,
}

impl DistanceSource for CpuDistance<'_> {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn fill(
        &mut self,
        cam: &Camera,
        out: &mut DistanceBuffer,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        fill_cpu_scaled(out, cam, &self.bound, self.margin_scale);
        Ok(())
    }
}

/// Fills `out` for `cam` from `bound`: the `cpu` distance source with the derived margin.
pub fn fill_cpu(out: &mut DistanceBuffer, cam: &Camera, bound: &BoundLevel<'_>) {
    fill_cpu_scaled(out, cam, bound, 1.0);
}

/// [`fill_cpu`] with the margin multiplied by `margin_scale` (at least 1).
pub fn fill_cpu_scaled(
    out: &mut DistanceBuffer,
    cam: &Camera,
    bound: &BoundLevel<'_>,
    margin_scale: f32,
) {
    debug_assert_eq!((out.width, out.height), (cam.width, cam.height));
    let scale = margin_scale.max(1.0);
    let rays = cam.rays();
    for py in 0..cam.height {
        for px in 0..cam.width {
            let ray = rays.ray(px, py);
            let v = match bound.entry(ray.o, ray.d) {
                None => BYPASS,
                Some(t) if t <= 0.0 => INSIDE,
                Some(t) => (t - scale * margin(t, bound.cell)).max(0.0),
            };
            out.t[py as usize * out.width as usize + px as usize] = v;
        }
    }
}
