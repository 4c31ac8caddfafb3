//! Raw little-endian samples with dimensions and header size from the command line.

use std::path::Path;
use std::str::FromStr;

use super::{Decoded, Spacing, Values, check_dims, p};
use crate::error::{FieldError, Result};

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

pub(crate) fn decode(path: &Path, spec: &RawSpec) -> Result<Decoded> {
    let (width, depth) = check_dims(path, spec.width, spec.depth, spec.ty.bytes())?;
    let n = width as usize * depth as usize;
    let expected = spec.header + n as u64 * spec.ty.bytes();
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
    // Read straight into the sample vector (no second copy of a possibly huge file).
    let mut file = std::fs::File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    let rerr = |e| FieldError::io(path, "cannot read", e);
    std::io::Seek::seek(&mut file, std::io::SeekFrom::Start(spec.header)).map_err(rerr)?;
    let cap = crate::grid::padded_capacity(width, depth);
    let values = match spec.ty {
        RawType::F32 => {
            let mut v = Vec::<f32>::with_capacity(cap);
            v.resize(n, 0.0);
            std::io::Read::read_exact(&mut file, bytemuck::cast_slice_mut(&mut v)).map_err(rerr)?;
            // Samples are little-endian, like every host this crate builds for (see pack::read).
            Values::Float(v)
        }
        RawType::U16 | RawType::I16 => {
            let mut q = Vec::<u16>::with_capacity(cap);
            q.resize(n, 0);
            std::io::Read::read_exact(&mut file, bytemuck::cast_slice_mut(&mut q)).map_err(rerr)?;
            if spec.ty == RawType::I16 {
                // i16 -> u16 by flipping the sign bit: q = v + 32768.
                q.iter_mut().for_each(|x| *x ^= 0x8000);
                Values::Int { q, base: -32768 }
            } else {
                Values::Int { q, base: 0 }
            }
        }
    };
    Ok(Decoded {
        width,
        depth,
        values,
        nodata: None,
        spacing: Spacing::Unknown,
        source: format!("raw little-endian {:?}", spec.ty).to_lowercase(),
    })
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
