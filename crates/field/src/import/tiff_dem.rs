//! GeoTIFF / TIFF height maps: one channel of u8, u16, i16 or f32 samples, the GDAL no-data
//! tag (42113), and the GeoTIFF pixel scale (33550) and tie point (33922) for the cell size.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

use super::{Decoded, Spacing, Values, check_dims, p};
use crate::error::{FieldError, Result};

const GDAL_NODATA: u16 = 42113;
const MODEL_PIXEL_SCALE: u16 = 33550;
const MODEL_TIEPOINT: u16 = 33922;

pub(crate) fn decode(path: &Path) -> Result<Decoded> {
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
    let image = dec.read_image().map_err(|e| tiff_err(path, e))?;
    let n = width as usize * depth as usize;
    let mut mask = vec![false; n];
    let mut any = false;
    let mut mark = |i: usize, v: f64| {
        if let Some(nd) = nodata
            && (v == nd || (nd.is_nan() && v.is_nan()))
        {
            mask[i] = true;
            any = true;
        }
    };
    let (values, ty) = match image {
        DecodingResult::U8(v) => {
            v.iter()
                .enumerate()
                .for_each(|(i, &x)| mark(i, f64::from(x)));
            (
                Values::Int {
                    q: v.into_iter().map(u16::from).collect(),
                    base: 0,
                },
                "u8",
            )
        }
        DecodingResult::U16(v) => {
            v.iter()
                .enumerate()
                .for_each(|(i, &x)| mark(i, f64::from(x)));
            (Values::Int { q: v, base: 0 }, "u16")
        }
        DecodingResult::I16(v) => {
            v.iter()
                .enumerate()
                .for_each(|(i, &x)| mark(i, f64::from(x)));
            (
                Values::Int {
                    q: v.into_iter().map(|x| (x as u16) ^ 0x8000).collect(),
                    base: -32768,
                },
                "i16",
            )
        }
        DecodingResult::F32(v) => {
            v.iter()
                .enumerate()
                .for_each(|(i, &x)| mark(i, f64::from(x)));
            (Values::Float(v), "f32")
        }
        _ => {
            return Err(FieldError::unsupported(
                path,
                "TIFF sample type is not u8, u16, i16 or f32 (convert it, e.g. gdal_translate -ot Float32)",
            ));
        }
    };
    let got = match &values {
        Values::Int { q, .. } => q.len(),
        Values::Float(v) => v.len(),
    };
    if got != n {
        return Err(FieldError::Truncated {
            path: p(path),
            detail: format!("{got} of {n} samples decoded"),
        });
    }
    let spacing = match scale.as_deref() {
        Some([sx, sy, ..]) if *sx > 0.0 && *sy > 0.0 => {
            let (tx, ty) = match tie.as_deref() {
                Some([_, _, _, x, y, ..]) => (*x, *y),
                _ => (f64::NAN, f64::NAN),
            };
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
    Ok(Decoded {
        width,
        depth,
        values,
        nodata: any.then_some(mask),
        spacing,
        source: format!(
            "TIFF, one {ty} channel{}",
            if nodata.is_some() {
                ", GDAL no-data tag"
            } else {
                ""
            }
        ),
    })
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
