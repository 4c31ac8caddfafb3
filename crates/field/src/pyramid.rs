//! The two hierarchies built from a field in preprocessing: the max pyramid of bounding
//! surfaces (paper section 5) and the per-cell max mipmap for hierarchical traversal.
//!
//! This module holds the data and the size rules; the builders live in the offline tool
//! (`tools/prep`), as the design card puts mesh reduction there.

use crate::grid::{Grid, Sample, TypedView};

/// Number of vertices along one side of pyramid level `k + 1` for `n` at level `k`: vertex
/// `i` of the coarser level sits over vertex `2i` of the finer one, and the coarser level
/// reaches at least as far as the finer one (one extra vertex past the edge for even `n`).
pub fn reduced_len(n: u32) -> u32 {
    if n <= 1 { 1 } else { (n - 1).div_ceil(2) + 1 }
}

/// Cells along one side of mipmap level `m + 1` for `n` cells at level `m`.
pub fn mip_len(n: u32) -> u32 {
    n.div_ceil(2)
}

/// Pyramid levels stop once both sides have at most this many vertices (one cell).
pub const PYRAMID_MIN_SIDE: u32 = 2;

/// Sizes of pyramid levels `1..` for a `width x depth` field.
pub fn pyramid_sizes(width: u32, depth: u32) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    let (mut w, mut d) = (width, depth);
    while w.max(d) > PYRAMID_MIN_SIDE {
        (w, d) = (reduced_len(w), reduced_len(d));
        out.push((w, d));
    }
    out
}

/// Sizes of the stored cell-mipmap levels `1..` for a `width x depth` field: level 1 has
/// `ceil((W-1)/2) x ceil((D-1)/2)` cells, halving (rounded up) down to 1 x 1. Level 0 (one value
/// per field cell) is not stored (see [`CellMipmap`]), so fields of one cell, or none, have no
/// stored level.
pub fn mipmap_sizes(width: u32, depth: u32) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    if width < 2 || depth < 2 {
        return out;
    }
    let (mut w, mut d) = (width - 1, depth - 1);
    while w > 1 || d > 1 {
        (w, d) = (mip_len(w), mip_len(d));
        out.push((w, d));
    }
    out
}

/// The highest of the four corners of field cell `(col, row)`: the cell mipmap's level 0,
/// which bounds both the bilinear patch and the two triangles over the cell.
#[inline(always)]
pub fn cell_max<S: Sample>(v: &TypedView<'_, S>, col: u32, row: u32) -> f32 {
    let h = v.cell_corners(col, row);
    h[0].max(h[1]).max(h[2].max(h[3]))
}

/// The max pyramid: level `k >= 1` has vertex `(i, j)` at world `(i, j) * 2^k * cell` and
/// bounds the full-resolution surface from above. Level 0 is the field itself.
#[derive(Clone, Debug, Default)]
pub struct MaxPyramid {
    levels: Vec<Grid>,
}

impl MaxPyramid {
    /// A pyramid from levels `1..` in order.
    pub fn new(levels: Vec<Grid>) -> Self {
        MaxPyramid { levels }
    }
    /// Number of levels above the field (level 1 to level `len()`).
    pub fn len(&self) -> usize {
        self.levels.len()
    }
    /// `true` when the field is too small for any level.
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }
    /// Level `k` (1-based: level 1 is the first reduction), or `None` past the top.
    pub fn level(&self, k: usize) -> Option<&Grid> {
        k.checked_sub(1).and_then(|i| self.levels.get(i))
    }
    /// Levels `1..`, in order.
    pub fn levels(&self) -> &[Grid] {
        &self.levels
    }
    /// Bytes of all levels.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(Grid::storage_bytes).sum()
    }
}

/// The per-cell max mipmap (Tevs et al. 2008): level 0 cell `(c, r)` is the highest of the four
/// corners of field cell `(c, r)`; level `m + 1` cell `(i, j)` is the highest of level-`m` cells
/// `(2i..2i+1, 2j..2j+1)` (clamped). Every level bounds every field cell under it.
///
/// Level 0 is not stored: it is [`cell_max`] of the heights, four samples a traversal reads
/// at a leaf anyway, and storing it would cost as much memory as the heights themselves. The
/// stored levels 1.. cost a third of that (0.67 bytes/sample for u16 fields).
#[derive(Clone, Debug, Default)]
pub struct CellMipmap {
    levels: Vec<Grid>,
}

impl CellMipmap {
    /// A mipmap from levels `1..` in order.
    pub fn new(levels: Vec<Grid>) -> Self {
        CellMipmap { levels }
    }
    /// Stored level `m >= 1` (cells of `2^m x 2^m` field cells), or `None` for `m = 0` and past
    /// the top.
    pub fn level(&self, m: usize) -> Option<&Grid> {
        m.checked_sub(1).and_then(|i| self.levels.get(i))
    }
    /// Stored levels 1.., finest first.
    pub fn levels(&self) -> &[Grid] {
        &self.levels
    }
    /// Number of stored levels (the top one, when any, is 1 x 1).
    pub fn len(&self) -> usize {
        self.levels.len()
    }
    /// `true` when no level is stored (fields of at most one cell).
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }
    /// Bytes of all stored levels.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(Grid::storage_bytes).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes() {
        assert_eq!(reduced_len(1025), 513);
        assert_eq!(reduced_len(1024), 513);
        assert_eq!(reduced_len(2), 2);
        assert_eq!(reduced_len(3), 2);
        assert_eq!(pyramid_sizes(2, 2), vec![]);
        assert_eq!(pyramid_sizes(1, 9), vec![(1, 5), (1, 3), (1, 2)]);
        assert_eq!(pyramid_sizes(16384, 16384).len(), 14);
        assert_eq!(mipmap_sizes(1, 7), vec![]);
        assert_eq!(mipmap_sizes(2, 2), vec![]);
        assert_eq!(mipmap_sizes(6, 3), vec![(3, 1), (2, 1), (1, 1)]);
        assert_eq!(mipmap_sizes(3, 2), vec![(1, 1)]);
    }
}
