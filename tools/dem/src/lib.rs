//! The DEM decoders of the offline side (`prep`, `gen`): importers for the formats users have
//! behind one entry point, [`import_heights`], the streaming row readers and mosaics that
//! `prep` builds packs from band by band, and the texture decoder ([`load_texture`]). The
//! renderer's crates never compile them: they read packs (`hc-field`).
//!
//! Every importer is a [`RowReader`] (rows top to bottom, a band at a time); read whole, into a
//! row-major [`Decoded`] grid, the common steps that follow
//! (NaN and no-data handling, vertical scale, square cells for geographic grids, the choice of
//! 16-bit or f32 storage, tiling) live here so that every format gets the same treatment.

mod asc;
mod hgt;
mod mosaic;
mod nodata;
mod png16;
mod raw;
mod resample;
mod stream;
mod texture;
mod tiff_dem;

use std::path::{Path, PathBuf};

use hc_field::DEFAULT_TILE_SHIFT;
use hc_field::HeightField;
use hc_field::{FieldError, Result};
use hc_field::{Grid, Quant};

pub use mosaic::{MosaicTile, open_mosaic, read_tile_list};
pub use raw::{RawSpec, RawType};
pub use stream::{RowOpener, StoredRows, StreamedImport};
pub use texture::load_texture;

/// What to do with samples marked as no-data (voids) in the source.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NoDataPolicy {
    /// Fill each void from its valid neighbours (nearest ring first, averaging them).
    #[default]
    Fill,
    /// Refuse the file.
    Reject,
}

/// Options of [`import_heights`].
#[derive(Clone, Debug)]
pub struct ImportOptions {
    /// Read the input as raw samples (`--raw WxH:TYPE[:HEADER]`) whatever its name.
    pub raw: Option<RawSpec>,
    /// What to do with no-data samples.
    pub nodata: NoDataPolicy,
    /// Treat NaN samples of float data as no-data (otherwise NaN is an error).
    pub nan_is_nodata: bool,
    /// Horizontal spacing in world units; overrides what the file says and disables the
    /// resampling of geographic grids to square cells.
    pub cell: Option<f64>,
    /// Multiplier applied to every height (e.g. 0.1 for decimetre units).
    pub z_scale: f64,
    /// Tile shift of the resulting grid (see [`hc_field::TileLayout`]).
    pub tile_shift: u32,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            raw: None,
            nodata: NoDataPolicy::Fill,
            nan_is_nodata: false,
            cell: None,
            z_scale: 1.0,
            tile_shift: DEFAULT_TILE_SHIFT,
        }
    }
}

/// What an import found and did, for the tool to report.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportReport {
    /// Source format and sample type, e.g. `"16-bit greyscale PNG"`.
    pub source: String,
    /// Columns and rows in the file.
    pub source_size: (u32, u32),
    /// Number of no-data samples found (voids, declared no-data values, NaN when allowed).
    pub nodata_found: u64,
    /// Number of them that were filled (all of them under [`NoDataPolicy::Fill`]).
    pub nodata_filled: u64,
    /// How the cell size was decided.
    pub cell_origin: String,
    /// Set when the grid was resampled to square cells: what was done.
    pub resampled: Option<String>,
    /// How the samples are stored, e.g. `"u16 (2 bytes/sample), exact"`.
    pub storage: String,
    /// Set when the heights look like another unit than the one assumed: what to check.
    pub notice: Option<String>,
}

/// The highest summit on Earth, metres: a DEM in metres has no height above it.
pub const HIGHEST_SUMMIT: f64 = 8849.0;

/// A decoded field, row-major, before the common steps.
pub(crate) struct Decoded {
    pub width: u32,
    pub depth: u32,
    pub values: Values,
    /// `true` where a sample is no-data; `None` when there is none.
    pub nodata: Option<Vec<bool>>,
    pub spacing: Spacing,
    pub source: String,
}

/// Row-major sample values.
pub(crate) enum Values {
    /// Integers `base + q`.
    Int { q: Vec<u16>, base: i32 },
    /// Floats.
    Float(Vec<f32>),
}

