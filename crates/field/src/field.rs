//! A height field: a grid of heights plus the horizontal spacing of its samples.

use crate::grid::Grid;

/// `W x D` height samples `h[row][col]` spaced `cell` world units apart.
///
/// World coordinates (fixed by the design): `x = col * cell`, `z = row * cell`, `y = height`,
/// right-handed with Y up; for north-up sources `x` points east and `z` south.
#[derive(Clone, Debug)]
pub struct HeightField {
    grid: Grid,
    cell: f64,
    /// Lowest and highest height, found once (or read from the pack header) so that casters
    /// and writers never rescan the samples.
    range: (f32, f32),
}

impl HeightField {
    /// A field from its grid and cell size.
    ///
    /// # Panics
    /// If `cell` is not finite and positive (importers validate it first).
    pub fn new(grid: Grid, cell: f64) -> Self {
        assert!(
            cell.is_finite() && cell > 0.0,
            "cell size must be positive, got {cell}"
        );
        let range = grid.min_max();
        HeightField { grid, cell, range }
    }

    /// A field whose height range is already known (the pack reader has it in the header).
    pub(crate) fn with_range(grid: Grid, cell: f64, range: (f32, f32)) -> Self {
        debug_assert!(cell.is_finite() && cell > 0.0 && range.0 <= range.1);
        HeightField { grid, cell, range }
    }

    /// Lowest and highest height.
    pub fn height_range(&self) -> (f32, f32) {
        self.range
    }
    /// The samples.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    /// Horizontal spacing of samples in world units.
    pub fn cell(&self) -> f64 {
        self.cell
    }
    /// Number of columns (`W`).
    pub fn width(&self) -> u32 {
        self.grid.width()
    }
    /// Number of rows (`D`).
    pub fn depth(&self) -> u32 {
        self.grid.depth()
    }
    /// The bilinear surface's height at world `(x, z)` (clamped to the field): where a scene's
    /// objects stand.
    pub fn height_at(&self, x: f64, z: f64) -> f64 {
        let (w, d) = (self.width(), self.depth());
        let u = (x / self.cell).clamp(0.0, f64::from(w - 1));
        let v = (z / self.cell).clamp(0.0, f64::from(d - 1));
        let (c, r) = (
            (u.floor() as u32).min(w.saturating_sub(2)),
            (v.floor() as u32).min(d.saturating_sub(2)),
        );
        let (c1, r1) = ((c + 1).min(w - 1), (r + 1).min(d - 1));
        let (fu, fv) = (u - f64::from(c), v - f64::from(r));
        let g = |c, r| f64::from(self.grid.get(c, r));
        let top = g(c, r) * (1.0 - fu) + g(c1, r) * fu;
        let bottom = g(c, r1) * (1.0 - fu) + g(c1, r1) * fu;
        top * (1.0 - fv) + bottom * fv
    }

    /// Extent in world units along x and z: `((W - 1) * cell, (D - 1) * cell)`.
    pub fn extent_xz(&self) -> (f64, f64) {
        (
            f64::from(self.width() - 1) * self.cell,
            f64::from(self.depth() - 1) * self.cell,
        )
    }
}
