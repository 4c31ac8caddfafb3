//! Writing generated terrains: 16-bit greyscale PNG or raw little-endian f32, atomically, from
//! a whole terrain or a band of rows at a time.

use std::io::Write;
use std::path::Path;

use hc_field::write_atomically as atomically;

/// Writes a 16-bit greyscale PNG (fast compression: these files are large and temporary).
pub fn write_png16(path: &Path, width: u32, depth: u32, samples: &[u16]) -> std::io::Result<()> {
    assert_eq!(samples.len(), width as usize * depth as usize);
    let mut rows = samples.chunks_exact(width as usize);
    write_png16_rows(path, width, depth, &mut |out| {
        out.extend_from_slice(rows.next().unwrap_or_default());
    })
}

/// [`write_png16`] with rows from `next_row`, called once a row to append its samples.
pub fn write_png16_rows(
    path: &Path,
    width: u32,
    depth: u32,
    next_row: &mut dyn FnMut(&mut Vec<u16>),
) -> std::io::Result<()> {
    atomically(path, |w| {
        let mut enc = png::Encoder::new(w, width, depth);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        enc.set_compression(png::Compression::Fast);
        let mut writer = enc.write_header().map_err(std::io::Error::other)?;
        let mut stream = writer.stream_writer().map_err(std::io::Error::other)?;
        let mut row = Vec::with_capacity(2 * width as usize);
        let mut q = Vec::with_capacity(width as usize);
        for _ in 0..depth {
            q.clear();
            next_row(&mut q);
            row.clear();
            row.extend(q.iter().flat_map(|v| v.to_be_bytes()));
            stream.write_all(&row)?;
        }
        stream.finish().map_err(std::io::Error::other)?;
        Ok(())
    })
}

/// Writes raw little-endian f32 heights, `scale` units per sample unit.
pub fn write_raw_f32(path: &Path, samples: &[u16], scale: f32) -> std::io::Result<()> {
    let mut chunks = samples.chunks(1 << 16);
    let n = samples.len().div_ceil(1 << 16);
    write_raw_f32_rows(path, n, scale, &mut |out| {
        out.extend_from_slice(chunks.next().unwrap_or_default());
    })
}

/// [`write_raw_f32`] of `bands` bands from `next_band`, called once a band to append its
/// samples.
pub fn write_raw_f32_rows(
    path: &Path,
    bands: usize,
    scale: f32,
    next_band: &mut dyn FnMut(&mut Vec<u16>),
) -> std::io::Result<()> {
    atomically(path, |w| {
        let mut q = Vec::new();
        for _ in 0..bands {
            q.clear();
            next_band(&mut q);
            let bytes: Vec<u8> = q
                .iter()
                .flat_map(|&v| (f32::from(v) * scale).to_le_bytes())
                .collect();
            w.write_all(&bytes)?;
        }
        Ok(())
    })
}
