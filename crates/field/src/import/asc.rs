//! ESRI ASCII grids (`.asc`): a header of `key value` lines (`ncols`, `nrows`, `xllcorner` or
//! `xllcenter`, `yllcorner` or `yllcenter`, `cellsize` or `dx`/`dy`, optional `NODATA_value`),
//! then `nrows` lines of `ncols` numbers, the first line at the north edge.

use std::path::Path;

use super::{Decoded, Spacing, Values, check_dims, p};
use crate::error::{FieldError, Result};

pub(crate) fn decode(path: &Path) -> Result<Decoded> {
    let text = std::fs::read(path).map_err(|e| FieldError::io(path, "cannot read", e))?;
    let text = std::str::from_utf8(&text).map_err(|e| {
        FieldError::malformed(
            path,
            format!(
                "not an ASCII grid: invalid text at byte {}",
                e.valid_up_to()
            ),
        )
    })?;
    let mut lines = text.lines().enumerate().peekable();

    let mut ncols = None;
    let mut nrows = None;
    let mut cellsize = None;
    let mut dx = None;
    let mut dy = None;
    let mut xll = None;
    let mut yll = None;
    let mut nodata = None;
    while let Some((_, line)) = lines.peek() {
        let mut it = line.split_ascii_whitespace();
        let Some(key) = it.next() else {
            lines.next();
            continue;
        };
        if !key.as_bytes()[0].is_ascii_alphabetic() {
            break; // first data line
        }
        let (lineno, line) = lines.next().unwrap_or((0, ""));
        let value = it.next().ok_or_else(|| {
            FieldError::malformed(
                path,
                format!("line {}: header key '{key}' has no value", lineno + 1),
            )
        })?;
        let num = |v: &str| -> Result<f64> {
            v.parse::<f64>().map_err(|_| {
                FieldError::malformed(
                    path,
                    format!("line {}: '{}' is not a number", lineno + 1, line.trim()),
                )
            })
        };
        match key.to_ascii_lowercase().as_str() {
            "ncols" => ncols = Some(num(value)?),
            "nrows" => nrows = Some(num(value)?),
            "cellsize" => cellsize = Some(num(value)?),
            "dx" => dx = Some(num(value)?),
            "dy" => dy = Some(num(value)?),
            "xllcorner" | "xllcenter" => xll = Some(num(value)?),
            "yllcorner" | "yllcenter" => yll = Some(num(value)?),
            "nodata_value" => nodata = Some(num(value)?),
            other => {
                return Err(FieldError::malformed(
                    path,
                    format!("line {}: unknown header key '{other}'", lineno + 1),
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

    let n = width as usize * depth as usize;
    let mut values = Vec::with_capacity(crate::grid::padded_capacity(width, depth));
    let mut mask: Option<Vec<bool>> = None;
    let mut row = 0u32;
    for (lineno, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        if row == depth {
            return Err(FieldError::malformed(
                path,
                format!(
                    "line {}: more than the {depth} rows that nrows says",
                    lineno + 1
                ),
            ));
        }
        let before = values.len();
        for tok in line.split_ascii_whitespace() {
            let v: f64 = tok.parse().map_err(|_| {
                FieldError::malformed(
                    path,
                    format!("line {} (row {row}): '{tok}' is not a number", lineno + 1),
                )
            })?;
            if nodata == Some(v) {
                mask.get_or_insert_with(|| vec![false; n])[values.len().min(n - 1)] = true;
            }
            values.push(v as f32);
        }
        let got = values.len() - before;
        if got != width as usize {
            return Err(FieldError::malformed(
                path,
                format!(
                    "line {} (row {row}) has {got} values, ncols says {width}",
                    lineno + 1
                ),
            ));
        }
        row += 1;
    }
    if row != depth {
        return Err(FieldError::Truncated {
            path: p(path),
            detail: format!("{row} of the {depth} rows that nrows says"),
        });
    }
    // Degrees when the cell is tiny and the corner looks like a longitude/latitude.
    let geographic =
        cx < 0.1 && xll.is_some_and(|x| x.abs() <= 360.0) && yll.is_some_and(|y| y.abs() <= 90.0);
    let spacing = if geographic {
        let lat = yll.unwrap_or(0.0) + cz * f64::from(depth) / 2.0;
        Spacing::Degrees {
            dx_deg: cx,
            dz_deg: cz,
            lat_deg: lat,
        }
    } else {
        Spacing::Metres { dx: cx, dz: cz }
    };
    Ok(Decoded {
        width,
        depth,
        values: Values::Float(values),
        nodata: mask,
        spacing,
        source: "ESRI ASCII grid".to_string(),
    })
}
