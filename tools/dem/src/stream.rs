//! The streamed import: the same steps as [`super::import_heights`], a band of rows at a time,
//! in memory bounded by a budget whatever the size of the field.
//!
//! The source is read more than once, each time top to bottom through its format's
//! [`RowReader`]:
//! 1. a scan: infinities, NaN, no-data (count and first position), the range of the valid
//!    values and whether float values are integers;
//! 2. only for float results (float sources, resampled grids) whose voids or resampling could
//!    change that answer: a scan of the final values, to decide between `u16` and `f32` as the
//!    in-memory import decides on its whole grid;
//! 3. the rows themselves, as stored ([`StreamedImport::read_rows`]).
//!
//! **No-data in bands.** Voids are filled by the in-memory algorithm ([`super::nodata`]) run
//! on a window of the source: band `[a, b)` of rows is filled within rows `[a - H, b + H)`,
//! `H` the halo the budget allows. A void sample takes the in-memory value whenever its nearest
//! valid sample (8-neighbour rings) is at most `H` rows away — its value depends on nothing
//! farther — so fields whose voids are all within `H` of data, and every field small enough for
//! one window, get exactly the in-memory fill. Deeper voids are filled from the data inside the
//! window (the in-memory fill would also reach data beyond it), and a window holding no valid
//! sample at all (a stretch of wholly void rows deeper than the halo) repeats the nearest filled
//! row across it: the last row above, or for the rows above the first with data, that row.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use super::{
    F32_STORAGE_TEXT, ImportOptions, ImportReport, Integral, NoDataPolicy, RowBuf, RowReader,
    RowValues, SourceInfo, Values, at, nodata, open_reader, plan_cells, resampled_text,
    u16_storage_text, units_text,
};
use hc_field::{FieldError, Result};
use hc_field::{Quant, SampleKind};

/// Opens a source's rows from the top (each pass of a streamed import opens them anew).
pub type RowOpener<'a> = dyn Fn(&Path, &ImportOptions) -> Result<Box<dyn RowReader>> + 'a;

/// Bytes the band fill uses per sample of its window at most (values, flag, ring, queue and
/// order entries).
const FILL_BYTES_PER_SAMPLE: u64 = 28;

/// Rows of stored samples, row-major.
#[derive(Clone, Debug, PartialEq)]
pub enum StoredRows {
    /// Quantized samples.
    U16(Vec<u16>),
    /// Float samples.
    F32(Vec<f32>),
}

impl StoredRows {
    /// An empty buffer of `kind`.
    pub fn new(kind: SampleKind) -> StoredRows {
        match kind {
            SampleKind::U16 => StoredRows::U16(Vec::new()),
            SampleKind::F32 => StoredRows::F32(Vec::new()),
        }
    }
    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            StoredRows::U16(v) => v.len(),
            StoredRows::F32(v) => v.len(),
        }
    }
    /// `true` when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Empties the buffer.
    pub fn clear(&mut self) {
        match self {
            StoredRows::U16(v) => v.clear(),
            StoredRows::F32(v) => v.clear(),
        }
    }
}

/// One row of source values (the base of integers is the source's).
#[derive(Clone)]
enum Row {
    Int(Vec<u16>),
    Float(Vec<f32>),
}

/// Source rows with their voids filled, in order.
struct Filled {
    reader: Box<dyn RowReader>,
    info: SourceInfo,
    nan_is_nodata: bool,
    /// `None` when the source has no void: rows pass through.
    fill: Option<Fill>,
    ready: VecDeque<Row>,
    /// Next source row to read.
    read: u32,
    /// Next row to produce.
    next: u32,
    buf: RowBuf,
}

struct Fill {
    band: u32,
    halo: u32,
    /// Source rows `start..` with their void flags.
    window: VecDeque<(Row, Vec<bool>)>,
    start: u32,
    /// The last row filled (for a wholly void window below it).
    last: Option<Row>,
    /// The first row with data, filled (for wholly void windows above it).
    lead: Option<Row>,
}

fn row_of(values: &RowValues, at: usize, w: usize) -> Row {
    match values {
        RowValues::Int(q) => Row::Int(q[at..at + w].to_vec()),
        RowValues::Float(v) => Row::Float(v[at..at + w].to_vec()),
    }
}

