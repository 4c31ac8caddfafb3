//! Several DEM tiles read as one grid: real large DEMs come as tiles (SRTM degree squares,
//! lidar sheets, GeoTIFF mosaics).
//!
//! Each tile is placed by its georeferencing (an SRTM tile's name, a GeoTIFF's tie point and
//! pixel scale, an ASCII grid's lower-left corner), or where the list file puts it (`path col
//! row`) for formats that record nothing (PNG, raw). Tiles must share one spacing and lie on one
//! grid (offsets whole samples, to 1% of a sample). Where tiles overlap, the first listed that
//! has a valid sample there wins (SRTM neighbours share their edge rows and columns, equal);
//! what no tile covers is no-data, filled or refused like any void (`--nodata`).
//!
//! Rows are read top to bottom, each tile opened when the mosaic reaches its first row and
//! dropped after its last: memory is one row of each tile the current row crosses.

use std::path::{Path, PathBuf};

use super::{
    Georef, ImportOptions, RowBuf, RowReader, RowValues, SourceInfo, Spacing, check_dims,
    open_reader,
};
use hc_field::{FieldError, Result};

/// One tile of a mosaic: its file, and where its sample `(0, 0)` goes (column, row of the
/// mosaic) when the file does not say.
#[derive(Clone, Debug, PartialEq)]
pub struct MosaicTile {
    /// The DEM file.
    pub path: PathBuf,
    /// Its place, for formats without georeferencing.
    pub at: Option<(u32, u32)>,
}

struct Placed {
    path: PathBuf,
    col: u32,
    row: u32,
    depth: u32,
    base: Option<i32>,
    reader: Option<Box<dyn RowReader>>,
}

struct Mosaic {
    tiles: Vec<Placed>,
    opts: ImportOptions,
    info: SourceInfo,
    row: u32,
    buf: Option<RowBuf>,
}

/// Opens `tiles` as one grid (see the module text). One tile is that tile, placed nowhere.
pub fn open_mosaic(tiles: &[MosaicTile], opts: &ImportOptions) -> Result<Box<dyn RowReader>> {
    let Some(first) = tiles.first() else {
        return Err(FieldError::unsupported(".", "no input tiles"));
    };
    if tiles.len() == 1 && first.at.is_none() {
        return open_reader(&first.path, opts);
    }
    let infos: Vec<SourceInfo> = tiles
        .iter()
        .map(|t| open_reader(&t.path, opts).map(|r| r.info().clone()))
        .collect::<Result<_>>()?;
    let places = place(tiles, &infos)?;
    let width = places
        .iter()
        .zip(&infos)
        .map(|(p, i)| u64::from(p.0) + u64::from(i.width))
        .max()
        .unwrap_or(0);
    let depth = places
        .iter()
        .zip(&infos)
        .map(|(p, i)| u64::from(p.1) + u64::from(i.depth))
        .max()
        .unwrap_or(0);
    let (width, depth) = check_dims(&first.path, width, depth, 4)?;
    let base = infos[0]
        .base
        .filter(|b| infos.iter().all(|i| i.base == Some(*b)));
    let g0 = infos[0]
        .georef
        .filter(|_| tiles.iter().all(|t| t.at.is_none()));
    let (spacing, georef) = match g0 {
        Some(g) => {
            let (x0, y0) = places
                .iter()
                .zip(&infos)
                .map(|(p, i)| {
                    let gi = i.georef.unwrap_or(g);
                    (gi.x0 - f64::from(p.0) * g.dx, gi.y0 + f64::from(p.1) * g.dy)
                })
                .next()
                .unwrap_or((g.x0, g.y0));
            let spacing = if g.degrees {
                Spacing::Degrees {
                    dx_deg: g.dx,
                    dz_deg: g.dy,
                    lat_deg: y0 - g.dy * f64::from(depth - 1) / 2.0,
                }
            } else {
                Spacing::Metres { dx: g.dx, dz: g.dy }
            };
            (spacing, Some(Georef { x0, y0, ..g }))
        }
        None => (infos[0].spacing, None),
    };
    let info = SourceInfo {
        width,
        depth,
        base,
        has_nodata: true,
        spacing,
        source: format!("mosaic of {} tiles of {}", tiles.len(), infos[0].source),
        georef,
    };
    Ok(Box::new(Mosaic {
        tiles: tiles
            .iter()
            .zip(&infos)
            .zip(places)
            .map(|((t, i), (col, row))| Placed {
                path: t.path.clone(),
                col,
                row,
                depth: i.depth,
                base: i.base,
                reader: None,
            })
            .collect(),
        opts: opts.clone(),
        info,
        row: 0,
        buf: None,
    }))
}

