//! GeoTIFF / TIFF height maps: one channel of u8, u16, i16 or f32 samples, the GDAL no-data
//! tag (42113), and the GeoTIFF pixel scale (33550) and tie point (33922) for the cell size;
//! read a strip or a row of tiles at a time.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

use super::{Georef, RowBuf, RowReader, RowValues, SourceInfo, Spacing, check_dims, p};
use hc_field::{FieldError, Result};

const GDAL_NODATA: u16 = 42113;
const MODEL_PIXEL_SCALE: u16 = 33550;
const MODEL_TIEPOINT: u16 = 33922;

/// A TIFF, a strip (or a row of tiles) at a time.
pub(crate) struct TiffRows {
    path: std::path::PathBuf,
    dec: Decoder<BufReader<File>>,
    /// Chunk (strip or tile) width and height.
    chunk: (u32, u32),
    tiled: bool,
    nodata: Option<f64>,
    /// The chunk row in `cache` (rows `cache_row * chunk.1 ..`), and its rows, full width.
    cache_row: Option<u32>,
    cache: Chunked,
    cache_mask: Vec<bool>,
    row: u32,
    /// The sample type's name, once a chunk is decoded.
    ty: &'static str,
    info: SourceInfo,
}

/// Decoded samples of one chunk row, as stored.
enum Chunked {
    Int(Vec<u16>),
    Float(Vec<f32>),
}

pub(crate) fn open(path: &Path) -> Result<TiffRows> {
    let file = File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    let mut dec = Decoder::new(BufReader::new(file))
        .map_err(|e| tiff_err(path, e))?
        .with_limits(Limits::unlimited());
    let (w, d) = dec.dimensions().map_err(|e| tiff_err(path, e))?;
    let color = dec.colortype().map_err(|e| tiff_err(path, e))?;
    match color {
        tiff::ColorType::Gray(8 | 16 | 32) => {}
        other => {
            return Err(FieldError::unsupported(
                path,
                format!(
                    "TIFF samples are {other:?}; heights need one channel of u8, u16, i16 or f32"
                ),
            ));
        }
    }
    let (width, depth) = check_dims(path, u64::from(w), u64::from(d), 4)?;
    let nodata: Option<f64> = match dec
        .find_tag(Tag::Unknown(GDAL_NODATA))
        .map_err(|e| tiff_err(path, e))?
    {
        Some(v) => {
            let s = v.into_string().map_err(|e| tiff_err(path, e))?;
            let s = s.trim_matches(char::from(0)).trim();
            match s.to_ascii_lowercase().as_str() {
                "nan" => Some(f64::NAN),
                _ => Some(s.parse::<f64>().map_err(|_| {
                    FieldError::malformed(path, format!("GDAL no-data tag '{s}' is not a number"))
                })?),
            }
        }
        None => None,
    };
    let scale = dec
        .find_tag(Tag::Unknown(MODEL_PIXEL_SCALE))
        .map_err(|e| tiff_err(path, e))?
        .and_then(|v| v.into_f64_vec().ok());
    let tie = dec
        .find_tag(Tag::Unknown(MODEL_TIEPOINT))
        .map_err(|e| tiff_err(path, e))?
        .and_then(|v| v.into_f64_vec().ok());
    let mut georef = None;
    let spacing = match scale.as_deref() {
        Some([sx, sy, ..]) if *sx > 0.0 && *sy > 0.0 => {
            let (tx, ty) = match tie.as_deref() {
                Some([_, _, _, x, y, ..]) => (*x, *y),
                _ => (f64::NAN, f64::NAN),
            };
            if let Some([i, j, _, x, y, ..]) = tie.as_deref() {
                // The tie point maps raster (i, j) to model (x, y); rows go south.
                georef = Some(Georef {
                    x0: x - i * sx,
                    y0: y + j * sy,
                    dx: *sx,
                    dy: *sy,
                    degrees: *sx < 0.1 && tx.abs() <= 360.0 && ty.abs() <= 90.0,
                });
            }
            if *sx < 0.1 && tx.abs() <= 360.0 && ty.abs() <= 90.0 {
                Spacing::Degrees {
                    dx_deg: *sx,
                    dz_deg: *sy,
                    lat_deg: ty - sy * f64::from(depth) / 2.0,
                }
            } else {
                Spacing::Metres { dx: *sx, dz: *sy }
            }
        }
        _ => Spacing::Unknown,
    };
    let tiled = dec.get_chunk_type() == tiff::decoder::ChunkType::Tile;
    let chunk = dec.chunk_dimensions();
    if chunk.0 == 0 || chunk.1 == 0 || (!tiled && chunk.0 != width) {
        return Err(FieldError::malformed(
            path,
            format!(
                "TIFF chunks of {} x {} do not tile the image",
                chunk.0, chunk.1
            ),
        ));
    }
    let mut rows = TiffRows {
        path: p(path),
        dec,
        chunk,
        tiled,
        nodata,
        cache_row: None,
        cache: Chunked::Int(Vec::new()),
        cache_mask: Vec::new(),
        row: 0,
        ty: "",
        info: SourceInfo {
            width,
            depth,
            base: None,
            has_nodata: nodata.is_some(),
            spacing,
            source: String::new(),
            georef,
        },
    };
    // The sample type is known once a chunk is decoded.
    let ty = rows.load(0)?;
    rows.info.base = match ty {
        "u8" | "u16" => Some(0),
        "i16" => Some(-32768),
        _ => None,
    };
    rows.info.source = format!(
        "TIFF, one {ty} channel{}",
        if nodata.is_some() {
            ", GDAL no-data tag"
        } else {
            ""
        }
    );
    Ok(rows)
}