impl Filled {
    fn new(reader: Box<dyn RowReader>, nan_is_nodata: bool, fill: Option<Fill>) -> Filled {
        let info = reader.info().clone();
        let buf = RowBuf::new(&info, 0);
        Filled {
            reader,
            info,
            nan_is_nodata,
            fill,
            ready: VecDeque::new(),
            read: 0,
            next: 0,
            buf,
        }
    }

    /// Reads `n` source rows into `(row, void flags)` pairs.
    fn read_source(&mut self, n: u32) -> Result<Vec<(Row, Vec<bool>)>> {
        let w = self.info.width as usize;
        self.buf.clear();
        self.reader.read_rows(n, &mut self.buf)?;
        self.read += n;
        let mut out = Vec::with_capacity(n as usize);
        for k in 0..n as usize {
            let row = row_of(&self.buf.values, k * w, w);
            let mut flags = if self.info.has_nodata {
                self.buf.mask[k * w..(k + 1) * w].to_vec()
            } else {
                vec![false; w]
            };
            if self.nan_is_nodata
                && let Row::Float(v) = &row
            {
                for (f, x) in flags.iter_mut().zip(v) {
                    *f |= x.is_nan();
                }
            }
            out.push((row, flags));
        }
        Ok(out)
    }

    fn next_row(&mut self) -> Result<Row> {
        if let Some(r) = self.ready.pop_front() {
            self.next += 1;
            return Ok(r);
        }
        let (w, d) = (self.info.width, self.info.depth);
        let Some(mut fill) = self.fill.take() else {
            let n = 64.min(d - self.read);
            let rows = self.read_source(n)?;
            self.ready.extend(rows.into_iter().map(|(r, _)| r));
            return self.next_row();
        };
        let (a, b) = (self.next, (self.next + fill.band).min(d));
        let (lo, hi) = (a.saturating_sub(fill.halo), (b + fill.halo).min(d));
        while fill.start < lo && !fill.window.is_empty() {
            fill.window.pop_front();
            fill.start += 1;
        }
        if fill.window.is_empty() {
            // Skip source rows above the window (only when the halo is smaller than a band).
            while self.read < lo {
                let n = (lo - self.read).min(64);
                self.read_source(n)?;
            }
            fill.start = self.read;
        }
        if self.read < hi {
            let rows = self.read_source(hi - self.read)?;
            fill.window.extend(rows);
        }
        debug_assert_eq!(fill.start, lo);
        let any_void = fill.window.iter().any(|(_, f)| f.contains(&true));
        let any_valid = fill.window.iter().any(|(_, f)| f.contains(&false));
        let band = (a - lo) as usize..(b - lo) as usize;
        let rows: Vec<Row> = if !any_void {
            fill.window.range(band).map(|(r, _)| r.clone()).collect()
        } else if any_valid {
            fill_window(w, &fill.window, band)
        } else {
            let row = fill
                .last
                .clone()
                .or_else(|| fill.lead.clone())
                .unwrap_or_else(|| {
                    unreachable!("the lead row is found when the field starts void")
                });
            vec![row; band.len()]
        };
        fill.last = rows.last().cloned();
        self.ready.extend(rows);
        self.fill = Some(fill);
        self.next_row()
    }
}

/// The in-memory fill over a window of rows; returns rows `band` of the window, filled.
fn fill_window(
    w: u32,
    window: &VecDeque<(Row, Vec<bool>)>,
    band: std::ops::Range<usize>,
) -> Vec<Row> {
    let n = window.len();
    let mask: Vec<bool> = window.iter().flat_map(|(_, f)| f.iter().copied()).collect();
    let mut values = match window.front() {
        Some((Row::Int(_), _)) => Values::Int {
            q: window
                .iter()
                .flat_map(|(r, _)| match r {
                    Row::Int(q) => q.clone(),
                    Row::Float(_) => unreachable!("rows of one kind"),
                })
                .collect(),
            base: 0,
        },
        _ => Values::Float(
            window
                .iter()
                .flat_map(|(r, _)| match r {
                    Row::Float(v) => v.clone(),
                    Row::Int(_) => unreachable!("rows of one kind"),
                })
                .collect(),
        ),
    };
    nodata::fill(w, n as u32, &mut values, &mask);
    let w = w as usize;
    band.map(|k| match &values {
        Values::Int { q, .. } => Row::Int(q[k * w..(k + 1) * w].to_vec()),
        Values::Float(v) => Row::Float(v[k * w..(k + 1) * w].to_vec()),
    })
    .collect()
}