/// What a format's reader knows once the file's header is read.
#[derive(Clone, Debug)]
pub struct SourceInfo {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub depth: u32,
    /// `Some(base)` for integer samples (`base + q`), `None` for floats.
    pub base: Option<i32>,
    /// Whether the reader marks no-data samples (then every row comes with its flags).
    pub has_nodata: bool,
    /// What the source says about horizontal spacing.
    pub spacing: Spacing,
    /// Format and sample type, for the import report.
    pub source: String,
    /// Where the grid lies, when the file says (placing tiles of a mosaic).
    pub georef: Option<Georef>,
}

/// Where a grid lies: the centre of its sample `(0, 0)` (the north-west corner sample) and the
/// spacing of its columns (east) and rows (south), in degrees or in projected units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Georef {
    /// Easting (or longitude) of sample `(0, 0)`.
    pub x0: f64,
    /// Northing (or latitude) of sample `(0, 0)`.
    pub y0: f64,
    /// Spacing of columns, eastwards, positive.
    pub dx: f64,
    /// Spacing of rows, southwards, positive.
    pub dy: f64,
    /// Degrees of longitude and latitude (else projected units).
    pub degrees: bool,
}

/// Rows as a reader appends them: row-major values of the source's kind and, when the source
/// marks no-data, a flag per value.
pub struct RowBuf {
    /// The values.
    pub values: RowValues,
    /// `true` for a no-data sample (only filled when [`SourceInfo::has_nodata`]).
    pub mask: Vec<bool>,
}

/// Row-major values of one kind.
pub enum RowValues {
    /// Integers `base + q` (the base is the source's).
    Int(Vec<u16>),
    /// Floats.
    Float(Vec<f32>),
}

impl RowValues {
    /// Empties the values.
    pub fn clear(&mut self) {
        match self {
            RowValues::Int(q) => q.clear(),
            RowValues::Float(v) => v.clear(),
        }
    }
}

impl RowBuf {
    /// An empty buffer for `info`'s kind, with room for `capacity` values.
    pub fn new(info: &SourceInfo, capacity: usize) -> RowBuf {
        RowBuf {
            values: match info.base {
                Some(_) => RowValues::Int(Vec::with_capacity(capacity)),
                None => RowValues::Float(Vec::with_capacity(capacity)),
            },
            mask: Vec::new(),
        }
    }
    /// Empties the buffer.
    pub fn clear(&mut self) {
        self.values.clear();
        self.mask.clear();
    }
}

/// One format's decoder: the header read at opening, then rows in order, top to bottom. Every
/// format is read this way, whole ([`import_heights`]) or a band at a time
/// ([`StreamedImport`]), so both see the same samples; other sources (a generator, a mosaic of
/// tiles) stream into a pack by implementing it.
pub trait RowReader: Send {
    /// Size, sample kind, spacing and description.
    fn info(&self) -> &SourceInfo;
    /// Appends the next `n` rows to `out` (values, and their no-data flags when the source
    /// has them). Reading past the last row is an error of the file (truncated).
    fn read_rows(&mut self, n: u32, out: &mut RowBuf) -> Result<()>;
}

/// Opens `path` with the reader its name (or `opts.raw`) asks for.
pub(crate) fn open_reader(path: &Path, opts: &ImportOptions) -> Result<Box<dyn RowReader>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    Ok(match (&opts.raw, ext.as_deref()) {
        (Some(spec), _) => Box::new(raw::open(path, spec)?),
        (None, Some("png")) => Box::new(png16::open(path)?),
        (None, Some("tif" | "tiff")) => Box::new(tiff_dem::open(path)?),
        (None, Some("hgt")) => Box::new(hgt::open(path)?),
        (None, Some("asc")) => Box::new(asc::open(path)?),
        (None, Some("raw" | "f32" | "r16" | "r32" | "bin")) => {
            return Err(FieldError::unsupported(
                path,
                "raw samples need their layout: --raw WIDTHxHEIGHT:f32|u16|i16[:HEADER_BYTES]",
            ));
        }
        _ => {
            return Err(FieldError::unsupported(
                path,
                "unknown height-map format (expected .png, .tif, .hgt, .asc, or --raw)",
            ));
        }
    })
}