/// Each tile's column and row in the mosaic.
fn place(tiles: &[MosaicTile], infos: &[SourceInfo]) -> Result<Vec<(u32, u32)>> {
    if tiles.iter().all(|t| t.at.is_some()) {
        return Ok(tiles.iter().map(|t| t.at.unwrap_or((0, 0))).collect());
    }
    let mut refs = Vec::with_capacity(tiles.len());
    for (t, i) in tiles.iter().zip(infos) {
        match (t.at, i.georef) {
            (None, Some(g)) => refs.push(g),
            _ => {
                return Err(FieldError::unsupported(
                    &t.path,
                    "this tile records no place (or the list gives one while others are placed by their georeferencing): list every such tile as 'path col row' in a list file",
                ));
            }
        }
    }
    let g0 = refs[0];
    for (t, g) in tiles.iter().zip(&refs) {
        let same = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs();
        if g.degrees != g0.degrees || !same(g.dx, g0.dx) || !same(g.dy, g0.dy) {
            return Err(FieldError::unsupported(
                &t.path,
                format!(
                    "spacing {} x {}{} differs from the first tile's {} x {}{}: a mosaic's tiles share one grid",
                    g.dx,
                    g.dy,
                    if g.degrees { " degrees" } else { "" },
                    g0.dx,
                    g0.dy,
                    if g0.degrees { " degrees" } else { "" }
                ),
            ));
        }
    }
    let x_min = refs.iter().map(|g| g.x0).fold(f64::INFINITY, f64::min);
    let y_max = refs.iter().map(|g| g.y0).fold(f64::NEG_INFINITY, f64::max);
    tiles
        .iter()
        .zip(&refs)
        .map(|(t, g)| {
            let (c, r) = ((g.x0 - x_min) / g0.dx, (y_max - g.y0) / g0.dy);
            if (c - c.round()).abs() > 0.01 || (r - r.round()).abs() > 0.01 {
                return Err(FieldError::unsupported(
                    &t.path,
                    format!(
                        "lies {c:.3} columns and {r:.3} rows from the mosaic's corner, not on its grid"
                    ),
                ));
            }
            if c.round() > f64::from(u32::MAX / 2) || r.round() > f64::from(u32::MAX / 2) {
                return Err(FieldError::unsupported(&t.path, "lies too far from the other tiles"));
            }
            Ok((c.round() as u32, r.round() as u32))
        })
        .collect()
}

