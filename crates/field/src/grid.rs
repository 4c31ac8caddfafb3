//! Grids of height samples: 16-bit quantized or f32, tiled, owned or memory-mapped.

use std::ops::Range;
use std::sync::Arc;

use memmap2::Mmap;
use rayon::prelude::{IndexedParallelIterator, ParallelIterator, ParallelSliceMut};

use crate::layout::TileLayout;

/// How samples are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleKind {
    /// 2 bytes a sample: `height = offset + scale * q` with `q` a `u16` (see [`Quant`]).
    /// Chosen when the source holds integers whose range fits 16 bits; exact for them.
    U16,
    /// 4 bytes a sample: the height itself. Chosen when the source needs it (fractional or
    /// wide-range float data, resampled grids).
    F32,
}

impl SampleKind {
    /// Bytes of one stored sample.
    pub fn bytes(self) -> usize {
        match self {
            SampleKind::U16 => 2,
            SampleKind::F32 => 4,
        }
    }
    /// Short name used in `info` and pack headers.
    pub fn name(self) -> &'static str {
        match self {
            SampleKind::U16 => "u16",
            SampleKind::F32 => "f32",
        }
    }
}

/// The affine map from a stored `u16` to a height in world units: `offset + scale * q`,
/// evaluated in f32 exactly as written (two roundings, no fused multiply-add), so that every
/// reader of a sample gets the same bits whatever the CPU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quant {
    /// World units per step of `q`. Positive.
    pub scale: f32,
    /// Height of `q = 0`.
    pub offset: f32,
}

impl Quant {
    /// The identity map (`q` is the height).
    pub const IDENTITY: Quant = Quant {
        scale: 1.0,
        offset: 0.0,
    };

    /// Height of stored value `q`.
    #[inline(always)]
    pub fn decode(self, q: u16) -> f32 {
        self.offset + self.scale * f32::from(q)
    }

    /// The smallest `q` whose height is at or above `h`, or `None` when even `u16::MAX` is
    /// below it. Used to store conservative bounds (pyramids, mipmaps) in 16 bits without
    /// ever rounding a bound down.
    pub fn encode_up(self, h: f32) -> Option<u16> {
        if h.is_nan() {
            return None;
        }
        let guess = ((f64::from(h) - f64::from(self.offset)) / f64::from(self.scale)).ceil();
        let mut q = guess.clamp(0.0, 65535.0) as u32;
        // The guess is computed in f64 but decode rounds in f32: step to the exact answer.
        while q > 0 && self.decode((q - 1) as u16) >= h {
            q -= 1;
        }
        while self.decode(q as u16) < h {
            if q == 65535 {
                return None;
            }
            q += 1;
        }
        Some(q as u16)
    }
}

/// A stored sample type: `u16` (quantized) or `f32`.
pub trait Sample: bytemuck::Pod + Copy + Send + Sync + PartialOrd + private::Sealed {
    /// Which kind this is.
    const KIND: SampleKind;
    /// Height in world units.
    fn decode(self, quant: Quant) -> f32;
}

impl Sample for u16 {
    const KIND: SampleKind = SampleKind::U16;
    #[inline(always)]
    fn decode(self, quant: Quant) -> f32 {
        quant.decode(self)
    }
}

impl Sample for f32 {
    const KIND: SampleKind = SampleKind::F32;
    #[inline(always)]
    fn decode(self, _quant: Quant) -> f32 {
        self
    }
}

mod private {
    pub trait Sealed {}
    impl Sealed for u16 {}
    impl Sealed for f32 {}
}

/// Sample memory: a vector, or a range of a memory-mapped pack file.
#[derive(Clone)]
pub(crate) enum Store<T: bytemuck::Pod> {
    Owned(Arc<Vec<T>>),
    Mapped { map: Arc<Mmap>, bytes: Range<usize> },
}

impl<T: bytemuck::Pod> Store<T> {
    #[inline]
    pub(crate) fn as_slice(&self) -> &[T] {
        match self {
            Store::Owned(v) => v.as_slice(),
            // The pack reader checked alignment and length when it made this store.
            Store::Mapped { map, bytes } => bytemuck::cast_slice(&map[bytes.clone()]),
        }
    }
}

