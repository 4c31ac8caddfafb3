//! `prep` in memory bounded by a budget, whatever the size of the field: the DEM is read a band
//! of rows at a time ([`hc_dem::StreamedImport`]), the heights written to the pack in tile
//! rows as they come, then each level of the max pyramid and of the cell mipmap built a band at
//! a time from the level below it, read back from the pack being written. Every level uses the
//! in-memory builders' kernels ([`crate::pyramid`], [`crate::mipmap`]) on the same rows, so the
//! pack is byte for byte the one [`crate::prepare`] writes (`tests/stream.rs` checks that over
//! sizes, bands, sample kinds and voids).
//!
//! Memory: the import's windows (about half the budget when the source has voids), then one
//! band of the level being built and of the level below it (a quarter of the budget each at
//! most). The baked extras (shadows, normals, TINs) need the whole field: they are built, as
//! in memory, from the heights read back, when the budget holds them, and refused otherwise.

use std::path::Path;
use std::time::Instant;

use hc_dem::{StoredRows, StreamedImport};
use hc_field::pack::format::{SectionEntry, SectionKind};
use hc_field::pack::{
    grid_section, normals_section, shadow_section, texture_sections, tin_sections,
};
use hc_field::{
    FieldError, Grid, HeightField, PackMeta, PackWriter, Quant, Sample, SampleKind, mipmap_sizes,
    pyramid_sizes,
};
use indicatif::ProgressBar;
use rayon::prelude::{
    IndexedParallelIterator, IntoParallelIterator, ParallelIterator, ParallelSliceMut,
};

use crate::mipmap::{mip_cell, mip_rows};
use crate::pyramid::{LEVEL_ONE_CHUNK, Rows, level_one_chunk, max_3x3, rows_3x3};
use crate::{Bake, PrepOptions, PrepReport};

/// Bytes the extras need per sample besides the heights, roughly, to refuse them early.
fn extras_bytes_per_sample(bake: &Bake) -> u64 {
    u64::from(bake.shadows.is_some()) * 5
        + u64::from(bake.normals) * 8
        + if bake.tins.is_empty() { 0 } else { 24 }
}

/// Streamed `prep` of `input` into `output` within about `budget` bytes; `band` fixes the rows
/// of a band (rounded to whole tile rows) instead of deriving them from the budget (tests).
pub fn prepare_streamed(
    input: &Path,
    output: &Path,
    opts: &PrepOptions,
    budget: u64,
    band: Option<u32>,
) -> Result<PrepReport, FieldError> {
    let tile = hc_dem::MosaicTile {
        path: input.to_path_buf(),
        at: None,
    };
    // A mosaic of one tile without a place is that file.
    prepare_streamed_tiles(&[tile], output, opts, budget, band)
}

/// [`prepare_streamed`] of a mosaic of tiles ([`hc_dem::open_mosaic`]; one tile without a
/// place is that file).
pub fn prepare_streamed_tiles(
    tiles: &[hc_dem::MosaicTile],
    output: &Path,
    opts: &PrepOptions,
    budget: u64,
    band: Option<u32>,
) -> Result<PrepReport, FieldError> {
    let t = Instant::now();
    let first = tiles.first().map_or(Path::new("."), |t| t.path.as_path());
    let open = |_: &Path, o: &hc_dem::ImportOptions| hc_dem::open_mosaic(tiles, o);
    let import = StreamedImport::open_with(first, &opts.import, budget, &open)?;
    prepare_from(import, t, output, opts, budget, band)
}