/// Filled rows resampled to square cells, as [`super::resample::to_square`] does.
struct Final {
    filled: Filled,
    base: i32,
    /// `Some((dx, dz))` when resampling.
    resample: Option<(f64, f64)>,
    size: (u32, u32),
    /// For resampling along rows: the filled rows held, with the index of the first.
    held: VecDeque<Row>,
    held_start: u32,
    next: u32,
}

impl Final {
    fn get(row: &Row, base: i32, c: usize) -> f64 {
        match row {
            Row::Int(q) => f64::from(base) + f64::from(q[c]),
            Row::Float(v) => f64::from(v[c]),
        }
    }

    /// The next final row: the source's kind unless resampled (then floats).
    fn next_row(&mut self) -> Result<Row> {
        let r = self.next;
        self.next += 1;
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let (sw, sd) = (self.filled.info.width, self.filled.info.depth);
        match self.resample {
            None => self.filled.next_row(),
            Some((dx, dz)) if dz > dx => {
                let z = f64::from(r) * dx / dz;
                let r0 = (z.floor() as u32).min(sd - 1);
                let r1 = (r0 + 1).min(sd - 1);
                let t = z - f64::from(r0);
                while self.held_start + (self.held.len() as u32) <= r1 {
                    let row = self.filled.next_row()?;
                    self.held.push_back(row);
                }
                while self.held_start < r0 {
                    self.held.pop_front();
                    self.held_start += 1;
                }
                let (a, b) = (
                    &self.held[(r0 - self.held_start) as usize],
                    &self.held[(r1 - self.held_start) as usize],
                );
                Ok(Row::Float(
                    (0..sw as usize)
                        .map(|c| {
                            lerp(Self::get(a, self.base, c), Self::get(b, self.base, c), t) as f32
                        })
                        .collect(),
                ))
            }
            Some((dx, dz)) => {
                let row = self.filled.next_row()?;
                Ok(Row::Float(
                    (0..self.size.0)
                        .map(|c| {
                            let x = f64::from(c) * dz / dx;
                            let c0 = (x.floor() as usize).min(sw as usize - 1);
                            let c1 = (c0 + 1).min(sw as usize - 1);
                            lerp(
                                Self::get(&row, self.base, c0),
                                Self::get(&row, self.base, c1),
                                x - c0 as f64,
                            ) as f32
                        })
                        .collect(),
                ))
            }
        }
    }
}

/// How final values become stored samples.
#[derive(Clone, Copy, Debug)]
enum Store {
    /// `q = value - lo` for integer rows of the source (`base` its base).
    Int { lo: u16 },
    /// Float rows that are all integers: `q = value - base`.
    Integral { base: i32 },
    /// Floats times `z`.
    Float { z: f32 },
}

/// What the first scan found.
#[derive(Default)]
struct Scan {
    inf: u64,
    first_inf: Option<u64>,
    nan: u64,
    first_nan: Option<u64>,
    voids: u64,
    first_void: Option<u64>,
    /// First row holding a valid sample.
    first_valid_row: Option<u32>,
    q_lo: Option<u16>,
    integral: Integral,
}

/// A DEM read a band of rows at a time, as stored ([`hc_field::Grid`]'s sample kind and
/// quantization decided as [`super::import_heights`] decides them), in memory bounded by the
/// budget given to [`StreamedImport::open`]; the report is complete once every row is read.
pub struct StreamedImport {
    path: PathBuf,
    rows: Final,
    store: Store,
    kind: SampleKind,
    quant: Quant,
    cell: f64,
    report: ImportReport,
    /// Heights decoded: lowest, highest.
    range: (f32, f32),
    /// Mean-slope sampling ([`super::mean_slope`]): strides, previous sampled row, sums.
    slope: Slope,
    notice_wanted: bool,
    emitted: u32,
}

struct Slope {
    sc: u32,
    sr: u32,
    prev: Option<Vec<f32>>,
    sum: f64,
    n: u64,
}

impl StreamedImport {
    /// Opens `path` and scans it (one or two passes) to decide how it is stored, using at most
    /// about `budget` bytes.
    pub fn open(path: &Path, opts: &ImportOptions, budget: u64) -> Result<StreamedImport> {
        let opener = |p: &Path, o: &ImportOptions| open_reader(p, o);
        Self::open_with(path, opts, budget, &opener)
    }

