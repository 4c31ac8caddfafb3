//! SRTM `.hgt` tiles: big-endian i16, 1201 x 1201 (3 arc-seconds) or 3601 x 3601 (1 arc-second),
//! row 0 at the north edge, voids -32768. The tile's latitude comes from its name (`N46W122`).

use std::path::Path;

use super::{Georef, RowBuf, RowReader, RowValues, SourceInfo, Spacing, p};
use hc_field::{FieldError, Result};

const VOID: i16 = -32768;

/// An SRTM tile, row by row.
pub(crate) struct HgtRows {
    path: std::path::PathBuf,
    file: std::io::BufReader<std::fs::File>,
    info: SourceInfo,
    bytes: Vec<u8>,
}

pub(crate) fn open(path: &Path) -> Result<HgtRows> {
    let file = std::fs::File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    let len = file
        .metadata()
        .map_err(|e| FieldError::io(path, "cannot open", e))?
        .len();
    let side: u32 = match len {
        n if n == 1201 * 1201 * 2 => 1201,
        n if n == 3601 * 3601 * 2 => 3601,
        n => {
            return Err(FieldError::malformed(
                path,
                format!(
                    "{n} bytes is not an SRTM tile (1201x1201 needs {} bytes, 3601x3601 needs {})",
                    1201 * 1201 * 2,
                    3601 * 3601 * 2
                ),
            ));
        }
    };
    let arc = if side == 1201 { 3.0 } else { 1.0 } / 3600.0;
    let corner = corner_from_name(path);
    let spacing = match corner {
        Some((lat, _)) => Spacing::Degrees {
            dx_deg: arc,
            dz_deg: arc,
            lat_deg: lat + 0.5,
        },
        None => Spacing::Unknown,
    };
    // Sample (0, 0) is the north-west corner: the tile spans its name's degree square.
    let georef = corner.map(|(lat, lon)| Georef {
        x0: lon,
        y0: lat + 1.0,
        dx: arc,
        dy: arc,
        degrees: true,
    });
    Ok(HgtRows {
        path: p(path),
        file: std::io::BufReader::with_capacity(1 << 16, file),
        info: SourceInfo {
            width: side,
            depth: side,
            base: Some(-32768),
            has_nodata: true,
            spacing,
            georef,
            source: format!(
                "SRTM hgt {side}x{side} (big-endian i16, {} arc-second)",
                if side == 1201 { 3 } else { 1 }
            ),
        },
        bytes: Vec::new(),
    })
}

impl RowReader for HgtRows {
    fn info(&self) -> &SourceInfo {
        &self.info
    }
    fn read_rows(&mut self, n: u32, out: &mut RowBuf) -> Result<()> {
        self.bytes
            .resize(n as usize * self.info.width as usize * 2, 0);
        std::io::Read::read_exact(&mut self.file, &mut self.bytes)
            .map_err(|e| FieldError::io(&self.path, "cannot read", e))?;
        let RowValues::Int(q) = &mut out.values else {
            unreachable!("an SRTM tile's rows are integers")
        };
        for b in self.bytes.chunks_exact(2) {
            let v = i16::from_be_bytes([b[0], b[1]]);
            out.mask.push(v == VOID);
            q.push((v as u16) ^ 0x8000);
        }
        Ok(())
    }
}

/// South edge latitude from an SRTM name such as `N46W122.hgt` or `s12e044.hgt`.
fn latitude_from_name(path: &Path) -> Option<f64> {
    let name = p(path).file_stem()?.to_str()?.to_ascii_uppercase();
    let sign = match name.as_bytes().first()? {
        b'N' => 1.0,
        b'S' => -1.0,
        _ => return None,
    };
    let digits: String = name[1..].chars().take_while(char::is_ascii_digit).collect();
    let lat: f64 = digits.parse().ok()?;
    (lat <= 90.0).then_some(sign * lat)
}

/// South-west corner (latitude, longitude) from an SRTM name such as `N46W122.hgt`.
fn corner_from_name(path: &Path) -> Option<(f64, f64)> {
    let lat = latitude_from_name(path)?;
    let name = p(path).file_stem()?.to_str()?.to_ascii_uppercase();
    let rest = name[1..].trim_start_matches(|c: char| c.is_ascii_digit());
    let sign = match rest.as_bytes().first()? {
        b'E' => 1.0,
        b'W' => -1.0,
        _ => return None,
    };
    let digits: String = rest[1..].chars().take_while(char::is_ascii_digit).collect();
    let lon: f64 = digits.parse().ok()?;
    (lon <= 180.0).then_some((lat, sign * lon))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latitude_from_srtm_names() {
        assert_eq!(latitude_from_name(Path::new("/x/N46W122.hgt")), Some(46.0));
        assert_eq!(latitude_from_name(Path::new("s12e044.hgt")), Some(-12.0));
        assert_eq!(latitude_from_name(Path::new("tile.hgt")), None);
        assert_eq!(
            corner_from_name(Path::new("N46W122.hgt")),
            Some((46.0, -122.0))
        );
        assert_eq!(
            corner_from_name(Path::new("s12e044.hgt")),
            Some((-12.0, 44.0))
        );
    }
}