/// [`prepare_streamed`] from an opened import (of any [`hc_dem::RowReader`]: a file, a
/// generator, a mosaic); `t` is when opening it began. `opts.import` must be the options it was
/// opened with.
pub fn prepare_from(
    mut import: StreamedImport,
    t: Instant,
    output: &Path,
    opts: &PrepOptions,
    budget: u64,
    band: Option<u32>,
) -> Result<PrepReport, FieldError> {
    let input = import.path().to_path_buf();
    let input = input.as_path();
    let (w, d) = (import.width(), import.depth());
    let shift = opts.import.tile_shift;
    let (kind, quant) = (import.kind(), import.quant());
    let samples = u64::from(w) * u64::from(d);
    let bake = Bake {
        shadows: opts.bake_shadows,
        normals: opts.bake_normals,
        tins: opts.tins.clone(),
    };
    let extras = extras_bytes_per_sample(&bake);
    if extras > 0 {
        let need = samples * (extras + kind.bytes() as u64);
        if need > budget {
            return Err(FieldError::unsupported(
                input,
                format!(
                    "baking shadows, normals or TINs needs the whole {w} x {d} field in memory, about {} MiB, over the --memory budget of {} MiB: raise --memory or leave them out",
                    need >> 20,
                    budget >> 20
                ),
            ));
        }
    }
    let mut stages = vec![("scan", t.elapsed())];
    let (texture, tex_report) = crate::load_texture(opts, (w, d), &mut stages)?;
    let pyr = pyramid_sizes(w, d);
    let mip = mipmap_sizes(w, d);
    let count = 1
        + pyr.len()
        + mip.len()
        + texture.as_ref().map_or(0, |t| t.levels().len())
        + usize::from(bake.shadows.is_some())
        + usize::from(bake.normals)
        + bake.tins.len();
    let mut out = PackWriter::create(output, count)?;
    let unit = (1u32 << shift).max(LEVEL_ONE_CHUNK);
    let bands = Bands {
        budget,
        fixed: band,
        unit,
    };
    let bar = ProgressBar::hidden();

    // Heights, a band at a time as the import gives them.
    let t = Instant::now();
    let heights = grid_section(SectionKind::Heights, 0, (w, d), kind, quant, shift);
    out.begin(heights.clone())?;
    let rows = bands.rows(d, u64::from(w) * 12);
    let (mut s16, mut s32) = (
        TileSink::<u16>::new(w, d, shift),
        TileSink::<f32>::new(w, d, shift),
    );
    let mut buf = StoredRows::new(kind);
    while import.rows_read() < d {
        let n = rows.min(d - import.rows_read());
        buf.clear();
        import.read_rows(n, &mut buf)?;
        match &buf {
            StoredRows::U16(v) => s16.push(&mut out, v)?,
            StoredRows::F32(v) => s32.push(&mut out, v)?,
        }
    }
    let heights = out.end().clone();
    stages.push(("heights", t.elapsed()));
    let source = format!(
        "{} ({}); cell {}; z-scale {}",
        input
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        import.report().source,
        import.cell(),
        opts.import.z_scale
    );
    let (h_min, h_max) = import.height_range();
    let cell = import.cell();

    // The max pyramid: level 1 from the lifted heights, each next level the 3x3 max.
    let t = Instant::now();
    write_pyramid(&mut out, &heights, &pyr, &bands, &bar)?;
    stages.push(("pyramid", t.elapsed()));

    // The cell mipmap: level 1 from the heights, each next level the 2x2 max.
    let t = Instant::now();
    write_mipmap(&mut out, &heights, &mip, &bands)?;
    stages.push(("mipmap", t.elapsed()));

    if let Some(tex) = &texture {
        for (e, bytes) in texture_sections(tex) {
            out.section(e, bytes)?;
        }
    }
    let tins_report = if extras > 0 {
        write_extras(&mut out, &heights, (w, d), cell, &bake, &mut stages)?
    } else {
        Vec::new()
    };
    let t = Instant::now();
    let pack_bytes = out.finish(PackMeta {
        width: w,
        depth: d,
        cell,
        h_min,
        h_max,
        source,
    })?;
    stages.push(("finish", t.elapsed()));
    Ok(PrepReport {
        import: Some(import.report().clone()),
        texture: tex_report,
        pyramid_levels: pyr.len(),
        mipmap_levels: mip.len(),
        tins: tins_report,
        pack_bytes,
        stages,
    })
}

/// Bytes of a band at most, whatever the budget.
const MAX_BAND_BYTES: u64 = 64 << 20;

