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

pub use write::{write_png16, write_png16_rows, write_raw_f32, write_raw_f32_rows};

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

impl Terrain {
    /// This terrain repeated over `width x depth` samples (sample `(c, r)` is this one's
    /// `(c mod width, r mod depth)`): fields far larger than the synthesis, as rough at their
    /// far end as near the corner (the world-scale tests' long strips).
    pub fn tiled(&self, width: u32, depth: u32) -> Terrain {
        let mut decimetres = Vec::with_capacity(width as usize * depth as usize);
        for r in 0..depth {
            let row = (r % self.depth) as usize * self.width as usize;
            decimetres.extend((0..width).map(|c| self.decimetres[row + (c % self.width) as usize]));
        }
        Terrain {
            width,
            depth,
            decimetres,
        }
    }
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

/// Levels of refinement from the 5 x 5 lattice to cover `w x d` (the side goes n -> 2n - 1),
/// and each level's noise amplitude.
fn fbm_levels(w: u32, d: u32, hurst: f32) -> Vec<f32> {
    let target = w.max(d);
    let mut n = 5u32;
    let mut amps = Vec::new();
    let mut amp = 1.0f32;
    while n < target {
        n = 2 * n - 1;
        amp *= 0.5f32.powf(hurst);
        amps.push(amp);
    }
    amps
}

/// Side of fBm level `level` (level 0 is the 5 x 5 lattice).
fn fbm_side(level: usize) -> u32 {
    (4u32 << level) + 1
}

/// The 5 x 5 lattice fBm starts from.
fn fbm_base(seed: u64) -> Vec<f32> {
    (0..25).map(|i| unit(hash(seed, 0, i % 5, i / 5))).collect()
}

/// Row `r2` of level `level` (side `2 side - 1`) from the level below, `get(c, r)` reading it
/// (clamped to its `side`): interpolate along rows on even rows, then along columns, then add
/// noise of amplitude `amp`.
fn refine_row(
    get: &impl Fn(i64, i64) -> f32,
    level: u32,
    seed: u64,
    amp: f32,
    r2: usize,
    row: &mut [f32],
) {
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
}

/// fBm in roughly [-1, 1] on a `w x d` grid (row-major), roughness `h` (Hurst exponent).
fn fbm(w: u32, d: u32, seed: u64, hurst: f32) -> Vec<f32> {
    let amps = fbm_levels(w, d, hurst);
    let mut cur = fbm_base(seed);
    let mut side = 5u32;
    for (k, &amp) in amps.iter().enumerate() {
        let ns = 2 * side - 1;
        let s = side as usize;
        let prev = &cur;
        let get = |c: i64, r: i64| -> f32 {
            let c = c.clamp(0, i64::from(side) - 1) as usize;
            let r = r.clamp(0, i64::from(side) - 1) as usize;
            prev[r * s + c]
        };
        let mut next = vec![0f32; ns as usize * ns as usize];
        next.par_chunks_mut(ns as usize)
            .enumerate()
            .for_each(|(r2, row)| refine_row(&get, k as u32 + 1, seed, amp, r2, row));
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

/// fBm a band of rows at a time: the coarse levels are kept whole (up to `keep` bytes), the
/// finer ones computed for each band from the band of the level below it that they read.
/// Gives exactly [`fbm`]'s values.
struct FbmRows {
    w: u32,
    seed: u64,
    amps: Vec<f32>,
    /// The finest level kept whole, and its samples.
    kept: usize,
    coarse: Vec<f32>,
}

impl FbmRows {
    fn new(w: u32, d: u32, seed: u64, hurst: f32, keep: u64) -> FbmRows {
        let amps = fbm_levels(w, d, hurst);
        let mut kept = 0;
        while kept < amps.len() && u64::from(fbm_side(kept + 1)).pow(2) * 4 <= keep {
            kept += 1;
        }
        let mut f = FbmRows {
            w,
            seed,
            amps,
            kept: 0,
            coarse: fbm_base(seed),
        };
        if kept > 0 {
            let side = fbm_side(kept);
            f.coarse = f.rows(kept, 0, side);
        }
        f.kept = kept;
        f
    }

    /// Rows `a..b` of `level`, its full side wide.
    fn rows(&self, level: usize, a: u32, b: u32) -> Vec<f32> {
        let side = fbm_side(level);
        if level <= self.kept {
            let s = side as usize;
            if level == self.kept {
                return self.coarse[a as usize * s..b as usize * s].to_vec();
            }
        }
        let ps = fbm_side(level - 1);
        // Rows of the level below that rows a..b read (see refine_row), clamped.
        let pa = (i64::from(a / 2) - 1).max(0) as u32;
        let pb = ((b - 1) / 2 + 3).min(ps);
        let prev = self.rows(level - 1, pa, pb);
        let s = ps as usize;
        let get = |c: i64, r: i64| -> f32 {
            let c = c.clamp(0, i64::from(ps) - 1) as usize;
            let r = r.clamp(0, i64::from(ps) - 1) as u32;
            prev[(r - pa) as usize * s + c]
        };
        let mut out = vec![0f32; (b - a) as usize * side as usize];
        let amp = self.amps[level - 1];
        out.par_chunks_mut(side as usize)
            .enumerate()
            .for_each(|(k, row)| {
                refine_row(&get, level as u32, self.seed, amp, a as usize + k, row)
            });
        out
    }

    /// Rows `a..b` of the field, cropped to its width.
    fn field_rows(&self, a: u32, b: u32) -> Vec<f32> {
        let level = self.amps.len();
        let rows = self.rows(level, a, b);
        let s = fbm_side(level) as usize;
        rows.chunks_exact(s)
            .flat_map(|r| r[..self.w as usize].iter().copied())
            .collect()
    }
}

/// `(lo, span)` to normalise fBm values to [0, 1], as the in-memory generator does.
fn range_to_norm(lo: f32, hi: f32) -> (f32, f32) {
    (lo, (hi - lo).max(1e-6))
}

/// The fBm fields each kind is made of, and their roughness.
fn fields_of(kind: Kind, seed: u64) -> Vec<(u64, f32)> {
    match kind {
        Kind::Flat => vec![],
        Kind::Fbm | Kind::Ridged | Kind::Terraces => vec![(seed, 0.8)],
        Kind::Cliffs => vec![(seed, 0.9), (seed ^ 0xC11F, 1.4)],
        Kind::Spikes => vec![(seed, 1.0)],
    }
}

/// Mountains do not grow with the map: relief is a fifth of the extent, at most 4 km.
fn relief_dm(width: u32, depth: u32) -> f32 {
    let extent_m = CELL_METRES * f64::from(width.max(depth));
    ((0.2 * extent_m).min(4000.0) / Z_SCALE) as f32
}

/// Sample `(c, r)` of a terrain of `kind` from its normalised fields `u` (in [0, 1]).
#[inline]
fn sample(kind: Kind, u: &[f32], c: u32, r: u32, seed: u64, relief_dm: f32) -> u16 {
    let to_dm = |x: f32| x.clamp(0.0, 65535.0).round() as u16;
    match kind {
        Kind::Flat => 1000,
        Kind::Fbm => to_dm(200.0 + u[0] * relief_dm),
        Kind::Ridged => to_dm(200.0 + (1.0 - (2.0 * u[0] - 1.0).abs()) * relief_dm),
        Kind::Terraces => {
            // Eight plateaus: flat tops, vertical risers between them.
            let step = relief_dm / 8.0;
            to_dm(200.0 + ((u[0] * relief_dm) / step).floor() * step)
        }
        Kind::Cliffs => {
            // Steps of 300 m where the smooth field crosses each fifth of its range.
            to_dm(200.0 + u[0] * relief_dm * 0.5 + (u[1] * 5.0).floor().min(4.0) * 3000.0)
        }
        Kind::Spikes => {
            let ground = 200.0 + u[0] * relief_dm * 0.1;
            // About one sample in 2000 is a spike of 100 to 500 m.
            let h = hash(seed ^ 0x5B1C, 99, c, r);
            if h.is_multiple_of(2000) {
                to_dm(ground + 1000.0 + (h >> 48) as f32 / 65536.0 * 4000.0)
            } else {
                to_dm(ground)
            }
        }
    }
}

/// Generates a `width x depth` terrain of `kind` from `seed`.
///
/// # Panics
/// If a side is zero.
pub fn generate(kind: Kind, width: u32, depth: u32, seed: u64) -> Terrain {
    assert!(width > 0 && depth > 0, "terrain sides must be positive");
    let relief = relief_dm(width, depth);
    let fields: Vec<Vec<f32>> = fields_of(kind, seed)
        .into_iter()
        .map(|(s, h)| {
            let mut v = fbm(width, depth, s, h);
            let (lo, hi) = v
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            let (lo, span) = range_to_norm(lo, hi);
            v.par_iter_mut().for_each(|x| *x = (*x - lo) / span);
            v
        })
        .collect();
    let w = width as usize;
    let decimetres = (0..w * depth as usize)
        .into_par_iter()
        .map(|i| {
            let mut u = [0f32; 2];
            for (x, f) in u.iter_mut().zip(&fields) {
                *x = f[i];
            }
            sample(kind, &u, (i % w) as u32, (i / w) as u32, seed, relief)
        })
        .collect();
    Terrain {
        width,
        depth,
        decimetres,
    }
}

/// Bytes of coarse fBm levels [`TerrainRows`] keeps whole.
const KEEP_BYTES: u64 = 256 << 20;

/// A terrain generated a band of rows at a time, in memory independent of its size (the
/// coarse levels of its fields, a quarter GiB at most, and one band): the same heights as
/// [`generate`], for fields too large to hold. Opening it runs the fields once to find their
/// ranges (they are normalised); the rows then come from a second run.
#[derive(Clone)]
pub struct TerrainRows {
    kind: Kind,
    width: u32,
    depth: u32,
    seed: u64,
    relief: f32,
    /// Each field with its normalisation, shared by the clones [`TerrainRows::restart`] makes.
    fields: std::sync::Arc<Vec<(FbmRows, (f32, f32))>>,
    next: u32,
    info: hc_dem::SourceInfo,
}

/// Rows [`TerrainRows`] computes together.
pub const BAND_ROWS: u32 = 256;

impl TerrainRows {
    /// Opens `kind` at `width x depth` from `seed` (described as `source` in reports).
    ///
    /// # Panics
    /// If a side is zero.
    pub fn new(kind: Kind, width: u32, depth: u32, seed: u64, source: String) -> TerrainRows {
        Self::with_keep(kind, width, depth, seed, source, KEEP_BYTES)
    }

    fn with_keep(
        kind: Kind,
        width: u32,
        depth: u32,
        seed: u64,
        source: String,
        keep: u64,
    ) -> TerrainRows {
        assert!(width > 0 && depth > 0, "terrain sides must be positive");
        let fields = fields_of(kind, seed)
            .into_iter()
            .map(|(s, h)| {
                let f = FbmRows::new(width, depth, s, h, keep);
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                let mut a = 0;
                while a < depth {
                    let b = (a + BAND_ROWS).min(depth);
                    for x in f.field_rows(a, b) {
                        lo = lo.min(x);
                        hi = hi.max(x);
                    }
                    a = b;
                }
                (f, range_to_norm(lo, hi))
            })
            .collect::<Vec<_>>()
            .into();
        TerrainRows {
            kind,
            width,
            depth,
            seed,
            relief: relief_dm(width, depth),
            fields,
            next: 0,
            info: hc_dem::SourceInfo {
                width,
                depth,
                base: Some(0),
                has_nodata: false,
                spacing: hc_dem::Spacing::Unknown,
                source,
                georef: None,
            },
        }
    }

    /// The same terrain from its first row again, without finding the ranges again.
    pub fn restart(&self) -> TerrainRows {
        TerrainRows {
            next: 0,
            ..self.clone()
        }
    }

    /// Appends the next `n` rows (decimetres, row-major) to `out`.
    ///
    /// # Panics
    /// Past the last row.
    pub fn next_rows(&mut self, n: u32, out: &mut Vec<u16>) {
        assert!(self.next + n <= self.depth, "reading past the last row");
        let (a, b) = (self.next, self.next + n);
        let fields: Vec<Vec<f32>> = self
            .fields
            .iter()
            .map(|(f, (lo, span))| {
                let mut v = f.field_rows(a, b);
                v.par_iter_mut().for_each(|x| *x = (*x - lo) / span);
                v
            })
            .collect();
        let w = self.width as usize;
        let (kind, seed, relief) = (self.kind, self.seed, self.relief);
        let start = out.len();
        out.resize(start + n as usize * w, 0);
        out[start..].par_iter_mut().enumerate().for_each(|(i, o)| {
            let mut u = [0f32; 2];
            for (x, f) in u.iter_mut().zip(&fields) {
                *x = f[i];
            }
            *o = sample(kind, &u, (i % w) as u32, a + (i / w) as u32, seed, relief);
        });
        self.next = b;
    }
}

impl hc_dem::RowReader for TerrainRows {
    fn info(&self) -> &hc_dem::SourceInfo {
        &self.info
    }
    fn read_rows(&mut self, n: u32, out: &mut hc_dem::RowBuf) -> hc_field::Result<()> {
        let hc_dem::RowValues::Int(q) = &mut out.values else {
            unreachable!("a terrain's rows are integers")
        };
        let mut done = 0;
        while done < n {
            let k = BAND_ROWS.min(n - done);
            self.next_rows(k, q);
            done += k;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiled_repeats_every_sample() {
        let t = generate(Kind::Spikes, 5, 3, 2);
        let big = t.tiled(12, 7);
        assert_eq!((big.width, big.depth, big.decimetres.len()), (12, 7, 84));
        for r in 0..7 {
            for c in 0..12 {
                assert_eq!(
                    big.decimetres[(r * 12 + c) as usize],
                    t.decimetres[((r % 3) * 5 + c % 5) as usize],
                    "({c}, {r})"
                );
            }
        }
        assert_eq!(t.tiled(5, 3), t);
    }

    #[test]
    fn streamed_rows_are_the_whole_terrain() {
        // Small fields keep every level; a tiny budget makes every level stream.
        for kind in Kind::ALL {
            for (w, d) in [(37, 20), (130, 257), (300, 9)] {
                let whole = generate(kind, w, d, 11);
                for keep in [0, 1 << 30] {
                    let mut t = TerrainRows::with_keep(kind, w, d, 11, String::new(), keep);
                    let mut rows = Vec::new();
                    let mut r = 0;
                    while r < d {
                        let n = 7.min(d - r);
                        t.next_rows(n, &mut rows);
                        r += n;
                    }
                    assert_eq!(rows, whole.decimetres, "{kind:?} {w}x{d} keep {keep}");
                }
            }
        }
    }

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
