//! Raw little-endian samples with dimensions and header size from the command line.

use std::path::Path;
use std::str::FromStr;

use super::{RowBuf, RowReader, RowValues, SourceInfo, Spacing, check_dims, p};
use hc_field::{FieldError, Result};

/// Sample type of a raw file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawType {
    /// 32-bit IEEE float.
    F32,
    /// Unsigned 16-bit integer.
    U16,
    /// Signed 16-bit integer.
    I16,
}

impl RawType {
    fn bytes(self) -> u64 {
        match self {
            RawType::F32 => 4,
            RawType::U16 | RawType::I16 => 2,
        }
    }
}

/// `--raw WIDTHxHEIGHT:f32|u16|i16[:HEADER_BYTES]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RawSpec {
    /// Columns.
    pub width: u64,
    /// Rows.
    pub depth: u64,
    /// Sample type.
    pub ty: RawType,
    /// Bytes to skip at the start of the file.
    pub header: u64,
}

impl FromStr for RawSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let usage = || {
            format!(
                "bad --raw '{s}': expected WIDTHxHEIGHT:f32|u16|i16[:HEADER_BYTES], e.g. 1024x1024:f32"
            )
        };
        let mut parts = s.split(':');
        let dims = parts.next().ok_or_else(usage)?;
        let (w, h) = dims.split_once(['x', 'X']).ok_or_else(usage)?;
        let width = w.trim().parse::<u64>().map_err(|_| usage())?;
        let depth = h.trim().parse::<u64>().map_err(|_| usage())?;
        let ty = match parts.next().map(str::to_ascii_lowercase).as_deref() {
            Some("f32") => RawType::F32,
            Some("u16") => RawType::U16,
            Some("i16") => RawType::I16,
            _ => return Err(usage()),
        };
        let header = match parts.next() {
            Some(x) => x.trim().parse::<u64>().map_err(|_| usage())?,
            None => 0,
        };
        if parts.next().is_some() {
            return Err(usage());
        }
        Ok(RawSpec {
            width,
            depth,
            ty,
            header,
        })
    }
}

/// Raw samples, a band of rows at a time.
pub(crate) struct RawRows {
    path: std::path::PathBuf,
    file: std::io::BufReader<std::fs::File>,
    ty: RawType,
    info: SourceInfo,
    bytes: Vec<u8>,
}

pub(crate) fn open(path: &Path, spec: &RawSpec) -> Result<RawRows> {
    let (width, depth) = check_dims(path, spec.width, spec.depth, spec.ty.bytes())?;
    let n = u64::from(width) * u64::from(depth);
    let expected = spec.header + n * spec.ty.bytes();
    let meta = std::fs::metadata(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    if meta.len() != expected {
        let detail = format!(
            "{} bytes, but {}x{} {:?} samples after a {}-byte header need {expected}",
            meta.len(),
            width,
            depth,
            spec.ty,
            spec.header
        );
        return Err(if meta.len() < expected {
            FieldError::Truncated {
                path: p(path),
                detail,
            }
        } else {
            FieldError::malformed(path, format!("size mismatch: {detail}"))
        });
    }
    let mut file = std::fs::File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    std::io::Seek::seek(&mut file, std::io::SeekFrom::Start(spec.header))
        .map_err(|e| FieldError::io(path, "cannot read", e))?;
    Ok(RawRows {
        path: p(path),
        file: std::io::BufReader::with_capacity(1 << 16, file),
        ty: spec.ty,
        info: SourceInfo {
            width,
            depth,
            base: match spec.ty {
                RawType::F32 => None,
                RawType::U16 => Some(0),
                RawType::I16 => Some(-32768),
            },
            has_nodata: false,
            spacing: Spacing::Unknown,
            georef: None,
            source: format!("raw little-endian {:?}", spec.ty).to_lowercase(),
        },
        bytes: Vec::new(),
    })
}

impl RowReader for RawRows {
    fn info(&self) -> &SourceInfo {
        &self.info
    }
    fn read_rows(&mut self, n: u32, out: &mut RowBuf) -> Result<()> {
        let count = n as usize * self.info.width as usize;
        self.bytes.resize(count * self.ty.bytes() as usize, 0);
        std::io::Read::read_exact(&mut self.file, &mut self.bytes)
            .map_err(|e| FieldError::io(&self.path, "cannot read", e))?;
        // Samples are little-endian, like every host this crate builds for (see pack::read).
        match (&mut out.values, self.ty) {
            (RowValues::Float(v), RawType::F32) => v.extend(
                self.bytes
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            ),
            (RowValues::Int(q), RawType::U16) => q.extend(
                self.bytes
                    .chunks_exact(2)
                    .map(|b| u16::from_le_bytes([b[0], b[1]])),
            ),
            // i16 -> u16 by flipping the sign bit: q = v + 32768.
            (RowValues::Int(q), RawType::I16) => q.extend(
                self.bytes
                    .chunks_exact(2)
                    .map(|b| u16::from_le_bytes([b[0], b[1]]) ^ 0x8000),
            ),
            _ => unreachable!("the buffer is of the source's kind"),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_specs() {
        assert_eq!(
            "1024x512:f32".parse::<RawSpec>(),
            Ok(RawSpec {
                width: 1024,
                depth: 512,
                ty: RawType::F32,
                header: 0
            })
        );
        assert_eq!(
            "3X4:i16:128".parse::<RawSpec>(),
            Ok(RawSpec {
                width: 3,
                depth: 4,
                ty: RawType::I16,
                header: 128
            })
        );
        for bad in ["", "12", "12x:f32", "2x2:f64", "2x2:u16:x", "2x2:u16:1:2"] {
            assert!(bad.parse::<RawSpec>().is_err(), "{bad}");
        }
    }
}
