//! ESRI ASCII grids (`.asc`): a header of `key value` lines (`ncols`, `nrows`, `xllcorner` or
//! `xllcenter`, `yllcorner` or `yllcenter`, `cellsize` or `dx`/`dy`, optional `NODATA_value`),
//! then `nrows` lines of `ncols` numbers, the first line at the north edge.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use super::{Georef, RowBuf, RowReader, RowValues, SourceInfo, Spacing, check_dims, p};
use hc_field::{FieldError, Result};

/// An ASCII grid, a line (one row) at a time.
pub(crate) struct AscRows {
    path: std::path::PathBuf,
    lines: Lines,
    nodata: Option<f64>,
    row: u32,
    info: SourceInfo,
}

/// Text lines with their numbers, refusing bytes that are not UTF-8.
struct Lines {
    reader: BufReader<File>,
    buf: Vec<u8>,
    /// Number of the last line read (0 before the first).
    number: usize,
    /// Bytes before the last line read.
    offset: u64,
    next_offset: u64,
    /// A line read but not taken yet (the first data line, read while parsing the header).
    pending: bool,
}

impl Lines {
    /// The next line (without its end of line), or `None` at the end of the file.
    fn next(&mut self, path: &Path) -> Result<Option<(usize, &str)>> {
        if self.pending {
            self.pending = false;
        } else {
            self.buf.clear();
            let n = self
                .reader
                .read_until(b'\n', &mut self.buf)
                .map_err(|e| FieldError::io(path, "cannot read", e))?;
            if n == 0 {
                return Ok(None);
            }
            self.number += 1;
            self.offset = self.next_offset;
            self.next_offset += n as u64;
        }
        let text = std::str::from_utf8(&self.buf).map_err(|e| {
            FieldError::malformed(
                path,
                format!(
                    "not an ASCII grid: invalid text at byte {}",
                    self.offset + e.valid_up_to() as u64
                ),
            )
        })?;
        Ok(Some((self.number, text.trim_end_matches(['\n', '\r']))))
    }
}

