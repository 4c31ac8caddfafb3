//! 8- and 16-bit greyscale PNG height maps, decoded row by row.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use super::{RowBuf, RowReader, RowValues, SourceInfo, Spacing, check_dims, p};
use hc_field::{FieldError, Result};

/// A greyscale PNG, row by row.
pub(crate) struct PngRows {
    path: std::path::PathBuf,
    reader: png::Reader<BufReader<File>>,
    bits: u32,
    info: SourceInfo,
}

pub(crate) fn open(path: &Path) -> Result<PngRows> {
    let file = File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    let mut decoder = png::Decoder::new(BufReader::new(file));
    decoder.set_transformations(png::Transformations::IDENTITY);
    // Heights are trusted to be large; the dimension check below bounds memory instead.
    decoder.set_limits(png::Limits { bytes: usize::MAX });
    let reader = decoder.read_info().map_err(|e| decode_err(path, e))?;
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
    Ok(PngRows {
        path: p(path),
        reader,
        bits,
        info: SourceInfo {
            width,
            depth,
            base: Some(0),
            has_nodata: false,
            spacing: Spacing::Unknown,
            georef: None,
            source: format!("{bits}-bit greyscale PNG"),
        },
    })
}

impl RowReader for PngRows {
    fn info(&self) -> &SourceInfo {
        &self.info
    }
    fn read_rows(&mut self, n: u32, out: &mut RowBuf) -> Result<()> {
        let width = self.info.width as usize;
        let RowValues::Int(q) = &mut out.values else {
            unreachable!("a PNG's rows are integers")
        };
        for _ in 0..n {
            let Some(row) = self
                .reader
                .next_row()
                .map_err(|e| decode_err(&self.path, e))?
            else {
                return Err(FieldError::Truncated {
                    path: self.path.clone(),
                    detail: format!("PNG ends before its {} rows", self.info.depth),
                });
            };
            let data = row.data();
            if data.len() < width * (self.bits as usize / 8) {
                return Err(FieldError::Truncated {
                    path: self.path.clone(),
                    detail: "PNG row is shorter than its width".into(),
                });
            }
            if self.bits == 16 {
                q.extend(
                    data.chunks_exact(2)
                        .take(width)
                        .map(|b| u16::from_be_bytes([b[0], b[1]])),
                );
            } else {
                q.extend(data.iter().take(width).map(|&b| u16::from(b)));
            }
        }
        Ok(())
    }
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