    /// [`StreamedImport::open`] from rows `open` gives (once per pass; `path` names the source
    /// in messages and reports): a generator, a mosaic of tiles.
    pub fn open_with(
        path: &Path,
        opts: &ImportOptions,
        budget: u64,
        open_reader: &RowOpener<'_>,
    ) -> Result<StreamedImport> {
        super::check_options(path, opts)?;
        let mut reader = open_reader(path, opts)?;
        let info = reader.info().clone();
        let (w, d) = (info.width, info.depth);
        let scan = scan(&mut *reader, opts.nan_is_nodata, budget)?;
        drop(reader);
        check_values(path, opts, &scan, (w, d))?;
        let plan = plan_cells(path, opts, info.spacing, (w, d))?;
        // The band fill's window: a third band, two thirds halo.
        let fill = (scan.voids > 0).then(|| {
            let rows = (budget / 2 / (FILL_BYTES_PER_SAMPLE * u64::from(w))).max(48);
            if rows >= u64::from(d) {
                (d, d) // one window: the in-memory fill exactly
            } else {
                let band = (rows / 3) as u32;
                (band, band)
            }
        });
        let first_valid = scan.first_valid_row.unwrap_or(0);
        let lead = match fill {
            Some((band, halo)) if first_valid >= band + halo => {
                Some(lead_row(open_reader(path, opts)?, opts, first_valid, halo)?)
            }
            _ => None,
        };
        let open_final = |lead: Option<Row>| -> Result<Final> {
            let reader = open_reader(path, opts)?;
            let fill = fill.map(|(band, halo)| Fill {
                band,
                halo,
                window: VecDeque::new(),
                start: 0,
                last: None,
                lead,
            });
            Ok(Final {
                filled: Filled::new(reader, opts.nan_is_nodata, fill),
                base: info.base.unwrap_or(0),
                resample: plan.resample,
                size: plan.size,
                held: VecDeque::new(),
                held_start: 0,
                next: 0,
            })
        };
        let z = opts.z_scale;
        let int_source = info.base.is_some() && plan.resample.is_none();
        let store = if int_source {
            // The fill takes means of valid values, so the lowest stays the lowest valid one.
            Store::Int {
                lo: scan.q_lo.unwrap_or(0),
            }
        } else if scan.voids == 0 && plan.resample.is_none() {
            match scan.integral.base() {
                Some(base) => Store::Integral { base },
                None => Store::Float { z: z as f32 },
            }
        } else {
            // Filled or resampled values decide: scan them.
            let mut rows = open_final(lead.clone())?;
            let mut acc = Integral::default();
            for _ in 0..plan.size.1 {
                match rows.next_row()? {
                    Row::Float(v) => v.iter().for_each(|&x| acc.push(x)),
                    Row::Int(_) => unreachable!("float rows"),
                }
            }
            match acc.base() {
                Some(base) => Store::Integral { base },
                None => Store::Float { z: z as f32 },
            }
        };
        let (kind, quant, storage) = match store {
            Store::Int { lo } => {
                let base = info.base.unwrap_or(0);
                let quant = Quant {
                    scale: z as f32,
                    offset: ((f64::from(base) + f64::from(lo)) * z) as f32,
                };
                (SampleKind::U16, quant, u16_storage_text(quant, z))
            }
            Store::Integral { base } => {
                let quant = Quant {
                    scale: z as f32,
                    offset: (f64::from(base) * z) as f32,
                };
                (SampleKind::U16, quant, u16_storage_text(quant, z))
            }
            Store::Float { .. } => (
                SampleKind::F32,
                Quant::IDENTITY,
                F32_STORAGE_TEXT.to_string(),
            ),
        };
        let rows = open_final(lead)?;
        let (fw, fd) = plan.size;
        let report = ImportReport {
            source: info.source.clone(),
            source_size: (w, d),
            nodata_found: scan.voids,
            nodata_filled: scan.voids,
            cell_origin: plan.origin,
            resampled: plan
                .resample
                .map(|_| resampled_text((w, d), plan.size, plan.cell)),
            storage,
            notice: None,
        };
        Ok(StreamedImport {
            path: path.to_path_buf(),
            rows,
            store,
            kind,
            quant,
            cell: plan.cell,
            notice_wanted: info.source == "16-bit greyscale PNG" && z == 1.0,
            report,
            range: (f32::INFINITY, f32::NEG_INFINITY),
            slope: Slope {
                sc: (fw.max(2) - 1).div_ceil(256).max(1),
                sr: (fd.max(2) - 1).div_ceil(256).max(1),
                prev: None,
                sum: 0.0,
                n: 0,
            },
            emitted: 0,
        })
    }

