//! Writing a pack: to a temporary file beside the target, renamed into place when complete.
//!
//! [`PackWriter`] writes one section after another, each in as many pieces as its producer
//! likes (a streamed `prep` writes a band of rows at a time and never holds a whole section);
//! [`write_pack`] writes a pack whose contents are all in memory through the same writer, so
//! both lay out and checksum a pack the same way, byte for byte.

use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use super::format::{
    FIXED_HEADER, PackHeader, SAMPLE_F16X2, SAMPLE_F32, SAMPLE_RGBA8, SAMPLE_TIN, SAMPLE_U8,
    SAMPLE_U16, SECTION_ALIGN, SECTION_ENTRY, SectionEntry, SectionKind, VERSION,
};
use crate::error::{FieldError, Result};
use crate::field::HeightField;
use crate::grid::{Grid, Quant, SampleKind};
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

/// The entry of a grid section of `kind` and `level`: `width x depth` samples of `sample`
/// in tiles of `2^shift`, quantized by `quant` (offset and checksum are the writer's).
pub fn grid_section(
    kind: SectionKind,
    level: u16,
    (width, depth): (u32, u32),
    sample: SampleKind,
    quant: Quant,
    shift: u32,
) -> SectionEntry {
    let layout = crate::layout::TileLayout::new(width, depth, shift);
    SectionEntry {
        kind,
        level,
        sample: match sample {
            SampleKind::U16 => SAMPLE_U16,
            SampleKind::F32 => SAMPLE_F32,
        },
        tile_shift: shift as u8,
        width,
        depth,
        quant_scale: quant.scale,
        quant_offset: quant.offset,
        offset: 0,
        length: (layout.storage_len() * sample.bytes()) as u64,
        crc32: 0,
    }
}

fn grid_entry(kind: SectionKind, level: u16, g: &Grid) -> (SectionEntry, &[u8]) {
    let entry = grid_section(
        kind,
        level,
        (g.width(), g.depth()),
        g.kind(),
        g.quant(),
        g.layout().shift(),
    );
    debug_assert_eq!(entry.length, g.as_bytes().len() as u64);
    (entry, g.as_bytes())
}

/// What the fixed header says besides the sections.
#[derive(Clone, Debug, PartialEq)]
pub struct PackMeta {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub depth: u32,
    /// Horizontal spacing.
    pub cell: f64,
    /// Lowest height.
    pub h_min: f32,
    /// Highest height.
    pub h_max: f32,
    /// What the pack was made from.
    pub source: String,
}

/// A pack written section by section into a temporary file beside its path, renamed into
/// place by [`PackWriter::finish`]; dropped unfinished (an error, a panic) the temporary file
/// is removed and an existing pack at the path is left as it was.
///
/// The number of sections is fixed at creation (the header, written last, goes before them);
/// sections go in file order, each begun with its entry (kind, sizes, length), written in
/// pieces whose checksums are combined, and ended. What was written can be read back
/// ([`PackWriter::read_at`]), so that later sections can be built from earlier ones without
/// holding them.
pub struct PackWriter {
    path: PathBuf,
    out: crate::atomic::AtomicFile,
    count: usize,
    sections: Vec<SectionEntry>,
    /// The section being written: its entry, bytes written so far and their checksum.
    open: Option<(SectionEntry, u64, crc32fast::Hasher)>,
    /// End of the data written so far.
    end: u64,
}

impl std::fmt::Debug for PackWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PackWriter")
            .field("path", &self.path)
            .field("sections", &self.sections.len())
            .field("of", &self.count)
            .finish()
    }
}

impl PackWriter {
    /// Starts a pack of exactly `sections` sections at `path`.
    pub fn create(path: &Path, sections: usize) -> Result<PackWriter> {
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
        let out = crate::atomic::AtomicFile::create(path)
            .map_err(|e| FieldError::io(path, "cannot write", e))?;
        Ok(PackWriter {
            path: path.to_path_buf(),
            out,
            count: sections,
            sections: Vec::with_capacity(sections),
            open: None,
            end: (FIXED_HEADER + SECTION_ENTRY * sections) as u64,
        })
    }

    fn io(&self, e: std::io::Error) -> FieldError {
        FieldError::io(&self.path, "cannot write", e)
    }

    /// Begins the next section; returns the offset its data starts at. The entry's `length`
    /// must be what will be written; its offset and checksum are set here.
    ///
    /// # Panics
    /// If a section is open or all `sections` were written (a programming error).
    pub fn begin(&mut self, mut entry: SectionEntry) -> Result<u64> {
        assert!(
            self.open.is_none(),
            "section {} is still open",
            entry.label()
        );
        assert!(
            self.sections.len() < self.count,
            "more than the {} sections announced",
            self.count
        );
        let offset = self.end.div_ceil(SECTION_ALIGN) * SECTION_ALIGN;
        if offset > self.end {
            let zeros = vec![0u8; (offset - self.end) as usize];
            self.out
                .file()
                .write_all_at(&zeros, self.end)
                .map_err(|e| self.io(e))?;
        }
        entry.offset = offset;
        entry.crc32 = 0;
        self.end = offset;
        self.open = Some((entry, 0, crc32fast::Hasher::new()));
        Ok(offset)
    }

    /// Appends `bytes` to the open section (its checksum computed in parallel).
    ///
    /// # Panics
    /// If no section is open, or `bytes` would run past its length.
    pub fn append(&mut self, bytes: &[u8]) -> Result<()> {
        let Some((entry, written, crc)) = &mut self.open else {
            panic!("append with no open section");
        };
        assert!(
            *written + bytes.len() as u64 <= entry.length,
            "section {} gets more than its {} bytes",
            entry.label(),
            entry.length
        );
        let at = entry.offset + *written;
        *written += bytes.len() as u64;
        for h in super::format::crc32_hashers(&[bytes]) {
            crc.combine(&h);
        }
        self.out
            .file()
            .write_all_at(bytes, at)
            .map_err(|e| FieldError::io(&self.path, "cannot write", e))?;
        self.end = at + bytes.len() as u64;
        Ok(())
    }