/// Every row of `reader`, as one [`Decoded`] grid.
fn decode_all(mut reader: Box<dyn RowReader>) -> Result<Decoded> {
    let info = reader.info().clone();
    let mut buf = RowBuf::new(&info, hc_field::padded_capacity(info.width, info.depth));
    reader.read_rows(info.depth, &mut buf)?;
    let values = match (buf.values, info.base) {
        (RowValues::Int(q), Some(base)) => Values::Int { q, base },
        (RowValues::Float(v), None) => Values::Float(v),
        _ => unreachable!("a reader appends values of its own kind"),
    };
    let nodata = (info.has_nodata && buf.mask.contains(&true)).then_some(buf.mask);
    Ok(Decoded {
        width: info.width,
        depth: info.depth,
        values,
        nodata,
        spacing: info.spacing,
        source: info.source,
    })
}

/// What the file says about horizontal spacing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Spacing {
    /// Nothing: cell size 1 unless given.
    Unknown,
    /// Projected, in metres along x (columns) and z (rows).
    Metres {
        /// Metres between columns.
        dx: f64,
        /// Metres between rows.
        dz: f64,
    },
    /// Geographic: spacing in degrees along x (longitude) and z (latitude) at a latitude.
    Degrees {
        /// Degrees of longitude between columns.
        dx_deg: f64,
        /// Degrees of latitude between rows.
        dz_deg: f64,
        /// Latitude of the grid's middle.
        lat_deg: f64,
    },
}

/// Refuses dimensions that are zero or whose byte count would overflow.
pub(crate) fn check_dims(
    path: &Path,
    width: u64,
    depth: u64,
    bytes_per_sample: u64,
) -> Result<(u32, u32)> {
    let bad = |why| FieldError::BadDimensions {
        path: path.to_path_buf(),
        width,
        depth,
        why,
    };
    if width == 0 || depth == 0 {
        return Err(bad("zero width or depth"));
    }
    if width > u64::from(u32::MAX / 2) || depth > u64::from(u32::MAX / 2) {
        return Err(bad("a side exceeds 2^31 samples"));
    }
    match width
        .checked_mul(depth)
        .and_then(|n| n.checked_mul(bytes_per_sample))
    {
        Some(n) if n <= isize::MAX as u64 / 4 => Ok((width as u32, depth as u32)),
        _ => Err(bad("width x depth overflows the address space")),
    }
}

/// Formats a sample position for messages.
pub(crate) fn at(i: usize, width: u32) -> String {
    format!("col {}, row {}", i % width as usize, i / width as usize)
}

/// Mean slope above which heights and spacing cannot be one unit: steeper than 79 degrees on
/// average between neighbouring samples (real DEMs average well under 1).
pub const STEEPEST_MEAN_SLOPE: f64 = 5.0;

/// The mean of the steeper of the two slopes to the next sample along x and z, over a grid of
/// up to 256 x 256 cells spread over the field.
pub fn mean_slope(field: &HeightField) -> f64 {
    let (w, d) = (field.width(), field.depth());
    if w < 2 || d < 2 {
        return 0.0;
    }
    let g = field.grid();
    let (sc, sr) = ((w - 1).div_ceil(256).max(1), (d - 1).div_ceil(256).max(1));
    let (mut sum, mut n) = (0.0f64, 0u64);
    for r in (0..d - 1).step_by(sr as usize) {
        for c in (0..w - 1).step_by(sc as usize) {
            let h = g.get(c, r);
            let dx = (g.get(c + 1, r) - h).abs();
            let dz = (g.get(c, r + 1) - h).abs();
            sum += f64::from(dx.max(dz));
            n += 1;
        }
    }
    sum / n as f64 / field.cell()
}

/// What to say of heights that look like another unit than metres, or spacing other than the
/// one assumed: above the highest summit, or steeper than any real terrain on average.
fn units_notice(field: &HeightField) -> Option<String> {
    units_text(f64::from(field.height_range().1), mean_slope(field))
}