    /// Columns of the stored field.
    pub fn width(&self) -> u32 {
        self.rows.size.0
    }
    /// Rows of the stored field.
    pub fn depth(&self) -> u32 {
        self.rows.size.1
    }
    /// Horizontal spacing.
    pub fn cell(&self) -> f64 {
        self.cell
    }
    /// The stored sample kind.
    pub fn kind(&self) -> SampleKind {
        self.kind
    }
    /// The quantization of `u16` samples ([`Quant::IDENTITY`] for `f32`).
    pub fn quant(&self) -> Quant {
        self.quant
    }
    /// The file being read.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// Rows read so far.
    pub fn rows_read(&self) -> u32 {
        self.emitted
    }

    /// Appends the next `n` stored rows to `out` (of [`StreamedImport::kind`]).
    pub fn read_rows(&mut self, n: u32, out: &mut StoredRows) -> Result<()> {
        let (w, d) = (self.width(), self.depth());
        assert!(self.emitted + n <= d, "reading past the last row");
        let quant = self.quant;
        let mut decoded = vec![0f32; w as usize];
        for _ in 0..n {
            let row = self.rows.next_row()?;
            let start = out.len();
            match (row, self.store, &mut *out) {
                (Row::Int(q), Store::Int { lo }, StoredRows::U16(o)) => {
                    o.extend(q.iter().map(|&x| x - lo));
                }
                (Row::Float(v), Store::Integral { base }, StoredRows::U16(o)) => {
                    o.extend(v.iter().map(|&x| (x as i32 - base) as u16));
                }
                (Row::Float(mut v), Store::Float { z }, StoredRows::F32(o)) => {
                    if z != 1.0 {
                        v.iter_mut().for_each(|x| *x *= z);
                    }
                    o.extend_from_slice(&v);
                }
                _ => unreachable!("rows, storage and buffer agree"),
            }
            match &*out {
                StoredRows::U16(o) => {
                    for (h, &q) in decoded.iter_mut().zip(&o[start..]) {
                        *h = quant.decode(q);
                    }
                }
                StoredRows::F32(o) => decoded.copy_from_slice(&o[start..]),
            }
            self.account(&decoded);
        }
        if self.emitted == d {
            self.finish_report();
        }
        Ok(())
    }

    /// Height range and mean-slope samples of the next row.
    fn account(&mut self, h: &[f32]) {
        let (lo, hi) = h
            .iter()
            .fold(self.range, |(lo, hi), &x| (lo.min(x), hi.max(x)));
        self.range = (lo, hi);
        let r = self.emitted;
        self.emitted += 1;
        let (w, d) = (self.width(), self.depth());
        if w < 2 || d < 2 {
            return;
        }
        let s = &mut self.slope;
        if let Some(prev) = s.prev.take() {
            for c in (0..w - 1).step_by(s.sc as usize) {
                let c = c as usize;
                let h0 = prev[c];
                let dx = (prev[c + 1] - h0).abs();
                let dz = (h[c] - h0).abs();
                s.sum += f64::from(dx.max(dz));
                s.n += 1;
            }
        }
        if r < d - 1 && r.is_multiple_of(s.sr) {
            s.prev = Some(h.to_vec());
        }
    }

    fn finish_report(&mut self) {
        if self.notice_wanted {
            let slope = if self.slope.n == 0 {
                0.0
            } else {
                self.slope.sum / self.slope.n as f64 / self.cell
            };
            self.report.notice = units_text(f64::from(self.range.1), slope);
        }
    }

    /// Lowest and highest stored height (complete once every row is read).
    pub fn height_range(&self) -> (f32, f32) {
        self.range
    }

    /// What the import found and did (complete once every row is read).
    pub fn report(&self) -> &ImportReport {
        &self.report
    }
}

