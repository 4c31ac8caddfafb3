//! 8- and 16-bit greyscale PNG height maps, decoded row by row (no second full-size buffer).

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use super::{Decoded, Spacing, Values, check_dims, p};
use crate::error::{FieldError, Result};

pub(crate) fn decode(path: &Path) -> Result<Decoded> {
    let file = File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    let mut decoder = png::Decoder::new(BufReader::new(file));
    decoder.set_transformations(png::Transformations::IDENTITY);
    // Heights are trusted to be large; the dimension check below bounds memory instead.
    decoder.set_limits(png::Limits { bytes: usize::MAX });
    let mut reader = decoder.read_info().map_err(|e| decode_err(path, e))?;
    let info = reader.info();
    let (color, depth) = (info.color_type, info.bit_depth);
    let (w, d) = (info.width, info.height);
    if color != png::ColorType::Grayscale {
        let what = match color {
            png::ColorType::Rgb => "RGB colour",
            png::ColorType::Rgba => "RGBA colour",
            png::ColorType::Indexed => "palette (indexed colour)",
            png::ColorType::GrayscaleAlpha => "greyscale with alpha",
            png::ColorType::Grayscale => "greyscale",
        };
        return Err(FieldError::unsupported(
            path,
            format!("PNG is {what}; heights need a single-channel (greyscale) 8- or 16-bit PNG"),
        ));
    }
    let bits = match depth {
        png::BitDepth::Eight => 8,
        png::BitDepth::Sixteen => 16,
        other => {
            return Err(FieldError::unsupported(
                path,
                format!(
                    "greyscale PNG of {} bits; heights need 8 or 16 bits",
                    other as u8
                ),
            ));
        }
    };
    let (width, depth) = check_dims(path, u64::from(w), u64::from(d), 2)?;
    let mut q = Vec::with_capacity(crate::grid::padded_capacity(width, depth));
    while let Some(row) = reader.next_row().map_err(|e| decode_err(path, e))? {
        let data = row.data();
        if bits == 16 {
            q.extend(
                data.chunks_exact(2)
                    .take(width as usize)
                    .map(|b| u16::from_be_bytes([b[0], b[1]])),
            );
        } else {
            q.extend(data.iter().take(width as usize).map(|&b| u16::from(b)));
        }
    }
    if q.len() != width as usize * depth as usize {
        return Err(FieldError::Truncated {
            path: p(path),
            detail: format!("PNG has {} of its {} rows", q.len() / width as usize, depth),
        });
    }
    Ok(Decoded {
        width,
        depth,
        values: Values::Int { q, base: 0 },
        nodata: None,
        spacing: Spacing::Unknown,
        source: format!("{bits}-bit greyscale PNG"),
    })
}

fn decode_err(path: &Path, e: png::DecodingError) -> FieldError {
    match e {
        png::DecodingError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            FieldError::Truncated {
                path: p(path),
                detail: "PNG data ends early".into(),
            }
        }
        png::DecodingError::Format(f) if f.to_string().to_lowercase().contains("signature") => {
            FieldError::BadMagic {
                path: p(path),
                format: "PNG",
            }
        }
        other => FieldError::Decode {
            path: p(path),
            detail: other.to_string(),
        },
    }
}