/// [`units_notice`] from the highest height and the mean slope.
pub(crate) fn units_text(top: f64, slope: f64) -> Option<String> {
    (top > HIGHEST_SUMMIT || slope > STEEPEST_MEAN_SLOPE).then(|| {
        format!(
            "heights reach {top:.0} and the mean slope between neighbouring samples is {slope:.1} ({:.0} degrees), beyond any real terrain (summits under {HIGHEST_SUMMIT:.0} m, mean slopes under 1): if the PNG holds decimetres 10 m apart, as `heightcast gen` writes them, prep it with --cell 10 --z-scale 0.1 (a PNG records no spacing: give --cell, and --z-scale for units other than metres)",
            slope.atan().to_degrees()
        )
    })
}

/// Reads a DEM of any supported format, chosen by `opts.raw` or the file extension
/// (`.png`, `.tif`/`.tiff`, `.hgt`, `.asc`, `.raw`/`.f32`/`.r16` with `--raw`).
///
/// ```no_run
/// let opts = hc_dem::ImportOptions { z_scale: 0.1, cell: Some(160.0), ..Default::default() };
/// let (field, report) = hc_dem::import_heights("data/ps_height_1k.png".as_ref(), &opts)?;
/// assert_eq!((field.width(), field.depth()), (1025, 1025));
/// println!("{}", report.storage);
/// # Ok::<(), hc_field::FieldError>(())
/// ```
pub fn import_heights(path: &Path, opts: &ImportOptions) -> Result<(HeightField, ImportReport)> {
    check_options(path, opts)?;
    let decoded = decode_all(open_reader(path, opts)?)?;
    finish(path, decoded, opts)
}

/// [`import_heights`] of a mosaic of tiles ([`open_mosaic`]); messages about the whole name
/// the first tile.
pub fn import_tiles(
    tiles: &[MosaicTile],
    opts: &ImportOptions,
) -> Result<(HeightField, ImportReport)> {
    let path = tiles.first().map_or(Path::new("."), |t| t.path.as_path());
    check_options(path, opts)?;
    let decoded = decode_all(open_mosaic(tiles, opts)?)?;
    finish(path, decoded, opts)
}

/// Refuses options no import can use.
pub(crate) fn check_options(path: &Path, opts: &ImportOptions) -> Result<()> {
    if !(opts.z_scale.is_finite() && opts.z_scale > 0.0) {
        return Err(FieldError::unsupported(
            path,
            format!("--z-scale must be positive, got {}", opts.z_scale),
        ));
    }
    if let Some(c) = opts.cell
        && !(c.is_finite() && c > 0.0)
    {
        return Err(FieldError::unsupported(
            path,
            format!("--cell must be positive, got {c}"),
        ));
    }
    Ok(())
}

/// How the cell size is decided, and whether the grid is resampled to square cells.
pub(crate) struct CellPlan {
    pub cell: f64,
    pub origin: String,
    /// `Some((dx, dz))`: resample a grid of these spacings to square cells.
    pub resample: Option<(f64, f64)>,
    /// Size of the grid after resampling (the source's without).
    pub size: (u32, u32),
}