/// Refuses what the scan found that no field may hold: infinities, NaN (unless they are
/// voids), no valid sample at all, voids under `--nodata reject`.
fn check_values(path: &Path, opts: &ImportOptions, scan: &Scan, (w, d): (u32, u32)) -> Result<()> {
    let n = u64::from(w) * u64::from(d);
    let at_ = |i: u64| at(i as usize, w);
    if let Some(i) = scan.first_inf {
        return Err(FieldError::BadHeights {
            path: path.to_path_buf(),
            detail: format!("{} samples are infinite (first at {})", scan.inf, at_(i)),
        });
    }
    if let Some(i) = scan.first_nan
        && !opts.nan_is_nodata
    {
        return Err(FieldError::BadHeights {
            path: path.to_path_buf(),
            detail: format!(
                "{} samples are NaN (first at {}); pass --nan-is-nodata to treat them as voids",
                scan.nan,
                at_(i)
            ),
        });
    }
    if scan.voids == n {
        return Err(FieldError::BadHeights {
            path: path.to_path_buf(),
            detail: format!("all {} samples are no-data", scan.voids),
        });
    }
    if let Some(i) = scan.first_void
        && opts.nodata == NoDataPolicy::Reject
    {
        return Err(FieldError::BadHeights {
            path: path.to_path_buf(),
            detail: format!(
                "{} no-data samples (first at {}) and --nodata reject was given",
                scan.voids,
                at_(i)
            ),
        });
    }
    Ok(())
}

/// The first scan, a band of rows at a time.
fn scan(reader: &mut dyn RowReader, nan_is_nodata: bool, budget: u64) -> Result<Scan> {
    let info = reader.info().clone();
    let (w, d) = (info.width, info.depth);
    let band = ((budget / 8).min(64 << 20) / (8 * u64::from(w))).clamp(1, u64::from(d)) as u32;
    let mut s = Scan::default();
    let mut buf = RowBuf::new(&info, 0);
    let mut row = 0u32;
    while row < d {
        let n = band.min(d - row);
        buf.clear();
        reader.read_rows(n, &mut buf)?;
        let base_index = u64::from(row) * u64::from(w);
        let mut valid_rows = vec![false; n as usize];
        let void_at = |i: usize| info.has_nodata && buf.mask[i];
        match &buf.values {
            RowValues::Int(q) => {
                for (i, &x) in q.iter().enumerate() {
                    if void_at(i) {
                        s.voids += 1;
                        s.first_void.get_or_insert(base_index + i as u64);
                    } else {
                        valid_rows[i / w as usize] = true;
                        s.q_lo = Some(s.q_lo.map_or(x, |l| l.min(x)));
                    }
                }
            }
            RowValues::Float(v) => {
                for (i, &x) in v.iter().enumerate() {
                    let index = base_index + i as u64;
                    let mut void = void_at(i);
                    if x.is_nan() {
                        s.nan += 1;
                        s.first_nan.get_or_insert(index);
                        void |= nan_is_nodata;
                    } else if x.is_infinite() {
                        s.inf += 1;
                        s.first_inf.get_or_insert(index);
                    }
                    if void {
                        s.voids += 1;
                        s.first_void.get_or_insert(index);
                    } else {
                        valid_rows[i / w as usize] = true;
                        s.integral.push(x);
                    }
                }
            }
        }
        if s.first_valid_row.is_none()
            && let Some(k) = valid_rows.iter().position(|&v| v)
        {
            s.first_valid_row = Some(row + k as u32);
        }
        row += n;
    }
    Ok(s)
}

/// Row `first` (the first holding data) filled within `first - halo ..= first + halo`.
fn lead_row(
    reader: Box<dyn RowReader>,
    opts: &ImportOptions,
    first: u32,
    halo: u32,
) -> Result<Row> {
    let d = reader.info().depth;
    let mut f = Filled::new(reader, opts.nan_is_nodata, None);
    let lo = first.saturating_sub(halo);
    while f.read < lo {
        let n = (lo - f.read).min(64);
        f.read_source(n)?;
    }
    let hi = (first + halo + 1).min(d);
    let window: VecDeque<(Row, Vec<bool>)> = f.read_source(hi - lo)?.into();
    let k = (first - lo) as usize;
    Ok(fill_window(f.info.width, &window, k..k + 1)
        .pop()
        .unwrap_or_else(|| unreachable!("one row asked")))
}
