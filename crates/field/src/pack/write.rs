//! Writing a pack: to a temporary file beside the target, renamed into place when complete.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::format::{
    PackHeader, SAMPLE_F16X2, SAMPLE_F32, SAMPLE_RGBA8, SAMPLE_TIN, SAMPLE_U8, SAMPLE_U16,
    SECTION_ALIGN, SectionEntry, SectionKind, VERSION,
};
use crate::error::{FieldError, Result};
use crate::field::HeightField;
use crate::grid::{Grid, SampleKind};
use crate::normals::NormalMap;
use crate::pyramid::{CellMipmap, MaxPyramid};
use crate::shadow::ShadowMask;
use crate::texture::Texture;
use crate::tin::Tin;

/// Everything that goes into a pack.
pub struct PackContents<'a> {
    /// The full-resolution field.
    pub field: &'a HeightField,
    /// Its max pyramid (levels 1..).
    pub pyramid: &'a MaxPyramid,
    /// Its per-cell max mipmap (stored levels 1..).
    pub mipmap: &'a CellMipmap,
    /// The colour texture with its mips, if any.
    pub texture: Option<&'a Texture>,
    /// Baked shadows, if any.
    pub shadows: Option<&'a ShadowMask>,
    /// Baked normals, if any.
    pub normals: Option<&'a NormalMap>,
    /// Conservative TINs (any order: they are stored finest first).
    pub tins: &'a [Tin],
    /// What the pack was made from (file name, format, options), shown by `info`.
    pub source: String,
}

fn grid_entry(kind: SectionKind, level: u16, g: &Grid) -> (SectionEntry, &[u8]) {
    let q = g.quant();
    let bytes = g.as_bytes();
    let entry = SectionEntry {
        kind,
        level,
        sample: match g.kind() {
            SampleKind::U16 => SAMPLE_U16,
            SampleKind::F32 => SAMPLE_F32,
        },
        tile_shift: g.layout().shift() as u8,
        width: g.width(),
        depth: g.depth(),
        quant_scale: q.scale,
        quant_offset: q.offset,
        offset: 0,
        length: bytes.len() as u64,
        crc32: 0,
    };
    (entry, bytes)
}

/// Writes `contents` to `path` atomically: the data goes to a temporary file in the same
/// directory, which is synced and renamed over `path` only when everything is written. On any
/// error the temporary file is removed and an existing `path` is left as it was.
///
/// Returns the size of the pack in bytes.
pub fn write_pack(path: &Path, contents: &PackContents<'_>) -> Result<u64> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(FieldError::io(
            path,
            "cannot write: output directory does not exist",
            std::io::Error::from(std::io::ErrorKind::NotFound),
        ));
    }
    let mut parts: Vec<(SectionEntry, &[u8])> = Vec::new();
    parts.push(grid_entry(SectionKind::Heights, 0, contents.field.grid()));
    for (i, g) in contents.pyramid.levels().iter().enumerate() {
        parts.push(grid_entry(SectionKind::Pyramid, (i + 1) as u16, g));
    }
    for (i, g) in contents.mipmap.levels().iter().enumerate() {
        parts.push(grid_entry(SectionKind::CellMip, (i + 1) as u16, g));
    }
    if let Some(t) = contents.texture {
        for (i, l) in t.levels().iter().enumerate() {
            let bytes = l.as_bytes();
            let entry = SectionEntry {
                kind: SectionKind::Texture,
                level: i as u16,
                sample: SAMPLE_RGBA8,
                tile_shift: 0,
                width: l.width(),
                depth: l.height(),
                quant_scale: 1.0,
                quant_offset: 0.0,
                offset: 0,
                length: bytes.len() as u64,
                crc32: 0,
            };
            parts.push((entry, bytes));
        }
    }
    if let Some(m) = contents.shadows {
        let sun = m.sun();
        parts.push((
            SectionEntry {
                kind: SectionKind::ShadowMask,
                level: 0,
                sample: SAMPLE_U8,
                tile_shift: 0,
                width: m.width(),
                depth: m.depth(),
                quant_scale: sun.azimuth_deg,
                quant_offset: sun.elevation_deg,
                offset: 0,
                length: m.as_bytes().len() as u64,
                crc32: 0,
            },
            m.as_bytes(),
        ));
    }
    if let Some(m) = contents.normals {
        parts.push((
            SectionEntry {
                kind: SectionKind::Normals,
                level: 0,
                sample: SAMPLE_F16X2,
                tile_shift: 0,
                width: m.width(),
                depth: m.depth(),
                quant_scale: 1.0,
                quant_offset: 0.0,
                offset: 0,
                length: m.as_bytes().len() as u64,
                crc32: 0,
            },
            m.as_bytes(),
        ));
    }
    let mut tins: Vec<&Tin> = contents.tins.iter().collect();
    tins.sort_by_key(|t| std::cmp::Reverse(t.len()));
    let tin_bytes: Vec<Vec<u8>> = tins.iter().map(|t| t.to_bytes()).collect();
    for (i, (t, bytes)) in tins.iter().zip(&tin_bytes).enumerate() {
        parts.push((
            SectionEntry {
                kind: SectionKind::Tin,
                level: i as u16 + 1,
                sample: SAMPLE_TIN,
                tile_shift: 0,
                width: t.vertices.len() as u32,
                depth: t.len() as u32,
                quant_scale: t.max_error,
                quant_offset: t.max_lift,
                offset: 0,
                length: bytes.len() as u64,
                crc32: 0,
            },
            bytes,
        ));
    }
    let (h_min, h_max) = contents.field.height_range();
    let mut header = PackHeader {
        version: VERSION,
        width: contents.field.width(),
        depth: contents.field.depth(),
        cell: contents.field.cell(),
        h_min,
        h_max,
        source: contents.source.clone(),
        sections: Vec::new(),
    };
    let mut offset =
        (super::format::FIXED_HEADER + super::format::SECTION_ENTRY * parts.len()) as u64;
    for (e, _) in &mut parts {
        offset = offset.div_ceil(SECTION_ALIGN) * SECTION_ALIGN;
        e.offset = offset;
        offset += e.length;
    }
    // Checksums in parallel: they are the one pass over all data besides the write itself.
    let bytes: Vec<&[u8]> = parts.iter().map(|(_, b)| *b).collect();
    for ((e, _), crc) in parts.iter_mut().zip(super::format::crc32_parallel(&bytes)) {
        e.crc32 = crc;
    }
    header.sections = parts.iter().map(|(e, _)| e.clone()).collect();

    let head = header.encode();
    let zeros = vec![0u8; SECTION_ALIGN as usize];
    let pos = crate::atomic::write_atomically(path, |w| {
        w.write_all(&head)?;
        let mut pos = head.len() as u64;
        for (e, bytes) in &parts {
            w.write_all(&zeros[..(e.offset - pos) as usize])?;
            w.write_all(bytes)?;
            pos = e.offset + e.length;
        }
        Ok(pos)
    })
    .map_err(|e| FieldError::io(path, "cannot write", e))?;
    Ok(pos)
}