/// How many rows a band holds.
struct Bands {
    budget: u64,
    fixed: Option<u32>,
    /// Bands are whole multiples of this (tile rows, level-1 chunks).
    unit: u32,
}

impl Bands {
    /// Rows of a band of a `depth`-row level whose rows cost `row_bytes` each while built.
    fn rows(&self, depth: u32, row_bytes: u64) -> u32 {
        let n = match self.fixed {
            Some(n) => u64::from(n),
            // A quarter of the budget, and no more than a band that stays in the caches'
            // reach: larger bands measured slower (16384^2: 19 s at 3 GiB bands, 12 s at 64 MiB).
            None => (self.budget / 4).min(MAX_BAND_BYTES) / row_bytes.max(1),
        };
        let n = n.min(u64::from(u32::MAX)) as u32;
        let n = (n / self.unit).max(1) * self.unit;
        n.min(depth.div_ceil(self.unit) * self.unit)
    }
}

/// Rows of a level, row-major, from row `r0`.
struct Band<S> {
    rows: Vec<S>,
    r0: u32,
    w: u32,
}

impl<S: Copy> Band<S> {
    #[inline(always)]
    fn get(&self, c: u32, r: u32) -> S {
        self.rows[(r - self.r0) as usize * self.w as usize + c as usize]
    }
}

