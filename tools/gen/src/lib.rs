//! Deterministic synthetic terrains for tests and scale benchmarks.
//!
//! The same `(kind, size, seed)` gives the same heights on every machine and thread count:
//! every random number is a hash of `(seed, level, col, row)`, never a shared generator.
//!
//! ```
//! use hc_gen::{Kind, generate};
//! let t = generate(Kind::Cliffs, 65, 33, 7);
//! assert_eq!((t.width, t.depth), (65, 33));
//! assert_eq!(t.decimetres, generate(Kind::Cliffs, 65, 33, 7).decimetres);
//! ```
//!
//! Base relief is fractional Brownian motion made by successive refinement (each level doubles
//! the resolution by Catmull-Rom interpolation and adds noise scaled by `2^-H`), which costs
//! O(samples) — a 16384^2 terrain in seconds — unlike summing octaves of gradient noise.

mod write;

use rayon::prelude::{
    IndexedParallelIterator, IntoParallelIterator, IntoParallelRefMutIterator, ParallelIterator,
    ParallelSliceMut,
};

pub use write::{write_png16, write_raw_f32};

/// The kinds of terrain; the last four exist to break traversal code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Rolling fractal terrain.
    Fbm,
    /// Sharp ridges (`1 - |fbm|` folded at mid-height).
    Ridged,
    /// Fractal terrain cut by vertical cliffs: steps of hundreds of metres between neighbouring
    /// samples along contour lines of a low-frequency field.
    Cliffs,
    /// Gentle terrain with isolated one-sample spikes far above their neighbours.
    Spikes,
    /// Exactly constant height.
    Flat,
    /// Fractal terrain quantized into flat plateaus with vertical steps.
    Terraces,
}

impl Kind {
    /// All kinds.
    pub const ALL: [Kind; 6] = [
        Kind::Fbm,
        Kind::Ridged,
        Kind::Cliffs,
        Kind::Spikes,
        Kind::Flat,
        Kind::Terraces,
    ];

    /// Parses a kind name.
    pub fn from_name(s: &str) -> Option<Kind> {
        Some(match s {
            "fbm" => Kind::Fbm,
            "ridged" => Kind::Ridged,
            "cliffs" => Kind::Cliffs,
            "spikes" => Kind::Spikes,
            "flat" => Kind::Flat,
            "terraces" => Kind::Terraces,
            _ => return None,
        })
    }
    /// The kind's name.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Fbm => "fbm",
            Kind::Ridged => "ridged",
            Kind::Cliffs => "cliffs",
            Kind::Spikes => "spikes",
            Kind::Flat => "flat",
            Kind::Terraces => "terraces",
        }
    }
}

/// Cell size of generated terrains in metres.
pub const CELL_METRES: f64 = 10.0;
/// Heights are generated in decimetres (0.1 m per unit), like the bundled Puget Sound DEM.
pub const Z_SCALE: f64 = 0.1;

/// A generated terrain: row-major heights in decimetres, `CELL_METRES` apart.
#[derive(Clone, Debug, PartialEq)]
pub struct Terrain {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub depth: u32,
    /// Heights in 0.1 m units, row-major.
    pub decimetres: Vec<u16>,
}