#[derive(Clone)]
enum Data {
    U16 { store: Store<u16>, quant: Quant },
    F32 { store: Store<f32> },
}

/// Capacity to give a row-major `width x depth` buffer so that [`Grid::from_row_major_vec`]
/// can pad it for any tile shift without reallocating. Capacity beyond the length is never
/// touched, so it costs address space, not memory.
pub fn padded_capacity(width: u32, depth: u32) -> usize {
    let tile = 1usize << crate::layout::MAX_TILE_SHIFT;
    (width as usize).div_ceil(tile) * tile * (depth as usize).div_ceil(tile) * tile
}

/// A `width x depth` grid of heights (`h[row][col]`), stored as [`SampleKind`] in a
/// [`TileLayout`]. Cheap to clone (the samples are shared).
#[derive(Clone)]
pub struct Grid {
    width: u32,
    depth: u32,
    layout: TileLayout,
    data: Data,
}

impl std::fmt::Debug for Grid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Grid")
            .field("width", &self.width)
            .field("depth", &self.depth)
            .field("kind", &self.kind())
            .field("tile_shift", &self.layout.shift())
            .finish()
    }
}

/// Fills a tiled storage array in parallel, one tile row per task, calling `f(col, row)` for
/// every stored position (padding positions get their clamped in-grid neighbour).
fn fill_tiled<T, F>(width: u32, depth: u32, layout: &TileLayout, f: F) -> Vec<T>
where
    T: bytemuck::Pod + Send,
    F: Fn(u32, u32) -> T + Sync,
{
    assert!(width > 0 && depth > 0, "grids have at least one sample");
    let s = layout.shift();
    let per_tile = 1usize << (2 * s);
    let len = layout.storage_len();
    let tile_row_len = layout.tiles_x() as usize * per_tile;
    let mut out = vec![T::zeroed(); len];
    let m = (1u32 << s) - 1;
    out.par_chunks_mut(tile_row_len)
        .enumerate()
        .for_each(|(tz, chunk)| {
            let row0 = (tz as u32) << s;
            for (tx, tile) in chunk.chunks_exact_mut(per_tile).enumerate() {
                let col0 = (tx as u32) << s;
                for (within, v) in tile.iter_mut().enumerate() {
                    let within = within as u32;
                    let col = (col0 | (within & m)).min(width - 1);
                    let row = (row0 | (within >> s)).min(depth - 1);
                    *v = f(col, row);
                }
            }
        });
    out
}

impl Grid {
    /// A grid of samples of type `S`, `f(col, row)`, built in parallel; `quant` applies to
    /// `u16` samples and is ignored for `f32`.
    pub fn from_fn<S, F>(width: u32, depth: u32, shift: u32, quant: Quant, f: F) -> Grid
    where
        S: Sample,
        F: Fn(u32, u32) -> S + Sync,
    {
        let layout = TileLayout::new(width, depth, shift);
        let v: Vec<S> = fill_tiled(width, depth, &layout, f);
        Self::from_tiled_vec(width, depth, v, quant, shift)
    }

    /// A grid from row-major samples (`data[row * width + col]`), rearranged into tiles in
    /// place: no second full-size buffer, only `2^shift` rows of scratch. Give `data` a
    /// capacity of [`padded_capacity`] to avoid a reallocation when padding is added.
    ///
    /// # Panics
    /// If `data.len() != width * depth`.
    pub fn from_row_major_vec<S: Sample>(
        width: u32,
        depth: u32,
        mut data: Vec<S>,
        quant: Quant,
        shift: u32,
    ) -> Grid {
        let (w, d) = (width as usize, depth as usize);
        assert_eq!(data.len(), w * d);
        let layout = TileLayout::new(width, depth, shift);
        let t = 1usize << shift;
        let w_pad = layout.tiles_x() as usize * t;
        data.resize(layout.storage_len(), S::zeroed());
        if shift > 0 {
            let mut scratch: Vec<S> = Vec::with_capacity(t * w);
            // Tile row `tz` is written to [tz t w_pad, (tz+1) t w_pad), at or after where its
            // rows lie in row-major order; going backwards never overwrites rows not yet moved.
            for tz in (0..layout.tiles_z() as usize).rev() {
                let r0 = tz * t;
                let rows = t.min(d - r0);
                scratch.clear();
                scratch.extend_from_slice(&data[r0 * w..(r0 + rows) * w]);
                let block = &mut data[tz * t * w_pad..(tz + 1) * t * w_pad];
                for (tx, tile) in block.chunks_exact_mut(t * t).enumerate() {
                    let c0 = tx * t;
                    let full = (w - c0).min(t);
                    for (rr, out) in tile.chunks_exact_mut(t).enumerate() {
                        let src = &scratch[rr.min(rows - 1) * w + c0..][..full];
                        out[..full].copy_from_slice(src);
                        // Padding columns repeat the last sample of the row.
                        let last = src[full - 1];
                        out[full..].fill(last);
                    }
                }
            }
        }
        Self::from_tiled_vec(width, depth, data, quant, shift)
    }

