//! The two hierarchies built from a field in preprocessing: the max pyramid of bounding
//! surfaces (paper section 5) and the per-cell max mipmap for hierarchical traversal.
//!
//! This module holds the data and the size rules; the builders live in the offline tool
//! (`tools/prep`), as the design card puts mesh reduction there.

use crate::grid::Grid;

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

/// Sizes of cell-mipmap levels `0..` for a `width x depth` field (empty when the field has no
/// cell, i.e. one side has a single sample).
pub fn mipmap_sizes(width: u32, depth: u32) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    if width < 2 || depth < 2 {
        return out;
    }
    let (mut w, mut d) = (width - 1, depth - 1);
    loop {
        out.push((w, d));
        if w == 1 && d == 1 {
            return out;
        }
        (w, d) = (mip_len(w), mip_len(d));
    }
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

/// The per-cell max mipmap: level 0 cell `(c, r)` is the highest of the four corners of field
/// cell `(c, r)`; level `m + 1` cell `(i, j)` is the highest of level-`m` cells
/// `(2i..2i+1, 2j..2j+1)` (clamped). Every level bounds every field cell under it.
#[derive(Clone, Debug, Default)]
pub struct CellMipmap {
    levels: Vec<Grid>,
}

impl CellMipmap {
    /// A mipmap from levels `0..` in order.
    pub fn new(levels: Vec<Grid>) -> Self {
        CellMipmap { levels }
    }
    /// Level `m` (0 = one value per field cell).
    pub fn level(&self, m: usize) -> Option<&Grid> {
        self.levels.get(m)
    }
    /// All levels, finest first.
    pub fn levels(&self) -> &[Grid] {
        &self.levels
    }
    /// Number of levels.
    pub fn len(&self) -> usize {
        self.levels.len()
    }
    /// `true` for fields without cells.
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }
    /// Bytes of all levels.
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
        assert_eq!(pyramid_sizes(16384, 16384).len(), 13);
        assert_eq!(mipmap_sizes(1, 7), vec![]);
        assert_eq!(mipmap_sizes(6, 3), vec![(5, 2), (3, 1), (2, 1), (1, 1)]);
    }
}