/// 64-bit mix of the inputs (SplitMix64 finaliser over a combination): the only source of
/// randomness, so results are independent of evaluation order.
#[inline]
fn hash(seed: u64, level: u32, col: u32, row: u32) -> u64 {
    let mut x = seed ^ (u64::from(level) << 56) ^ (u64::from(row) << 28) ^ u64::from(col);
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Uniform in [-1, 1) from a hash.
#[inline]
fn unit(h: u64) -> f32 {
    ((h >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

/// Catmull-Rom weights for the midpoint: (-1, 9, 9, -1) / 16.
#[inline]
fn mid(a: f32, b: f32, c: f32, d: f32) -> f32 {
    (9.0 * (b + c) - (a + d)) / 16.0
}

/// fBm in roughly [-1, 1] on a `w x d` grid (row-major), roughness `h` (Hurst exponent).
fn fbm(w: u32, d: u32, seed: u64, hurst: f32) -> Vec<f32> {
    // Start from a 5x5 lattice and refine (n -> 2n - 1) until both sides are covered.
    let target = w.max(d);
    let mut n = 5u32;
    let mut levels = 0;
    while n < target {
        n = 2 * n - 1;
        levels += 1;
    }
    let mut cur: Vec<f32> = (0..25).map(|i| unit(hash(seed, 0, i % 5, i / 5))).collect();
    let mut side = 5u32;
    let mut amp = 1.0f32;
    for level in 1..=levels {
        amp *= 0.5f32.powf(hurst);
        let ns = 2 * side - 1;
        let s = side as usize;
        let prev = &cur;
        let get = |c: i64, r: i64| -> f32 {
            let c = c.clamp(0, i64::from(side) - 1) as usize;
            let r = r.clamp(0, i64::from(side) - 1) as usize;
            prev[r * s + c]
        };
        // Interpolate along rows on even rows, then along columns, then add noise.
        let mut next = vec![0f32; ns as usize * ns as usize];
        next.par_chunks_mut(ns as usize)
            .enumerate()
            .for_each(|(r2, row)| {
                let r = (r2 / 2) as i64;
                let odd_r = r2 % 2 == 1;
                let at = |c: i64| -> f32 {
                    if odd_r {
                        mid(get(c, r - 1), get(c, r), get(c, r + 1), get(c, r + 2))
                    } else {
                        get(c, r)
                    }
                };
                for (c2, v) in row.iter_mut().enumerate() {
                    let c = (c2 / 2) as i64;
                    let base = if c2 % 2 == 1 {
                        mid(at(c - 1), at(c), at(c + 1), at(c + 2))
                    } else {
                        at(c)
                    };
                    *v = base + amp * unit(hash(seed, level, c2 as u32, r2 as u32));
                }
            });
        cur = next;
        side = ns;
    }
    // Crop to w x d.
    let s = side as usize;
    (0..d as usize)
        .into_par_iter()
        .flat_map_iter(|r| cur[r * s..r * s + w as usize].to_vec())
        .collect()
}

/// Generates a `width x depth` terrain of `kind` from `seed`.
///
/// # Panics
/// If a side is zero.
pub fn generate(kind: Kind, width: u32, depth: u32, seed: u64) -> Terrain {
    assert!(width > 0 && depth > 0, "terrain sides must be positive");
    let n = width as usize * depth as usize;
    let extent_m = CELL_METRES * f64::from(width.max(depth));
    // Mountains do not grow with the map: relief is a fifth of the extent, at most 4 km.
    let relief_dm = ((0.2 * extent_m).min(4000.0) / Z_SCALE) as f32;
    let to_dm = |x: f32| x.clamp(0.0, 65535.0).round() as u16;
    let normalise = |v: &mut [f32]| {
        let (lo, hi) = v
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let span = (hi - lo).max(1e-6);
        v.par_iter_mut().for_each(|x| *x = (*x - lo) / span);
    };
    let decimetres: Vec<u16> = match kind {
        Kind::Flat => vec![1000; n],
        Kind::Fbm | Kind::Ridged | Kind::Terraces => {
            let mut v = fbm(width, depth, seed, 0.8);
            normalise(&mut v);
            match kind {
                Kind::Fbm => v.iter().map(|&u| to_dm(200.0 + u * relief_dm)).collect(),
                Kind::Ridged => v
                    .iter()
                    .map(|&u| to_dm(200.0 + (1.0 - (2.0 * u - 1.0).abs()) * relief_dm))
                    .collect(),
                _ => {
                    // Eight plateaus: flat tops, vertical risers between them.
                    let step = relief_dm / 8.0;
                    v.iter()
                        .map(|&u| to_dm(200.0 + ((u * relief_dm) / step).floor() * step))
                        .collect()
                }
            }
        }
        Kind::Cliffs => {
            let mut base = fbm(width, depth, seed, 0.9);
            normalise(&mut base);
            let mut steps = fbm(width, depth, seed ^ 0xC11F, 1.4);
            normalise(&mut steps);
            // Steps of 300 m where the smooth field crosses each fifth of its range.
            base.iter()
                .zip(&steps)
                .map(|(&b, &s)| {
                    to_dm(200.0 + b * relief_dm * 0.5 + (s * 5.0).floor().min(4.0) * 3000.0)
                })
                .collect()
        }
        Kind::Spikes => {
            let mut v = fbm(width, depth, seed, 1.0);
            normalise(&mut v);
            (0..n)
                .map(|i| {
                    let (c, r) = ((i % width as usize) as u32, (i / width as usize) as u32);
                    let ground = 200.0 + v[i] * relief_dm * 0.1;
                    // About one sample in 2000 is a spike of 100 to 500 m.
                    let h = hash(seed ^ 0x5B1C, 99, c, r);
                    if h.is_multiple_of(2000) {
                        to_dm(ground + 1000.0 + (h >> 48) as f32 / 65536.0 * 4000.0)
                    } else {
                        to_dm(ground)
                    }
                })
                .collect()
        }
    };
    Terrain {
        width,
        depth,
        decimetres,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_sized() {
        for kind in Kind::ALL {
            let a = generate(kind, 37, 20, 3);
            assert_eq!(a.decimetres.len(), 37 * 20);
            assert_eq!(a, generate(kind, 37, 20, 3), "{kind:?}");
        }
        assert_ne!(
            generate(Kind::Fbm, 33, 33, 1),
            generate(Kind::Fbm, 33, 33, 2)
        );
    }

    #[test]
    fn hard_kinds_are_hard() {
        let flat = generate(Kind::Flat, 50, 50, 0);
        assert!(flat.decimetres.iter().all(|&h| h == flat.decimetres[0]));

        let cliffs = generate(Kind::Cliffs, 257, 257, 5);
        let max_step = cliffs
            .decimetres
            .windows(2)
            .map(|w| w[0].abs_diff(w[1]))
            .max()
            .unwrap_or(0);
        assert!(max_step >= 2500, "cliff step {max_step} dm");

        let spikes = generate(Kind::Spikes, 257, 257, 5);
        let w = 257usize;
        let isolated = (1..256)
            .flat_map(|r| (1..256).map(move |c| (c, r)))
            .any(|(c, r)| {
                let h = spikes.decimetres[r * w + c];
                [(c - 1, r), (c + 1, r), (c, r - 1), (c, r + 1)]
                    .iter()
                    .all(|&(x, y)| spikes.decimetres[y * w + x] + 900 < h)
            });
        assert!(isolated, "no one-sample spike");

        let terr = generate(Kind::Terraces, 129, 129, 5);
        let mut levels: Vec<u16> = terr.decimetres.clone();
        levels.sort_unstable();
        levels.dedup();
        assert!(
            levels.len() <= 9,
            "{} distinct terrace heights",
            levels.len()
        );
    }
}