    /// A grid from samples already in the tile layout of `shift`, padding included (as a pack
    /// stores them).
    ///
    /// # Panics
    /// If `data` does not hold the layout's storage length.
    pub fn from_tiled_vec<S: Sample>(
        width: u32,
        depth: u32,
        data: Vec<S>,
        quant: Quant,
        shift: u32,
    ) -> Grid {
        let layout = TileLayout::new(width, depth, shift);
        assert_eq!(data.len(), layout.storage_len());
        // `S` is u16 or f32 (sealed), matching `S::KIND`, so these casts are identities.
        let data = match S::KIND {
            SampleKind::U16 => Data::U16 {
                store: Store::Owned(Arc::new(bytemuck::allocation::cast_vec(data))),
                quant,
            },
            SampleKind::F32 => Data::F32 {
                store: Store::Owned(Arc::new(bytemuck::allocation::cast_vec(data))),
            },
        };
        Grid {
            width,
            depth,
            layout,
            data,
        }
    }

    /// A grid of `u16` samples, `q = f(col, row)`, built in parallel.
    pub fn from_fn_u16<F>(width: u32, depth: u32, shift: u32, quant: Quant, f: F) -> Grid
    where
        F: Fn(u32, u32) -> u16 + Sync,
    {
        Self::from_fn(width, depth, shift, quant, f)
    }

    /// A grid of `f32` samples, `h = f(col, row)`, built in parallel.
    pub fn from_fn_f32<F>(width: u32, depth: u32, shift: u32, f: F) -> Grid
    where
        F: Fn(u32, u32) -> f32 + Sync,
    {
        Self::from_fn(width, depth, shift, Quant::IDENTITY, f)
    }

    /// A grid from row-major `u16` values (`data[row * width + col]`).
    ///
    /// # Panics
    /// If `data.len() != width * depth`.
    pub fn from_row_major_u16(
        width: u32,
        depth: u32,
        data: &[u16],
        quant: Quant,
        shift: u32,
    ) -> Grid {
        assert_eq!(data.len(), width as usize * depth as usize);
        Self::from_fn_u16(width, depth, shift, quant, |c, r| {
            data[r as usize * width as usize + c as usize]
        })
    }

    /// A grid from row-major `f32` heights (`data[row * width + col]`).
    ///
    /// # Panics
    /// If `data.len() != width * depth`.
    pub fn from_row_major_f32(width: u32, depth: u32, data: &[f32], shift: u32) -> Grid {
        assert_eq!(data.len(), width as usize * depth as usize);
        Self::from_fn_f32(width, depth, shift, |c, r| {
            data[r as usize * width as usize + c as usize]
        })
    }

    /// Wraps a range of a mapped file. The caller (the pack reader) has checked that the range
    /// lies in the map, is aligned for the sample type and is `layout.storage_len()` long.
    pub(crate) fn from_mapped(
        width: u32,
        depth: u32,
        layout: TileLayout,
        kind: SampleKind,
        quant: Quant,
        map: Arc<Mmap>,
        bytes: Range<usize>,
    ) -> Grid {
        debug_assert_eq!(bytes.len(), layout.storage_len() * kind.bytes());
        let data = match kind {
            SampleKind::U16 => Data::U16 {
                store: Store::Mapped { map, bytes },
                quant,
            },
            SampleKind::F32 => Data::F32 {
                store: Store::Mapped { map, bytes },
            },
        };
        Grid {
            width,
            depth,
            layout,
            data,
        }
    }

