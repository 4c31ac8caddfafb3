//! Where sample `(col, row)` of a grid lives in memory.
//!
//! A grid is stored in square tiles of `2^shift x 2^shift` samples, tiles in row-major order,
//! samples row-major inside a tile. A ray crossing the field reads the four corners of one cell
//! after another along a line; with tiles, neighbouring rows of that line share cache lines and
//! pages instead of lying `width` samples apart. `shift = 0` is plain row-major order (tiles of
//! one sample), so one indexing function serves both and the benchmark `benches/layout.rs`
//! compares them on the same code path.

/// Tile shift used for new grids; chosen by `cargo bench -p hc-field --bench layout`
/// (see docs/field.md, "Sample layout", for the figures).
pub const DEFAULT_TILE_SHIFT: u32 = 4;

/// Largest tile shift accepted from a pack file (tiles of 32768^2 samples would be absurd).
pub const MAX_TILE_SHIFT: u32 = 8;

/// The mapping from `(col, row)` to a position in the sample array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileLayout {
    shift: u32,
    tiles_x: u32,
    tiles_z: u32,
}

impl TileLayout {
    /// Layout of a `width x depth` grid in tiles of `2^shift` samples a side.
    ///
    /// # Panics
    /// If `shift > MAX_TILE_SHIFT` (a programming error: pack readers validate first).
    pub fn new(width: u32, depth: u32, shift: u32) -> Self {
        assert!(shift <= MAX_TILE_SHIFT, "tile shift {shift} out of range");
        let tile = 1u64 << shift;
        let tiles_x = (u64::from(width)).div_ceil(tile) as u32;
        let tiles_z = (u64::from(depth)).div_ceil(tile) as u32;
        TileLayout {
            shift,
            tiles_x,
            tiles_z,
        }
    }

    /// Row-major layout (`shift = 0`).
    pub fn row_major(width: u32, depth: u32) -> Self {
        Self::new(width, depth, 0)
    }

    /// log2 of the tile side.
    pub fn shift(&self) -> u32 {
        self.shift
    }

    /// Tiles along a row.
    pub fn tiles_x(&self) -> u32 {
        self.tiles_x
    }

    /// Tiles along a column.
    pub fn tiles_z(&self) -> u32 {
        self.tiles_z
    }

    /// Number of stored samples, padding of the last tile row and column included.
    pub fn storage_len(&self) -> usize {
        (self.tiles_x as usize * self.tiles_z as usize) << (2 * self.shift)
    }

    /// Position of sample `(col, row)` in the sample array.
    #[inline(always)]
    pub fn index(&self, col: u32, row: u32) -> usize {
        let s = self.shift;
        let m = (1u32 << s) - 1;
        let tile = (row >> s) as usize * self.tiles_x as usize + (col >> s) as usize;
        (tile << (2 * s)) | (((row & m) << s) | (col & m)) as usize
    }
}

/// The Morton code of `(x, z)`: their bits interleaved, `x` lowest (the order a TIN's
/// triangles are stored in, so that neighbours in the field are neighbours in memory).
pub fn morton(x: u32, z: u32) -> u64 {
    let spread = |v: u32| {
        let mut v = u64::from(v);
        v = (v | (v << 16)) & 0x0000_FFFF_0000_FFFF;
        v = (v | (v << 8)) & 0x00FF_00FF_00FF_00FF;
        v = (v | (v << 4)) & 0x0F0F_0F0F_0F0F_0F0F;
        v = (v | (v << 2)) & 0x3333_3333_3333_3333;
        (v | (v << 1)) & 0x5555_5555_5555_5555
    };
    spread(x) | (spread(z) << 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_interleaves_x_low() {
        assert_eq!(morton(1, 0), 1);
        assert_eq!(morton(0, 1), 2);
        assert_eq!(morton(3, 3), 15);
        assert_eq!(morton(u32::MAX, 0), 0x5555_5555_5555_5555);
        assert_eq!(morton(0, u32::MAX), 0xAAAA_AAAA_AAAA_AAAA);
        // A 2^k square is one run of codes: 0 .. 4^k.
        let mut codes: Vec<u64> = (0..8)
            .flat_map(|z| (0..8).map(move |x| morton(x, z)))
            .collect();
        codes.sort_unstable();
        assert_eq!(codes, (0..64).collect::<Vec<u64>>());
    }

    #[test]
    fn shift_zero_is_row_major() {
        let l = TileLayout::row_major(7, 5);
        for row in 0..5 {
            for col in 0..7 {
                assert_eq!(l.index(col, row), (row * 7 + col) as usize);
            }
        }
        assert_eq!(l.storage_len(), 35);
    }

    #[test]
    fn tiled_index_is_a_bijection_onto_storage() {
        for &(w, d, s) in &[(1, 1, 3), (9, 17, 3), (16, 16, 2), (33, 2, 4), (1, 100, 3)] {
            let l = TileLayout::new(w, d, s);
            let mut seen = vec![false; l.storage_len()];
            for row in 0..d {
                for col in 0..w {
                    let i = l.index(col, row);
                    assert!(!seen[i], "index {i} used twice");
                    seen[i] = true;
                }
            }
        }
    }
}