/// The cell size from the options and what the file says; geographic (or other non-square)
/// grids are resampled to square cells of the finer spacing ([`resample::to_square`]).
pub(crate) fn plan_cells(
    path: &Path,
    opts: &ImportOptions,
    spacing: Spacing,
    size: (u32, u32),
) -> Result<CellPlan> {
    let (cell, origin, resample) = match (opts.cell, spacing) {
        (Some(c), _) => (c, "given (--cell)".to_string(), None),
        (None, Spacing::Unknown) => (
            1.0,
            "not in the file: 1 unit (give --cell)".to_string(),
            None,
        ),
        (None, spacing) => {
            let (dx, dz, origin) = match spacing {
                Spacing::Degrees {
                    dx_deg,
                    dz_deg,
                    lat_deg,
                } => {
                    let (mx, mz) = resample::metres_per_degree(lat_deg);
                    let (dx, dz) = (dx_deg * mx, dz_deg * mz);
                    (
                        dx,
                        dz,
                        format!(
                            "geographic grid at latitude {lat_deg:.3}: {dx:.2} m east-west x {dz:.2} m north-south"
                        ),
                    )
                }
                Spacing::Metres { dx, dz } => (dx, dz, format!("from the file: {dx} x {dz}")),
                Spacing::Unknown => (1.0, 1.0, String::new()),
            };
            if !(dx > 0.0 && dz > 0.0 && dx.is_finite() && dz.is_finite()) {
                return Err(FieldError::malformed(
                    path,
                    format!("cell size {dx} x {dz} is not positive"),
                ));
            }
            if (dx / dz - 1.0).abs() < 0.005 {
                ((dx + dz) / 2.0, origin, None)
            } else {
                // The design has one horizontal spacing: make cells square by linear
                // interpolation along the coarser axis (every source sample's detail is kept).
                (dx.min(dz), origin, Some((dx, dz)))
            }
        }
    };
    if !(cell.is_finite() && cell > 0.0) {
        return Err(FieldError::malformed(
            path,
            format!("cell size {cell} is not positive"),
        ));
    }
    let size = match resample {
        Some((dx, dz)) => resample::square_size(size, dx, dz),
        None => size,
    };
    Ok(CellPlan {
        cell,
        origin,
        resample,
        size,
    })
}

pub(crate) fn resampled_text(from: (u32, u32), to: (u32, u32), cell: f64) -> String {
    format!(
        "resampled {} x {} to {} x {} samples (linear along the coarser axis) for square cells of {cell:.3}; --cell keeps the grid",
        from.0, from.1, to.0, to.1
    )
}

/// How `u16` samples are described in the import report.
pub(crate) fn u16_storage_text(quant: Quant, z: f64) -> String {
    let exact = if z == 1.0 { ", exact" } else { "" };
    format!(
        "u16 (2 bytes/sample), height = {} + {} * q{exact}",
        quant.offset, quant.scale
    )
}

/// How `f32` samples are described in the import report.
pub(crate) const F32_STORAGE_TEXT: &str = "f32 (4 bytes/sample)";

/// Whether float values are integers within a 16-bit range, accumulated value by value.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Integral {
    lo: f32,
    hi: f32,
    ok: bool,
}

impl Default for Integral {
    fn default() -> Self {
        Integral {
            lo: f32::INFINITY,
            hi: f32::NEG_INFINITY,
            ok: true,
        }
    }
}

impl Integral {
    #[inline]
    pub(crate) fn push(&mut self, x: f32) {
        if x.fract() != 0.0 || x.abs() > 16_777_216.0 {
            self.ok = false;
        }
        self.lo = self.lo.min(x);
        self.hi = self.hi.max(x);
    }
    /// The base (`x = base + q`) when every value pushed is an integer and they fit 16 bits.
    pub(crate) fn base(&self) -> Option<i32> {
        (self.ok && self.hi - self.lo <= 65535.0).then_some(self.lo as i32)
    }
}