    /// Number of columns.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Number of rows.
    pub fn depth(&self) -> u32 {
        self.depth
    }
    /// Memory layout of the samples.
    pub fn layout(&self) -> TileLayout {
        self.layout
    }
    /// Storage type of the samples.
    pub fn kind(&self) -> SampleKind {
        match self.data {
            Data::U16 { .. } => SampleKind::U16,
            Data::F32 { .. } => SampleKind::F32,
        }
    }
    /// The quantization of `u16` grids ([`Quant::IDENTITY`] for `f32` grids).
    pub fn quant(&self) -> Quant {
        match self.data {
            Data::U16 { quant, .. } => quant,
            Data::F32 { .. } => Quant::IDENTITY,
        }
    }

    /// Bytes of sample storage (padding included).
    pub fn storage_bytes(&self) -> usize {
        self.layout.storage_len() * self.kind().bytes()
    }

    /// The stored bytes, as written to a pack (little-endian samples in layout order).
    pub fn as_bytes(&self) -> &[u8] {
        match &self.data {
            Data::U16 { store, .. } => bytemuck::cast_slice(store.as_slice()),
            Data::F32 { store } => bytemuck::cast_slice(store.as_slice()),
        }
    }

    /// A typed view for hot loops: match on it once, then call the inlined accessors.
    pub fn view(&self) -> GridView<'_> {
        match &self.data {
            Data::U16 { store, quant } => {
                GridView::U16(TypedView::new(self, store.as_slice(), *quant))
            }
            Data::F32 { store } => {
                GridView::F32(TypedView::new(self, store.as_slice(), Quant::IDENTITY))
            }
        }
    }

    /// The samples as a [`TypedView`] of `S`, or `None` when the grid stores another type.
    pub fn typed<S: Sample>(&self) -> Option<TypedView<'_, S>> {
        match (&self.data, S::KIND) {
            (Data::U16 { store, quant }, SampleKind::U16) => Some(TypedView::new(
                self,
                bytemuck::cast_slice(store.as_slice()),
                *quant,
            )),
            (Data::F32 { store }, SampleKind::F32) => Some(TypedView::new(
                self,
                bytemuck::cast_slice(store.as_slice()),
                Quant::IDENTITY,
            )),
            _ => None,
        }
    }

    /// Height at `(col, row)`. Convenient but dispatches per call: use [`Grid::view`] in loops.
    ///
    /// # Panics
    /// If `(col, row)` is outside the grid.
    pub fn get(&self, col: u32, row: u32) -> f32 {
        match self.view() {
            GridView::U16(v) => v.get(col, row),
            GridView::F32(v) => v.get(col, row),
        }
    }

    /// Stored `u16` at `(col, row)`, or `None` for `f32` grids.
    pub fn get_u16(&self, col: u32, row: u32) -> Option<u16> {
        match self.view() {
            GridView::U16(v) => Some(v.raw(col, row)),
            GridView::F32(_) => None,
        }
    }

    /// All heights in row-major order (for tests, export and small grids).
    pub fn to_row_major_f32(&self) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.width as usize * self.depth as usize);
        for row in 0..self.depth {
            for col in 0..self.width {
                out.push(self.get(col, row));
            }
        }
        out
    }

    /// Lowest and highest height.
    pub fn min_max(&self) -> (f32, f32) {
        use rayon::prelude::IntoParallelIterator;
        let (w, d) = (self.width, self.depth);
        let view = self.view();
        (0..d)
            .into_par_iter()
            .map(|row| {
                let mut lo = f32::INFINITY;
                let mut hi = f32::NEG_INFINITY;
                for col in 0..w {
                    let h = match &view {
                        GridView::U16(v) => v.get(col, row),
                        GridView::F32(v) => v.get(col, row),
                    };
                    lo = lo.min(h);
                    hi = hi.max(h);
                }
                (lo, hi)
            })
            .reduce(
                || (f32::INFINITY, f32::NEG_INFINITY),
                |a, b| (a.0.min(b.0), a.1.max(b.1)),
            )
    }
}