enum BandRef<'a> {
    U16(&'a Band<u16>),
    F32(&'a Band<f32>),
}

#[derive(Clone, Copy)]
enum Cell {
    U16(u16),
    F32(f32),
}

/// Rows `r0 ..= r1` of a grid section already written, row-major, as stored.
fn read_rows<S: Sample>(
    out: &PackWriter,
    e: &SectionEntry,
    r0: u32,
    r1: u32,
) -> Result<Band<S>, FieldError> {
    let shift = u32::from(e.tile_shift);
    let t = 1usize << shift;
    let layout = hc_field::TileLayout::new(e.width, e.depth, shift);
    let tiles_x = layout.tiles_x() as usize;
    let w = e.width as usize;
    let size = size_of::<S>();
    let tile_row = tiles_x * t * t;
    let mut rows = vec![S::zeroed(); (r1 - r0 + 1) as usize * w];
    let mut tiles = vec![S::zeroed(); tile_row];
    for tr in (r0 as usize >> shift)..=(r1 as usize >> shift) {
        out.read_at(
            e.offset + (tr * tile_row * size) as u64,
            bytemuck::cast_slice_mut(&mut tiles),
        )?;
        for rr in 0..t {
            let r = tr * t + rr;
            if r < r0 as usize || r > r1 as usize {
                continue;
            }
            let dst = &mut rows[(r - r0 as usize) * w..][..w];
            for (tx, chunk) in dst.chunks_mut(t).enumerate() {
                let n = chunk.len();
                chunk.copy_from_slice(&tiles[tx * t * t + rr * t..][..n]);
            }
        }
    }
    Ok(Band {
        rows,
        r0,
        w: e.width,
    })
}

/// A whole grid section, as stored (tiles and padding).
fn read_section<S: Sample>(out: &PackWriter, e: &SectionEntry) -> Result<Vec<S>, FieldError> {
    let mut v = vec![S::zeroed(); e.length as usize / size_of::<S>()];
    out.read_at(e.offset, bytemuck::cast_slice_mut(&mut v))?;
    Ok(v)
}

/// Turns row-major rows into tile rows and appends them to the open section; the last tile row
/// is padded as [`Grid`] pads (columns repeat the row's last sample, rows the field's last row).
struct TileSink<S> {
    w: u32,
    d: u32,
    shift: u32,
    pending: Vec<S>,
    rows_done: u32,
}

impl<S: Sample> TileSink<S> {
    fn new(w: u32, d: u32, shift: u32) -> Self {
        TileSink {
            w,
            d,
            shift,
            pending: Vec::new(),
            rows_done: 0,
        }
    }

    fn push(&mut self, out: &mut PackWriter, rows: &[S]) -> Result<(), FieldError> {
        let (w, t) = (self.w as usize, 1usize << self.shift);
        self.pending.extend_from_slice(rows);
        self.rows_done += (rows.len() / w) as u32;
        let complete = self.rows_done == self.d;
        if complete && !self.pending.len().is_multiple_of(t * w) {
            let last = self.pending[self.pending.len() - w..].to_vec();
            while !self.pending.len().is_multiple_of(t * w) {
                self.pending.extend_from_slice(&last);
            }
        }
        let full = self.pending.len() / (t * w);
        if full == 0 {
            return Ok(());
        }
        let tiles_x = w.div_ceil(t);
        let mut tiled = vec![S::zeroed(); full * tiles_x * t * t];
        tiled
            .par_chunks_mut(tiles_x * t * t)
            .enumerate()
            .for_each(|(k, tile_row)| {
                let src = &self.pending[k * t * w..][..t * w];
                for (tx, tile) in tile_row.chunks_exact_mut(t * t).enumerate() {
                    let c0 = tx * t;
                    let n = (w - c0).min(t);
                    for (rr, line) in tile.chunks_exact_mut(t).enumerate() {
                        let row = &src[rr * w + c0..][..n];
                        line[..n].copy_from_slice(row);
                        line[n..].fill(row[n - 1]);
                    }
                }
            });
        out.append(bytemuck::cast_slice(&tiled))?;
        self.pending.drain(..full * t * w);
        Ok(())
    }
}

/// Rows `a ..= b` of `src` as a band of its kind.
enum AnyBand {
    U16(Band<u16>),
    F32(Band<f32>),
}

fn read_any(out: &PackWriter, e: &SectionEntry, a: u32, b: u32) -> Result<AnyBand, FieldError> {
    Ok(if e.sample == 0 {
        AnyBand::U16(read_rows(out, e, a, b)?)
    } else {
        AnyBand::F32(read_rows(out, e, a, b)?)
    })
}

fn quant_of(e: &SectionEntry) -> Quant {
    Quant {
        scale: e.quant_scale,
        offset: e.quant_offset,
    }
}

fn kind_of(e: &SectionEntry) -> SampleKind {
    if e.sample == 0 {
        SampleKind::U16
    } else {
        SampleKind::F32
    }
}

/// The sections baked from the whole field (shadow mask, normals, TINs), the field read back
/// from the pack being written: what each TIN came to (level, triangles, error, lift).
fn write_extras(
    out: &mut PackWriter,
    heights: &SectionEntry,
    (w, d): (u32, u32),
    cell: f64,
    bake: &Bake,
    stages: &mut Vec<(&'static str, std::time::Duration)>,
) -> Result<Vec<(crate::TinLimit, usize, f32, f32)>, FieldError> {
    let (shift, quant) = (u32::from(heights.tile_shift), quant_of(heights));
    let kind = kind_of(heights);
    // The whole field, read back, for the builders that need it all.
    let field = match kind {
        SampleKind::U16 => {
            let v: Vec<u16> = read_section(out, heights)?;
            HeightField::new(Grid::from_tiled_vec(w, d, v, quant, shift), cell)
        }
        SampleKind::F32 => {
            let v: Vec<f32> = read_section(out, heights)?;
            HeightField::new(Grid::from_tiled_vec(w, d, v, Quant::IDENTITY, shift), cell)
        }
    };
    let (shadows, normals, tins) = crate::bake_extras(&field, bake, stages);
    if let Some(m) = &shadows {
        let (e, b) = shadow_section(m);
        out.section(e, b)?;
    }
    if let Some(m) = &normals {
        let (e, b) = normals_section(m);
        out.section(e, b)?;
    }
    for (e, b) in tin_sections(&tins) {
        out.section(e, &b)?;
    }
    Ok(bake
        .tins
        .iter()
        .zip(&tins)
        .map(|(&l, t)| (l, t.len(), t.max_error, t.max_lift))
        .collect())
}

/// The max pyramid's levels `sizes` into `out`, band by band: level 1 from the lifted
/// `heights`, each next level the 3x3 max of the one before, read back from the pack.
fn write_pyramid(
    out: &mut PackWriter,
    heights: &SectionEntry,
    sizes: &[(u32, u32)],
    bands: &Bands,
    bar: &ProgressBar,
) -> Result<(), FieldError> {
    let mut prev = heights.clone();
    for (k, &size) in sizes.iter().enumerate() {
        prev = if k == 0 {
            pyramid_level_one(out, heights, size, bands, bar)?
        } else {
            reduce(
                out,
                &prev,
                SectionKind::Pyramid,
                k as u16 + 1,
                size,
                bands,
                |b, dims, i, j| match b {
                    BandRef::U16(b) => Cell::U16(max_3x3(&|c, r| b.get(c, r), dims, i, j)),
                    BandRef::F32(b) => Cell::F32(max_3x3(&|c, r| b.get(c, r), dims, i, j)),
                },
                rows_3x3,
            )?
        };
    }
    Ok(())
}

/// The cell mipmap's levels `sizes` into `out`, band by band: level 1 from `heights`, each
/// next level the 2x2 max of the one before, read back from the pack.
fn write_mipmap(
    out: &mut PackWriter,
    heights: &SectionEntry,
    sizes: &[(u32, u32)],
    bands: &Bands,
) -> Result<(), FieldError> {
    let mut prev = heights.clone();
    for (k, &size) in sizes.iter().enumerate() {
        let first = k == 0;
        prev = reduce(
            out,
            &prev,
            SectionKind::CellMip,
            k as u16 + 1,
            size,
            bands,
            move |b, dims, i, j| match b {
                BandRef::U16(b) => Cell::U16(mip_cell(&|c, r| b.get(c, r), dims, first, i, j)),
                BandRef::F32(b) => Cell::F32(mip_cell(&|c, r| b.get(c, r), dims, first, i, j)),
            },
            move |dd, j| mip_rows(dd, first, j),
        )?;
    }
    Ok(())
}

/// A level of `size` built from the level `src` below it, a band at a time: `cell(band, dims,
/// i, j)` is sample `(i, j)`, reading rows `rows(src_depth, j)` of the level below.
#[allow(clippy::too_many_arguments)]
fn reduce(
    out: &mut PackWriter,
    src: &SectionEntry,
    kind: SectionKind,
    level: u16,
    (w1, d1): (u32, u32),
    bands: &Bands,
    cell: impl Fn(BandRef<'_>, (u32, u32), u32, u32) -> Cell + Sync,
    rows: impl Fn(u32, u32) -> (u32, u32),
) -> Result<SectionEntry, FieldError> {
    let sample = kind_of(src);
    let dims = (src.width, src.depth);
    let entry = grid_section(
        kind,
        level,
        (w1, d1),
        sample,
        quant_of(src),
        u32::from(src.tile_shift),
    );
    out.begin(entry)?;
    let per_row = (2 * u64::from(src.width) + u64::from(w1)) * sample.bytes() as u64 * 2;
    let n = bands.rows(d1, per_row);
    let (mut s16, mut s32) = (
        TileSink::<u16>::new(w1, d1, u32::from(src.tile_shift)),
        TileSink::<f32>::new(w1, d1, u32::from(src.tile_shift)),
    );
    let mut j0 = 0;
    while j0 < d1 {
        let j1 = (j0 + n).min(d1);
        let (a, b) = (rows(src.depth, j0).0, rows(src.depth, j1 - 1).1);
        match read_any(out, src, a, b)? {
            AnyBand::U16(band) => {
                let mut v = vec![0u16; ((j1 - j0) * w1) as usize];
                fill_rows(&mut v, w1, j0, |i, j| {
                    match cell(BandRef::U16(&band), dims, i, j) {
                        Cell::U16(x) => x,
                        Cell::F32(_) => unreachable!("the kind of the level below"),
                    }
                });
                s16.push(out, &v)?;
            }
            AnyBand::F32(band) => {
                let mut v = vec![0f32; ((j1 - j0) * w1) as usize];
                fill_rows(&mut v, w1, j0, |i, j| {
                    match cell(BandRef::F32(&band), dims, i, j) {
                        Cell::F32(x) => x,
                        Cell::U16(_) => unreachable!("the kind of the level below"),
                    }
                });
                s32.push(out, &v)?;
            }
        }
        j0 = j1;
    }
    Ok(out.end().clone())
}

/// Rows `j0..` of a level into `v` (row-major, `w` wide), in parallel.
fn fill_rows<S: Send>(v: &mut [S], w: u32, j0: u32, f: impl Fn(u32, u32) -> S + Sync) {
    v.par_chunks_mut(w as usize)
        .enumerate()
        .for_each(|(k, row)| {
            let j = j0 + k as u32;
            for (i, x) in row.iter_mut().enumerate() {
                *x = f(i as u32, j);
            }
        });
}

/// Pyramid level 1 from the heights section: the lifted 3x3 max, stored as `u16` unless a
/// chunk's lifted values do not fit 16 bits — then, as in memory, the whole level is f32 and
/// the level is built again.
fn pyramid_level_one(
    out: &mut PackWriter,
    heights: &SectionEntry,
    (w1, d1): (u32, u32),
    bands: &Bands,
    bar: &ProgressBar,
) -> Result<SectionEntry, FieldError> {
    let quant = quant_of(heights);
    let q16 = (heights.sample == 0).then_some(quant);
    let shift = u32::from(heights.tile_shift);
    let (w0, d0) = (heights.width, heights.depth);
    let per_row = u64::from(w0) * 2 * 8 + u64::from(w1) * 8;
    let n = bands.rows(d1, per_row);
    for as_f32 in [q16.is_none(), true] {
        let (sample, level_quant) = if as_f32 {
            (SampleKind::F32, Quant::IDENTITY)
        } else {
            (SampleKind::U16, quant)
        };
        out.begin(grid_section(
            SectionKind::Pyramid,
            1,
            (w1, d1),
            sample,
            level_quant,
            shift,
        ))?;
        let (mut s16, mut s32) = (
            TileSink::<u16>::new(w1, d1, shift),
            TileSink::<f32>::new(w1, d1, shift),
        );
        let mut fits = true;
        let mut j0 = 0;
        while j0 < d1 {
            let j1 = (j0 + n).min(d1);
            // The sample rows level_one_rows reads for rows j0..j1.
            let last = d0 - 1;
            let (ra, rb) = (
                (2 * j0).saturating_sub(1).min(last),
                (2 * (j1 - 1) + 1).min(last),
            );
            let (sa, sb) = (ra.saturating_sub(1), (rb + 1).min(last));
            let decoded: Vec<f32> = match read_any(out, heights, sa, sb)? {
                AnyBand::U16(b) => b.rows.iter().map(|&q| quant.decode(q)).collect(),
                AnyBand::F32(b) => b.rows,
            };
            let w0u = w0 as usize;
            let read_row = |r: u32, o: &mut [f32]| {
                o.copy_from_slice(&decoded[(r - sa) as usize * w0u..][..w0u]);
            };
            let chunks: Vec<Rows> = (j0 / LEVEL_ONE_CHUNK..j1.div_ceil(LEVEL_ONE_CHUNK))
                .into_par_iter()
                .map(|ci| level_one_chunk(&read_row, (w0, d0), (w1, d1), ci, q16, bar))
                .collect();
            if as_f32 {
                let mut v = Vec::with_capacity(((j1 - j0) * w1) as usize);
                for c in &chunks {
                    match c {
                        Rows::U16(q) => v.extend(q.iter().map(|&x| quant.decode(x))),
                        Rows::F32(h) => v.extend_from_slice(h),
                    }
                }
                s32.push(out, &v)?;
            } else {
                let mut v = Vec::with_capacity(((j1 - j0) * w1) as usize);
                for c in &chunks {
                    match c {
                        Rows::U16(q) => v.extend_from_slice(q),
                        Rows::F32(_) => fits = false,
                    }
                }
                if !fits {
                    break;
                }
                s16.push(out, &v)?;
            }
            j0 = j1;
        }
        if fits {
            return Ok(out.end().clone());
        }
        out.abandon();
    }
    unreachable!("the f32 pass always fits")
}