/// The steps common to every format.
fn finish(
    path: &Path,
    mut d: Decoded,
    opts: &ImportOptions,
) -> Result<(HeightField, ImportReport)> {
    let source_size = (d.width, d.depth);
    // NaN and infinities: infinities are never heights; NaN only when declared no-data.
    if let Values::Float(v) = &d.values {
        let mut inf = 0u64;
        let mut first_inf = None;
        let mut nan = 0u64;
        let mut first_nan = None;
        for (i, x) in v.iter().enumerate() {
            if x.is_nan() {
                nan += 1;
                first_nan.get_or_insert(i);
            } else if x.is_infinite() {
                inf += 1;
                first_inf.get_or_insert(i);
            }
        }
        if let Some(i) = first_inf {
            return Err(FieldError::BadHeights {
                path: path.to_path_buf(),
                detail: format!("{inf} samples are infinite (first at {})", at(i, d.width)),
            });
        }
        if let Some(i) = first_nan {
            if !opts.nan_is_nodata {
                return Err(FieldError::BadHeights {
                    path: path.to_path_buf(),
                    detail: format!(
                        "{nan} samples are NaN (first at {}); pass --nan-is-nodata to treat them as voids",
                        at(i, d.width)
                    ),
                });
            }
            let mask = d.nodata.get_or_insert_with(|| vec![false; v.len()]);
            for (m, x) in mask.iter_mut().zip(v) {
                *m |= x.is_nan();
            }
        }
    }
    let mut nodata_found = 0u64;
    let mut nodata_filled = 0u64;
    if let Some(mask) = d.nodata.take() {
        nodata_found = mask.iter().filter(|&&m| m).count() as u64;
        if nodata_found == mask.len() as u64 {
            return Err(FieldError::BadHeights {
                path: path.to_path_buf(),
                detail: format!("all {nodata_found} samples are no-data"),
            });
        }
        if nodata_found > 0 {
            if opts.nodata == NoDataPolicy::Reject {
                let first = mask.iter().position(|&m| m).unwrap_or(0);
                return Err(FieldError::BadHeights {
                    path: path.to_path_buf(),
                    detail: format!(
                        "{nodata_found} no-data samples (first at {}) and --nodata reject was given",
                        at(first, d.width)
                    ),
                });
            }
            nodata::fill(d.width, d.depth, &mut d.values, &mask);
            nodata_filled = nodata_found;
        }
    }

    // Horizontal spacing, and square cells for geographic grids.
    let plan = plan_cells(path, opts, d.spacing, (d.width, d.depth))?;
    let (cell, cell_origin) = (plan.cell, plan.origin);
    let mut resampled = None;
    if let Some((dx, dz)) = plan.resample {
        let (w0, d0) = (d.width, d.depth);
        let (_, v, w, dd) = resample::to_square(d.width, d.depth, &d.values, dx, dz);
        debug_assert_eq!((w, dd), plan.size);
        resampled = Some(resampled_text((w0, d0), (w, dd), cell));
        d.values = Values::Float(v);
        d.width = w;
        d.depth = dd;
    }

    // Storage: 16 bits when the values are integers in a 16-bit range, f32 otherwise.
    let z = opts.z_scale;
    if let Values::Float(v) = &d.values
        && let Some((q, base)) = integral_u16(v)
    {
        d.values = Values::Int { q, base };
    }
    let (w, dd) = (d.width, d.depth);
    let (grid, storage) = match d.values {
        Values::Int { mut q, base } => {
            let lo = q.iter().copied().min().unwrap_or(0);
            let quant = Quant {
                scale: z as f32,
                offset: ((f64::from(base) + f64::from(lo)) * z) as f32,
            };
            if lo > 0 {
                q.iter_mut().for_each(|x| *x -= lo);
            }
            let g = Grid::from_row_major_vec(w, dd, q, quant, opts.tile_shift);
            (g, u16_storage_text(quant, z))
        }
        Values::Float(mut v) => {
            if z != 1.0 {
                let zf = z as f32;
                v.iter_mut().for_each(|x| *x *= zf);
            }
            let g = Grid::from_row_major_vec(w, dd, v, Quant::IDENTITY, opts.tile_shift);
            (g, F32_STORAGE_TEXT.to_string())
        }
    };
    let field = HeightField::new(grid, cell);
    // 16-bit PNG heights are often decimetres 10 m apart (`heightcast gen` writes them so) and
    // a PNG records no spacing: read as metres 1 unit apart, mountains come out a hundred
    // times too steep, and a camera path flies inside them.
    let notice = (d.source == "16-bit greyscale PNG" && z == 1.0)
        .then(|| units_notice(&field))
        .flatten();
    let report = ImportReport {
        source: d.source,
        source_size,
        nodata_found,
        nodata_filled,
        cell_origin,
        resampled,
        storage,
        notice,
    };
    Ok((field, report))
}

/// If every value is an integer and their range fits 16 bits, the values as `base + q`.
fn integral_u16(v: &[f32]) -> Option<(Vec<u16>, i32)> {
    let mut acc = Integral::default();
    for &x in v {
        acc.push(x);
        if !acc.ok {
            return None;
        }
    }
    let base = acc.base()?;
    Some((v.iter().map(|&x| (x as i32 - base) as u16).collect(), base))
}

/// A path for messages (the file as the user named it).
pub(crate) fn p(path: &Path) -> PathBuf {
    path.to_path_buf()
}