/// A borrowed grid of known sample type.
#[derive(Clone, Copy)]
pub enum GridView<'a> {
    /// Quantized samples.
    U16(TypedView<'a, u16>),
    /// Float samples.
    F32(TypedView<'a, f32>),
}

/// Borrowed samples of one type with inlined accessors; the layout is hidden behind
/// [`TypedView::get`] and [`TypedView::cell_corners`].
#[derive(Clone, Copy)]
pub struct TypedView<'a, S> {
    data: &'a [S],
    layout: TileLayout,
    quant: Quant,
    width: u32,
    depth: u32,
}

impl<'a, S: Sample> TypedView<'a, S> {
    fn new(grid: &Grid, data: &'a [S], quant: Quant) -> Self {
        debug_assert_eq!(data.len(), grid.layout.storage_len());
        TypedView {
            data,
            layout: grid.layout,
            quant,
            width: grid.width,
            depth: grid.depth,
        }
    }
    /// Number of columns.
    #[inline(always)]
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Number of rows.
    #[inline(always)]
    pub fn depth(&self) -> u32 {
        self.depth
    }
    /// The quantization.
    #[inline(always)]
    pub fn quant(&self) -> Quant {
        self.quant
    }
    /// The stored samples in layout order, padding included (`layout().storage_len()` of
    /// them): for kernels that compute [`TileLayout::index`] themselves (SIMD gathers).
    #[inline(always)]
    pub fn storage(&self) -> &'a [S] {
        self.data
    }
    /// The storage layout.
    #[inline(always)]
    pub fn layout(&self) -> TileLayout {
        self.layout
    }
    /// Stored sample at `(col, row)`.
    #[inline(always)]
    pub fn raw(&self, col: u32, row: u32) -> S {
        debug_assert!(col < self.width && row < self.depth);
        self.data[self.layout.index(col, row)]
    }
    /// Height at `(col, row)`.
    #[inline(always)]
    pub fn get(&self, col: u32, row: u32) -> f32 {
        self.raw(col, row).decode(self.quant)
    }
    /// Heights of row `row` into `out` (`out.len() == width`), a tile's run at a time.
    ///
    /// # Panics
    /// If `row` is outside the grid or `out` has the wrong length.
    pub fn read_row(&self, row: u32, out: &mut [f32]) {
        assert!(row < self.depth && out.len() == self.width as usize);
        let t = 1usize << self.layout.shift();
        for (k, chunk) in out.chunks_mut(t).enumerate() {
            let start = self.layout.index((k * t) as u32, row);
            let n = chunk.len();
            for (o, s) in chunk.iter_mut().zip(&self.data[start..start + n]) {
                *o = s.decode(self.quant);
            }
        }
    }

    /// Heights at the corners of cell `(col, row)`: `[h(c,r), h(c+1,r), h(c,r+1), h(c+1,r+1)]`.
    #[inline(always)]
    pub fn cell_corners(&self, col: u32, row: u32) -> [f32; 4] {
        [
            self.get(col, row),
            self.get(col + 1, row),
            self.get(col, row + 1),
            self.get(col + 1, row + 1),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_place_tiling_matches_the_parallel_fill() {
        for &(w, d) in &[
            (1, 1),
            (1, 9),
            (9, 1),
            (16, 16),
            (17, 33),
            (40, 7),
            (100, 64),
        ] {
            let v: Vec<u16> = (0..w * d).map(|i| (i * 37 % 65521) as u16).collect();
            for shift in 0..6 {
                let a = Grid::from_row_major_u16(w, d, &v, Quant::IDENTITY, shift);
                let b = Grid::from_row_major_vec(w, d, v.clone(), Quant::IDENTITY, shift);
                assert_eq!(a.as_bytes(), b.as_bytes(), "{w}x{d} shift {shift}");
            }
        }
    }

    #[test]
    fn encode_up_never_rounds_down() {
        let q = Quant {
            scale: 0.1,
            offset: -12.3,
        };
        for h in [-12.3f32, -12.25, 0.0, 0.05, 100.0, 6541.2] {
            let x = q.encode_up(h).unwrap();
            assert!(q.decode(x) >= h && (x == 0 || q.decode(x - 1) < h), "{h}");
        }
        assert_eq!(q.encode_up(1e6), None);
        assert_eq!(q.encode_up(-1e6), Some(0));
    }
}