impl Mosaic {
    fn tile_row(
        &mut self,
        k: usize,
        r: u32,
        values: &mut RowValues,
        mask: &mut [bool],
    ) -> Result<()> {
        let t = &mut self.tiles[k];
        if r < t.row || r >= t.row + t.depth {
            return Ok(());
        }
        if t.reader.is_none() {
            t.reader = Some(open_reader(&t.path, &self.opts)?);
        }
        let reader = t
            .reader
            .as_mut()
            .unwrap_or_else(|| unreachable!("just opened"));
        let info = reader.info().clone();
        let buf = self.buf.get_or_insert_with(|| RowBuf::new(&info, 0));
        if matches!(
            (&buf.values, info.base),
            (RowValues::Int(_), None) | (RowValues::Float(_), Some(_))
        ) {
            *buf = RowBuf::new(&info, 0);
        }
        buf.clear();
        reader.read_rows(1, buf)?;
        let c0 = t.col as usize;
        let tile_void = |i: usize| info.has_nodata && buf.mask[i];
        match (&buf.values, values) {
            (RowValues::Int(src), RowValues::Int(dst)) => {
                for (i, &q) in src.iter().enumerate() {
                    if mask[c0 + i] && !tile_void(i) {
                        dst[c0 + i] = q;
                        mask[c0 + i] = false;
                    }
                }
            }
            (RowValues::Int(src), RowValues::Float(dst)) => {
                let base = t.base.unwrap_or(0) as f32;
                for (i, &q) in src.iter().enumerate() {
                    if mask[c0 + i] && !tile_void(i) {
                        dst[c0 + i] = base + f32::from(q);
                        mask[c0 + i] = false;
                    }
                }
            }
            (RowValues::Float(src), RowValues::Float(dst)) => {
                for (i, &x) in src.iter().enumerate() {
                    // A NaN sample is void only under --nan-is-nodata; else it passes on (and
                    // the import refuses it, naming the mosaic).
                    let void = tile_void(i) || (x.is_nan() && self.opts.nan_is_nodata);
                    if mask[c0 + i] && !void {
                        dst[c0 + i] = x;
                        mask[c0 + i] = false;
                    }
                }
            }
            (RowValues::Float(_), RowValues::Int(_)) => {
                unreachable!("a mosaic with a float tile is float")
            }
        }
        if r + 1 == t.row + t.depth {
            t.reader = None;
        }
        Ok(())
    }
}

impl RowReader for Mosaic {
    fn info(&self) -> &SourceInfo {
        &self.info
    }
    fn read_rows(&mut self, n: u32, out: &mut RowBuf) -> Result<()> {
        let w = self.info.width as usize;
        for _ in 0..n {
            let r = self.row;
            if r >= self.info.depth {
                return Err(FieldError::Truncated {
                    path: self.tiles[0].path.clone(),
                    detail: "reading past the mosaic's last row".into(),
                });
            }
            let mut values = match self.info.base {
                Some(_) => RowValues::Int(vec![0; w]),
                None => RowValues::Float(vec![0.0; w]),
            };
            let mut mask = vec![true; w];
            for k in 0..self.tiles.len() {
                self.tile_row(k, r, &mut values, &mut mask)?;
            }
            match (values, &mut out.values) {
                (RowValues::Int(v), RowValues::Int(o)) => o.extend_from_slice(&v),
                (RowValues::Float(v), RowValues::Float(o)) => o.extend_from_slice(&v),
                _ => unreachable!("the buffer is of the mosaic's kind"),
            }
            out.mask.extend_from_slice(&mask);
            self.row += 1;
        }
        Ok(())
    }
}

/// Reads a list of tiles: one a line, `path` or `path col row`, relative paths from the list's
/// directory; blank lines and lines starting with `#` are skipped.
pub fn read_tile_list(list: &Path) -> Result<Vec<MosaicTile>> {
    let text = std::fs::read_to_string(list).map_err(|e| FieldError::io(list, "cannot read", e))?;
    let dir = list.parent().unwrap_or(Path::new("."));
    let mut tiles = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parts: Vec<&str> = line.split_whitespace().collect();
        let bad = || {
            FieldError::malformed(
                list,
                format!(
                    "line {}: expected 'path' or 'path col row', got '{line}'",
                    k + 1
                ),
            )
        };
        let (name, at) = match parts.as_slice() {
            [p] => (*p, None),
            [p, c, r] => (
                *p,
                Some((c.parse().map_err(|_| bad())?, r.parse().map_err(|_| bad())?)),
            ),
            _ => return Err(bad()),
        };
        let path = Path::new(name);
        tiles.push(MosaicTile {
            path: if path.is_absolute() {
                path.to_path_buf()
            } else {
                dir.join(path)
            },
            at,
        });
    }
    if tiles.is_empty() {
        return Err(FieldError::malformed(list, "lists no tile"));
    }
    Ok(tiles)
}