    /// Ends the open section; returns its entry.
    ///
    /// # Panics
    /// If no section is open or fewer bytes than its length were written.
    pub fn end(&mut self) -> &SectionEntry {
        let Some((mut entry, written, crc)) = self.open.take() else {
            panic!("end with no open section");
        };
        assert_eq!(
            written,
            entry.length,
            "section {} got {written} of its bytes",
            entry.label()
        );
        entry.crc32 = crc.finalize();
        self.sections.push(entry);
        self.sections
            .last()
            .unwrap_or_else(|| unreachable!("just pushed"))
    }

    /// Gives up the open section (its space is reused by the next one).
    pub fn abandon(&mut self) {
        if let Some((entry, _, _)) = self.open.take() {
            self.end = entry.offset;
        }
    }

    /// Writes a whole section at once.
    pub fn section(&mut self, entry: SectionEntry, bytes: &[u8]) -> Result<()> {
        self.begin(entry)?;
        self.append(bytes)?;
        self.end();
        Ok(())
    }

    /// Reads `buf.len()` bytes at `offset` of what was written.
    pub fn read_at(&self, offset: u64, buf: &mut [u8]) -> Result<()> {
        self.out
            .file()
            .read_exact_at(buf, offset)
            .map_err(|e| FieldError::io(&self.path, "cannot read back", e))
    }

    /// The sections ended so far, in file order.
    pub fn sections(&self) -> &[SectionEntry] {
        &self.sections
    }

    /// Writes the header and renames the pack into place; returns its size in bytes.
    ///
    /// # Panics
    /// If a section is open or fewer sections than announced were written.
    pub fn finish(mut self, meta: PackMeta) -> Result<u64> {
        assert!(self.open.is_none(), "a section is still open");
        assert_eq!(
            self.sections.len(),
            self.count,
            "{} of the {} sections announced were written",
            self.sections.len(),
            self.count
        );
        let header = PackHeader {
            version: VERSION,
            width: meta.width,
            depth: meta.depth,
            cell: meta.cell,
            h_min: meta.h_min,
            h_max: meta.h_max,
            source: meta.source,
            sections: std::mem::take(&mut self.sections),
        };
        let head = header.encode();
        let file = self.out.file();
        file.write_all_at(&head, 0).map_err(|e| self.io(e))?;
        // An abandoned section longer than its successor leaves bytes past the end.
        file.set_len(self.end).map_err(|e| self.io(e))?;
        let end = self.end;
        let path = self.path.clone();
        self.out
            .commit()
            .map_err(|e| FieldError::io(&path, "cannot write", e))?;
        Ok(end)
    }
}

/// Writes `contents` to `path` atomically ([`PackWriter`]): on any error the temporary file
/// is removed and an existing `path` is left as it was.
///
/// Returns the size of the pack in bytes.
pub fn write_pack(path: &Path, contents: &PackContents<'_>) -> Result<u64> {
    let mut parts: Vec<(SectionEntry, &[u8])> = Vec::new();
    parts.push(grid_entry(SectionKind::Heights, 0, contents.field.grid()));
    for (i, g) in contents.pyramid.levels().iter().enumerate() {
        parts.push(grid_entry(SectionKind::Pyramid, (i + 1) as u16, g));
    }
    for (i, g) in contents.mipmap.levels().iter().enumerate() {
        parts.push(grid_entry(SectionKind::CellMip, (i + 1) as u16, g));
    }
    if let Some(t) = contents.texture {
        parts.extend(texture_sections(t));
    }
    if let Some(m) = contents.shadows {
        parts.push(shadow_section(m));
    }
    if let Some(m) = contents.normals {
        parts.push(normals_section(m));
    }
    let tin_bytes = tin_sections(contents.tins);
    parts.extend(tin_bytes.iter().map(|(e, b)| (e.clone(), b.as_slice())));
    let (h_min, h_max) = contents.field.height_range();
    let mut w = PackWriter::create(path, parts.len())?;
    for (e, bytes) in parts {
        w.section(e, bytes)?;
    }
    w.finish(PackMeta {
        width: contents.field.width(),
        depth: contents.field.depth(),
        cell: contents.field.cell(),
        h_min,
        h_max,
        source: contents.source.clone(),
    })
}

/// The texture's sections, one a mip level.
pub fn texture_sections(t: &Texture) -> Vec<(SectionEntry, &[u8])> {
    t.levels()
        .iter()
        .enumerate()
        .map(|(i, l)| {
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
            (entry, bytes)
        })
        .collect()
}

/// The shadow mask's section.
pub fn shadow_section(m: &ShadowMask) -> (SectionEntry, &[u8]) {
    let sun = m.sun();
    (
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
    )
}

/// The baked normals' section.
pub fn normals_section(m: &NormalMap) -> (SectionEntry, &[u8]) {
    (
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
    )
}

/// The TINs' sections, finest first (the order `--bound tin --level` numbers them).
pub fn tin_sections(tins: &[Tin]) -> Vec<(SectionEntry, Vec<u8>)> {
    let mut tins: Vec<&Tin> = tins.iter().collect();
    tins.sort_by_key(|t| std::cmp::Reverse(t.len()));
    tins.iter()
        .enumerate()
        .map(|(i, t)| {
            let bytes = t.to_bytes();
            (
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
            )
        })
        .collect()
}
