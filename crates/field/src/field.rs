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
    /// Height of the bilinear surface (the caster's) at world `(x, z)`: between the four
    /// samples around it; `None` outside the field. Where the viewer's eye follows the ground
    /// and where a scene's objects stand.
    pub fn height_at(&self, x: f64, z: f64) -> Option<f64> {
        let (u, v) = (x / self.cell, z / self.cell);
        let (w, d) = (f64::from(self.width() - 1), f64::from(self.depth() - 1));
        if !(u >= 0.0 && v >= 0.0 && u <= w && v <= d) {
            return None;
        }
        let (c, r) = (
            u.floor().min(w - 1.0).max(0.0),
            v.floor().min(d - 1.0).max(0.0),
        );
        let (fu, fv) = (u - c, v - r);
        let (c, r) = (c as u32, r as u32);
        let g = &self.grid;
        let (c1, r1) = ((c + 1).min(self.width() - 1), (r + 1).min(self.depth() - 1));
        let h = |c, r| f64::from(g.get(c, r));
        let top = h(c, r) * (1.0 - fu) + h(c1, r) * fu;
        let bottom = h(c, r1) * (1.0 - fu) + h(c1, r1) * fu;
        Some(top * (1.0 - fv) + bottom * fv)
    }

    /// Extent in world units along x and z: `((W - 1) * cell, (D - 1) * cell)`.
    pub fn extent_xz(&self) -> (f64, f64) {
        (
            f64::from(self.width() - 1) * self.cell,
            f64::from(self.depth() - 1) * self.cell,
        )
    }
}
