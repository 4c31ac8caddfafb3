//! Writing generated terrains: 16-bit greyscale PNG or raw little-endian f32, atomically.

use std::io::Write;
use std::path::Path;

use hc_field::write_atomically as atomically;

/// Writes a 16-bit greyscale PNG (fast compression: these files are large and temporary).
pub fn write_png16(path: &Path, width: u32, depth: u32, samples: &[u16]) -> std::io::Result<()> {
    assert_eq!(samples.len(), width as usize * depth as usize);
    atomically(path, |w| {
        let mut enc = png::Encoder::new(w, width, depth);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        enc.set_compression(png::Compression::Fast);
        let mut writer = enc.write_header().map_err(std::io::Error::other)?;
        let mut stream = writer.stream_writer().map_err(std::io::Error::other)?;
        let mut row = Vec::with_capacity(2 * width as usize);
        for r in samples.chunks_exact(width as usize) {
            row.clear();
            row.extend(r.iter().flat_map(|v| v.to_be_bytes()));
            stream.write_all(&row)?;
        }
        stream.finish().map_err(std::io::Error::other)?;
        Ok(())
    })
}

/// Writes raw little-endian f32 heights, `scale` units per sample unit.
pub fn write_raw_f32(path: &Path, samples: &[u16], scale: f32) -> std::io::Result<()> {
    atomically(path, |w| {
        for chunk in samples.chunks(1 << 16) {
            let bytes: Vec<u8> = chunk
                .iter()
                .flat_map(|&v| (f32::from(v) * scale).to_le_bytes())
                .collect();
            w.write_all(&bytes)?;
        }
        Ok(())
    })
}