pub(crate) fn open(path: &Path) -> Result<AscRows> {
    let file = File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    let mut lines = Lines {
        reader: BufReader::with_capacity(1 << 16, file),
        buf: Vec::new(),
        number: 0,
        offset: 0,
        next_offset: 0,
        pending: false,
    };

    let mut ncols = None;
    let mut nrows = None;
    let mut cellsize = None;
    let mut dx = None;
    let mut dy = None;
    let mut xll = None;
    let mut yll = None;
    let mut nodata = None;
    while let Some((lineno, line)) = lines.next(path)? {
        let mut it = line.split_ascii_whitespace();
        let Some(key) = it.next() else {
            continue;
        };
        if !key.as_bytes()[0].is_ascii_alphabetic() {
            lines.pending = true; // first data line
            break;
        }
        let value = it.next().ok_or_else(|| {
            FieldError::malformed(
                path,
                format!("line {lineno}: header key '{key}' has no value"),
            )
        })?;
        let num = |v: &str| -> Result<f64> {
            v.parse::<f64>().map_err(|_| {
                FieldError::malformed(
                    path,
                    format!("line {lineno}: '{}' is not a number", line.trim()),
                )
            })
        };
        match key.to_ascii_lowercase().as_str() {
            "ncols" => ncols = Some(num(value)?),
            "nrows" => nrows = Some(num(value)?),
            "cellsize" => cellsize = Some(num(value)?),
            "dx" => dx = Some(num(value)?),
            "dy" => dy = Some(num(value)?),
            "xllcorner" => xll = Some((num(value)?, true)),
            "xllcenter" => xll = Some((num(value)?, false)),
            "yllcorner" => yll = Some((num(value)?, true)),
            "yllcenter" => yll = Some((num(value)?, false)),
            "nodata_value" => nodata = Some(num(value)?),
            other => {
                return Err(FieldError::malformed(
                    path,
                    format!("line {lineno}: unknown header key '{other}'"),
                ));
            }
        }
    }
    let need = |v: Option<f64>, k: &str| {
        v.ok_or_else(|| FieldError::malformed(path, format!("header has no '{k}'")))
    };
    let (ncols, nrows) = (need(ncols, "ncols")?, need(nrows, "nrows")?);
    if ncols.fract() != 0.0 || nrows.fract() != 0.0 || ncols < 0.0 || nrows < 0.0 {
        return Err(FieldError::malformed(
            path,
            format!("ncols {ncols} / nrows {nrows} are not whole numbers"),
        ));
    }
    let (width, depth) = check_dims(path, ncols as u64, nrows as u64, 4)?;
    let (cx, cz) = match (cellsize, dx, dy) {
        (Some(c), _, _) => (c, c),
        (None, Some(x), Some(y)) => (x, y),
        _ => {
            return Err(FieldError::malformed(
                path,
                "header has no 'cellsize' (nor 'dx' and 'dy')",
            ));
        }
    };
    if !(cx > 0.0 && cz > 0.0 && cx.is_finite() && cz.is_finite()) {
        return Err(FieldError::malformed(
            path,
            format!("cell size {cx} x {cz} is not positive"),
        ));
    }
    // Degrees when the cell is tiny and the corner looks like a longitude/latitude.
    let geographic = cx < 0.1
        && xll.is_some_and(|x| x.0.abs() <= 360.0)
        && yll.is_some_and(|y| y.0.abs() <= 90.0);
    // Sample (0, 0) is the north-west one: its centre from the lower-left corner or centre.
    let georef = match (xll, yll) {
        (Some((x, xc)), Some((y, yc))) => Some(Georef {
            x0: x + if xc { cx / 2.0 } else { 0.0 },
            y0: y + cz * f64::from(depth - 1) + if yc { cz / 2.0 } else { 0.0 },
            dx: cx,
            dy: cz,
            degrees: geographic,
        }),
        _ => None,
    };
    let spacing = if geographic {
        let lat = yll.map_or(0.0, |y| y.0) + cz * f64::from(depth) / 2.0;
        Spacing::Degrees {
            dx_deg: cx,
            dz_deg: cz,
            lat_deg: lat,
        }
    } else {
        Spacing::Metres { dx: cx, dz: cz }
    };
    Ok(AscRows {
        path: p(path),
        lines,
        nodata,
        row: 0,
        info: SourceInfo {
            width,
            depth,
            base: None,
            has_nodata: nodata.is_some(),
            spacing,
            source: "ESRI ASCII grid".to_string(),
            georef,
        },
    })
}

impl RowReader for AscRows {
    fn info(&self) -> &SourceInfo {
        &self.info
    }
    fn read_rows(&mut self, n: u32, out: &mut RowBuf) -> Result<()> {
        let (width, depth) = (self.info.width as usize, self.info.depth);
        let RowValues::Float(values) = &mut out.values else {
            unreachable!("an ASCII grid's rows are floats")
        };
        let path = self.path.clone();
        for _ in 0..n {
            let row = self.row;
            let line = loop {
                match self.lines.next(&path)? {
                    Some((_, l)) if l.trim().is_empty() => continue,
                    Some(l) => break l,
                    None => {
                        return Err(FieldError::Truncated {
                            path,
                            detail: format!("{row} of the {depth} rows that nrows says"),
                        });
                    }
                }
            };
            let (lineno, line) = line;
            let before = values.len();
            for tok in line.split_ascii_whitespace() {
                let v: f64 = tok.parse().map_err(|_| {
                    FieldError::malformed(
                        &path,
                        format!("line {lineno} (row {row}): '{tok}' is not a number"),
                    )
                })?;
                if self.info.has_nodata {
                    out.mask.push(self.nodata == Some(v));
                }
                values.push(v as f32);
            }
            let got = values.len() - before;
            if got != width {
                return Err(FieldError::malformed(
                    &path,
                    format!("line {lineno} (row {row}) has {got} values, ncols says {width}"),
                ));
            }
            self.row += 1;
            if self.row == depth {
                // Nothing but blank lines may follow the last row.
                while let Some((lineno, l)) = self.lines.next(&path)? {
                    if !l.trim().is_empty() {
                        return Err(FieldError::malformed(
                            &path,
                            format!("line {lineno}: more than the {depth} rows that nrows says"),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}