impl TiffRows {
    /// Decodes chunk row `k` (every tile across, or one strip) into the cache; returns the
    /// sample type's name.
    fn load(&mut self, k: u32) -> Result<&'static str> {
        let (width, depth) = (self.info.width, self.info.depth);
        let (cw, ch) = self.chunk;
        let rows = ch.min(depth - k * ch);
        let across = if self.tiled { width.div_ceil(cw) } else { 1 };
        let n = width as usize * rows as usize;
        for tx in 0..across {
            let index = k * across + tx;
            let chunk = self
                .dec
                .read_chunk(index)
                .map_err(|e| tiff_err(&self.path, e))?;
            let dw = if self.tiled {
                cw.min(width - tx * cw)
            } else {
                width
            };
            let (x0, dw) = ((tx * cw) as usize, dw as usize);
            let got = match &chunk {
                DecodingResult::U8(v) => v.len(),
                DecodingResult::U16(v) => v.len(),
                DecodingResult::I16(v) => v.len(),
                DecodingResult::F32(v) => v.len(),
                _ => 0,
            };
            let this = match &chunk {
                DecodingResult::U8(_) => "u8",
                DecodingResult::U16(_) => "u16",
                DecodingResult::I16(_) => "i16",
                DecodingResult::F32(_) => "f32",
                _ => {
                    return Err(FieldError::unsupported(
                        &self.path,
                        "TIFF sample type is not u8, u16, i16 or f32 (convert it, e.g. gdal_translate -ot Float32)",
                    ));
                }
            };
            if !self.ty.is_empty() && self.ty != this {
                return Err(FieldError::malformed(
                    &self.path,
                    "TIFF chunks of different sample types",
                ));
            }
            self.ty = this;
            if got < dw * rows as usize {
                return Err(FieldError::Truncated {
                    path: self.path.clone(),
                    detail: format!(
                        "TIFF chunk {index} decodes to {got} samples, {dw} x {rows} expected"
                    ),
                });
            }
            if tx == 0 {
                self.cache = if this == "f32" {
                    Chunked::Float(vec![0.0; n])
                } else {
                    Chunked::Int(vec![0; n])
                };
                self.cache_mask.clear();
                if self.nodata.is_some() {
                    self.cache_mask.resize(n, false);
                }
            }
            let nodata = self.nodata;
            let mut put = |i: usize, v: f64| {
                if let Some(nd) = nodata
                    && (v == nd || (nd.is_nan() && v.is_nan()))
                {
                    self.cache_mask[i] = true;
                }
            };
            for r in 0..rows as usize {
                let (src, dst) = (r * dw, r * width as usize + x0);
                match (&chunk, &mut self.cache) {
                    (DecodingResult::U8(v), Chunked::Int(q)) => {
                        for (c, &x) in v[src..src + dw].iter().enumerate() {
                            put(dst + c, f64::from(x));
                            q[dst + c] = u16::from(x);
                        }
                    }
                    (DecodingResult::U16(v), Chunked::Int(q)) => {
                        for (c, &x) in v[src..src + dw].iter().enumerate() {
                            put(dst + c, f64::from(x));
                            q[dst + c] = x;
                        }
                    }
                    (DecodingResult::I16(v), Chunked::Int(q)) => {
                        for (c, &x) in v[src..src + dw].iter().enumerate() {
                            put(dst + c, f64::from(x));
                            q[dst + c] = (x as u16) ^ 0x8000;
                        }
                    }
                    (DecodingResult::F32(v), Chunked::Float(f)) => {
                        for (c, &x) in v[src..src + dw].iter().enumerate() {
                            put(dst + c, f64::from(x));
                            f[dst + c] = x;
                        }
                    }
                    _ => unreachable!("the cache was made for this chunk's type"),
                }
            }
        }
        self.cache_row = Some(k);
        Ok(self.ty)
    }
}

impl RowReader for TiffRows {
    fn info(&self) -> &SourceInfo {
        &self.info
    }
    fn read_rows(&mut self, n: u32, out: &mut RowBuf) -> Result<()> {
        let (w, ch) = (self.info.width as usize, self.chunk.1);
        for _ in 0..n {
            let k = self.row / ch;
            if self.cache_row != Some(k) {
                self.load(k)?;
            }
            let at = (self.row - k * ch) as usize * w;
            match (&self.cache, &mut out.values) {
                (Chunked::Int(q), RowValues::Int(o)) => o.extend_from_slice(&q[at..at + w]),
                (Chunked::Float(f), RowValues::Float(o)) => o.extend_from_slice(&f[at..at + w]),
                _ => {
                    return Err(FieldError::malformed(
                        &self.path,
                        "TIFF chunks of different sample types",
                    ));
                }
            }
            if self.info.has_nodata {
                out.mask.extend_from_slice(&self.cache_mask[at..at + w]);
            }
            self.row += 1;
        }
        Ok(())
    }
}

fn tiff_err(path: &Path, e: tiff::TiffError) -> FieldError {
    match e {
        tiff::TiffError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            FieldError::Truncated {
                path: p(path),
                detail: "TIFF data ends early".into(),
            }
        }
        tiff::TiffError::FormatError(tiff::TiffFormatError::TiffSignatureNotFound) => {
            FieldError::BadMagic {
                path: p(path),
                format: "TIFF",
            }
        }
        other => FieldError::Decode {
            path: p(path),
            detail: other.to_string(),
        },
    }
}
