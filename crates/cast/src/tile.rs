//! Tiles: the rectangles a frame is cast in, and the one tiler that makes them, in an order
//! that keeps neighbours in the job list neighbours on screen.
//!
//! The scheduler (`hc-jobs`) hands each worker a contiguous range of the job list and thieves
//! take the far half of a victim's range, so locality of the *list* becomes locality of each
//! worker's pixels: adjacent tiles look at adjacent terrain and share cached heights. A Hilbert
//! curve over the tile grid keeps every contiguous range of the list a compact patch of the
//! screen (a row-major list would give each worker long thin bands; a Morton order jumps).

/// A rectangle of pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tile {
    /// Left column.
    pub x0: u32,
    /// Top row.
    pub y0: u32,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
}

/// The tiles of a `width x height` frame, `size` pixels a side, in Hilbert order; with
/// `columns` (the `coherence` method, which carries state up whole image columns) full-height
/// strips `size` wide, left to right.
pub fn frame_tiles(width: u32, height: u32, size: u32, columns: bool) -> Vec<Tile> {
    let size = size.max(1);
    let (nx, ny) = (width.div_ceil(size), height.div_ceil(size));
    let tile = |tx: u32, ty: u32| Tile {
        x0: tx * size,
        y0: ty * size,
        w: size.min(width - tx * size),
        h: size.min(height - ty * size),
    };
    if columns {
        return (0..nx)
            .map(|tx| Tile {
                h: height,
                ..tile(tx, 0)
            })
            .collect();
    }
    let mut keyed: Vec<(u64, Tile)> = (0..ny)
        .flat_map(|ty| (0..nx).map(move |tx| (tx, ty)))
        .map(|(tx, ty)| (hilbert_index(nx.max(ny), tx, ty), tile(tx, ty)))
        .collect();
    keyed.sort_unstable_by_key(|&(k, _)| k);
    keyed.into_iter().map(|(_, t)| t).collect()
}

/// Position of cell `(x, y)` along the Hilbert curve filling the smallest power-of-two square
/// of side at least `n`.
pub fn hilbert_index(n: u32, x: u32, y: u32) -> u64 {
    let side = u64::from(n.max(1).next_power_of_two());
    let (mut x, mut y) = (u64::from(x), u64::from(y));
    let mut d = 0u64;
    let mut s = side / 2;
    while s > 0 {
        let rx = u64::from(x & s > 0);
        let ry = u64::from(y & s > 0);
        d += s * s * ((3 * rx) ^ ry);
        // Rotate so the curve inside the next quadrant is in the standard orientation.
        if ry == 0 {
            if rx == 1 {
                x = side - 1 - x;
                y = side - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s /= 2;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::{frame_tiles, hilbert_index};

    #[test]
    fn hilbert_visits_every_cell_once_and_steps_to_a_neighbour() {
        for n in [1u32, 2, 4, 8, 16] {
            let mut at = vec![(0u32, 0u32); (n * n) as usize];
            let mut seen = vec![false; (n * n) as usize];
            for y in 0..n {
                for x in 0..n {
                    let d = hilbert_index(n, x, y) as usize;
                    assert!(!seen[d], "n {n}: index {d} twice");
                    seen[d] = true;
                    at[d] = (x, y);
                }
            }
            for w in at.windows(2) {
                let dist = w[0].0.abs_diff(w[1].0) + w[0].1.abs_diff(w[1].1);
                assert_eq!(dist, 1, "n {n}: {:?} -> {:?} is not a step", w[0], w[1]);
            }
        }
    }

    #[test]
    fn tiles_cover_the_frame_exactly_once() {
        for &(w, h, s, cols) in &[
            (800u32, 600u32, 16u32, false),
            (801, 599, 16, false),
            (7, 3, 16, false),
            (100, 40, 9, true),
            (1, 1, 1, false),
        ] {
            let tiles = frame_tiles(w, h, s, cols);
            let mut hit = vec![0u8; (w * h) as usize];
            for t in &tiles {
                assert!(t.w > 0 && t.h > 0 && t.x0 + t.w <= w && t.y0 + t.h <= h);
                for y in t.y0..t.y0 + t.h {
                    for x in t.x0..t.x0 + t.w {
                        hit[(y * w + x) as usize] += 1;
                    }
                }
            }
            assert!(hit.iter().all(|&c| c == 1), "{w}x{h} tile {s}");
            if cols {
                assert!(tiles.iter().all(|t| t.y0 == 0 && t.h == h));
            }
        }
    }
}
