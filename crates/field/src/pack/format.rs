//! The on-disk layout of a pack (`.hcf`), version 1. All integers and floats little-endian.
//!
//! ```text
//! offset 0     fixed header, 512 bytes
//!   0  magic      8 bytes  "HCFPACK\x1a"
//!   8  version    u32      1
//!  12  header_len u32      512 + 64 * section_count
//!  16  header_crc u32      crc32 of the whole header and section table with this field zeroed
//!  20  sections   u32      section_count
//!  24  width      u32      columns of the field
//!  28  depth      u32      rows
//!  32  cell       f64      horizontal spacing (world units)
//!  40  h_min      f32      lowest height
//!  44  h_max      f32      highest height
//!  48  source     256 bytes  UTF-8, NUL padded: what the pack was made from
//! 512  section table, 64 bytes an entry (below)
//!      sections, each at a multiple of 4096 (page-aligned for mapping)
//! ```
//! A section entry: `kind u16, level u16, sample u8, tile_shift u8, reserved u16, width u32,
//! depth u32, quant_scale f32, quant_offset f32, offset u64, length u64, crc32 u32,
//! reserved 20 bytes`. Grids are stored in their tile layout with padding; the texture's
//! levels row-major RGBA8; a shadow mask one byte per sample, row-major; baked normals two
//! half floats a sample, row-major; a TIN its vertices (three f32) then its triangles (three
//! u32), `width` and `depth` counting them.

use std::path::Path;

use crate::error::FieldError;
use crate::layout::{MAX_TILE_SHIFT, TileLayout};
use crate::tin::Tin;

/// First bytes of every pack.
pub const MAGIC: [u8; 8] = *b"HCFPACK\x1a";
/// The version this build reads and writes.
pub const VERSION: u32 = 1;
/// Bytes of the fixed header.
pub const FIXED_HEADER: usize = 512;
/// Bytes of one section entry.
pub const SECTION_ENTRY: usize = 64;
/// Alignment of every section's data.
pub const SECTION_ALIGN: u64 = 4096;
/// Bytes reserved for the source description.
pub const SOURCE_BYTES: usize = 256;
/// Most sections a reader accepts (a bound on the header size it will parse).
pub const MAX_SECTIONS: u32 = 4096;

/// What a section holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SectionKind {
    /// The full-resolution heights (level 0).
    Heights,
    /// A max-pyramid level (`level >= 1`).
    Pyramid,
    /// A per-cell max mipmap level (`level >= 1`; level 0 is read from the heights).
    CellMip,
    /// A texture mip level, RGBA8.
    Texture,
    /// Baked shadows: one byte per sample, row-major; the entry's `quant_scale` and
    /// `quant_offset` hold the sun's azimuth and elevation in degrees.
    ShadowMask,
    /// Baked normals: per sample the height gradient as two half floats in a little-endian
    /// `u32` (`dy/dx` low), row-major (`hc_field::NormalMap`).
    Normals,
    /// A conservative TIN (`hc_field::Tin`): `width` vertices of three f32, then `depth`
    /// triangles of three u32; `quant_scale` and `quant_offset` hold its error before lifting
    /// and its largest lift; `level` numbers the pack's TINs from the finest (1), as `--bound tin
    /// --level` names them.
    Tin,
}

impl SectionKind {
    pub(crate) fn code(self) -> u16 {
        match self {
            SectionKind::Heights => 1,
            SectionKind::Pyramid => 2,
            SectionKind::CellMip => 3,
            SectionKind::Texture => 4,
            SectionKind::ShadowMask => 5,
            SectionKind::Normals => 6,
            SectionKind::Tin => 7,
        }
    }
    pub(crate) fn from_code(c: u16) -> Option<Self> {
        Some(match c {
            1 => SectionKind::Heights,
            2 => SectionKind::Pyramid,
            3 => SectionKind::CellMip,
            4 => SectionKind::Texture,
            5 => SectionKind::ShadowMask,
            6 => SectionKind::Normals,
            7 => SectionKind::Tin,
            _ => return None,
        })
    }
    /// Name used in messages and `info`.
    pub fn name(self) -> &'static str {
        match self {
            SectionKind::Heights => "heights",
            SectionKind::Pyramid => "pyramid",
            SectionKind::CellMip => "cell-mipmap",
            SectionKind::Texture => "texture",
            SectionKind::ShadowMask => "shadow-mask",
            SectionKind::Normals => "normals",
            SectionKind::Tin => "tin",
        }
    }
}

/// Sample encoding of a section.
pub(crate) const SAMPLE_U16: u8 = 0;
pub(crate) const SAMPLE_F32: u8 = 1;
pub(crate) const SAMPLE_RGBA8: u8 = 2;
pub(crate) const SAMPLE_U8: u8 = 3;
/// Two half floats a sample (baked normals).
pub(crate) const SAMPLE_F16X2: u8 = 4;
/// A TIN's vertices and triangles (`hc_field::Tin`).
pub(crate) const SAMPLE_TIN: u8 = 5;

/// One entry of the section table.
#[derive(Clone, Debug, PartialEq)]
pub struct SectionEntry {
    /// What it holds.
    pub kind: SectionKind,
    /// Pyramid, mipmap or texture level.
    pub level: u16,
    /// Sample encoding (0 u16, 1 f32, 2 RGBA8, 3 u8, 4 two half floats, 5 a TIN).
    pub sample: u8,
    /// Tile shift of a grid section (0 for textures).
    pub tile_shift: u8,
    /// Columns (texels per row for textures).
    pub width: u32,
    /// Rows.
    pub depth: u32,
    /// Quantization of u16 grids.
    pub quant_scale: f32,
    /// Quantization of u16 grids.
    pub quant_offset: f32,
    /// Byte offset of the data in the file.
    pub offset: u64,
    /// Byte length of the data.
    pub length: u64,
    /// crc32 of the data.
    pub crc32: u32,
}

impl SectionEntry {
    /// Name for messages, e.g. `pyramid[3]`.
    pub fn label(&self) -> String {
        format!("{}[{}]", self.kind.name(), self.level)
    }

    pub(crate) fn encode(&self, out: &mut [u8]) {
        out[..SECTION_ENTRY].fill(0);
        out[0..2].copy_from_slice(&self.kind.code().to_le_bytes());
        out[2..4].copy_from_slice(&self.level.to_le_bytes());
        out[4] = self.sample;
        out[5] = self.tile_shift;
        out[8..12].copy_from_slice(&self.width.to_le_bytes());
        out[12..16].copy_from_slice(&self.depth.to_le_bytes());
        out[16..20].copy_from_slice(&self.quant_scale.to_le_bytes());
        out[20..24].copy_from_slice(&self.quant_offset.to_le_bytes());
        out[24..32].copy_from_slice(&self.offset.to_le_bytes());
        out[32..40].copy_from_slice(&self.length.to_le_bytes());
        out[40..44].copy_from_slice(&self.crc32.to_le_bytes());
    }

    /// Checks the entry against what the data it names must be, in a file of `file_len`
    /// bytes: aligned, inside the file, of a known sample encoding that fits its kind, its
    /// length the one its size needs, a u16 grid's quantization usable. The error names the
    /// section ([`EntryError::at`]).
    pub(crate) fn check(&self, file_len: u64) -> Result<(), EntryError> {
        let bad = |why: String| Err(EntryError::Malformed(why));
        if !self.offset.is_multiple_of(SECTION_ALIGN) {
            return bad(format!(
                "offset {} is not {SECTION_ALIGN}-aligned",
                self.offset
            ));
        }
        if self
            .offset
            .checked_add(self.length)
            .is_none_or(|end| end > file_len)
        {
            return Err(EntryError::PastEnd {
                start: self.offset,
                end: self.offset.saturating_add(self.length),
                file_len,
            });
        }
        if self.width == 0 || self.depth == 0 {
            return bad("zero width or depth".into());
        }
        let (w, d) = (u64::from(self.width), u64::from(self.depth));
        let expected = match self.sample {
            SAMPLE_U16 | SAMPLE_F32 => {
                if u32::from(self.tile_shift) > MAX_TILE_SHIFT {
                    return bad(format!("tile shift {} is out of range", self.tile_shift));
                }
                let per = if self.sample == SAMPLE_U16 { 2 } else { 4 };
                TileLayout::new(self.width, self.depth, self.tile_shift.into()).storage_len() as u64
                    * per
            }
            SAMPLE_RGBA8 | SAMPLE_F16X2 => 4 * w * d,
            SAMPLE_TIN => Tin::stored_len(self.width as usize, self.depth as usize),
            SAMPLE_U8 => w * d,
            s => return bad(format!("unknown sample encoding {s}")),
        };
        if self.length != expected {
            return bad(format!("{} bytes, its size needs {expected}", self.length));
        }
        if self.sample == SAMPLE_U16
            && !(self.quant_scale.is_finite()
                && self.quant_scale > 0.0
                && self.quant_offset.is_finite())
        {
            return bad(format!(
                "bad quantization {} / {}",
                self.quant_scale, self.quant_offset
            ));
        }
        let kind = self.kind;
        if (kind == SectionKind::Texture) != (self.sample == SAMPLE_RGBA8)
            || (kind == SectionKind::ShadowMask) != (self.sample == SAMPLE_U8)
            || (kind == SectionKind::Normals) != (self.sample == SAMPLE_F16X2)
            || (kind == SectionKind::Tin) != (self.sample == SAMPLE_TIN)
        {
            return bad("sample encoding does not fit the section kind".into());
        }
        Ok(())
    }

    /// The bytes of the data in the file.
    pub(crate) fn range(&self) -> std::ops::Range<usize> {
        self.offset as usize..(self.offset + self.length) as usize
    }

    /// Decodes an entry; `None` for an unknown kind code.
    pub(crate) fn decode(b: &[u8]) -> Result<Self, u16> {
        let kind_code = u16_at(b, 0);
        let kind = SectionKind::from_code(kind_code).ok_or(kind_code)?;
        Ok(SectionEntry {
            kind,
            level: u16_at(b, 2),
            sample: b[4],
            tile_shift: b[5],
            width: u32_at(b, 8),
            depth: u32_at(b, 12),
            quant_scale: f32::from_le_bytes(arr(b, 16)),
            quant_offset: f32::from_le_bytes(arr(b, 20)),
            offset: u64_at(b, 24),
            length: u64_at(b, 32),
            crc32: u32_at(b, 40),
        })
    }
}

/// Why a section entry does not fit its data ([`SectionEntry::check`]).
#[derive(Debug)]
pub(crate) enum EntryError {
    /// Its bytes run past the file's end.
    PastEnd {
        /// First byte.
        start: u64,
        /// One past the last.
        end: u64,
        /// The file's length.
        file_len: u64,
    },
    /// Anything else: what.
    Malformed(String),
}

impl EntryError {
    /// The error for section `e` of the pack at `path`.
    pub(crate) fn at(self, path: &Path, e: &SectionEntry) -> FieldError {
        match self {
            EntryError::PastEnd {
                start,
                end,
                file_len,
            } => FieldError::Truncated {
                path: path.to_path_buf(),
                detail: format!(
                    "section {} needs bytes {start}..{end} but the file has {file_len}",
                    e.label()
                ),
            },
            EntryError::Malformed(why) => {
                FieldError::malformed(path, format!("section {}: {why}", e.label()))
            }
        }
    }
}

/// The fixed header's fields.
#[derive(Clone, Debug, PartialEq)]
pub struct PackHeader {
    /// Format version.
    pub version: u32,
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
    /// The section table.
    pub sections: Vec<SectionEntry>,
}

impl PackHeader {
    /// Bytes of header plus section table.
    pub fn header_len(&self) -> usize {
        FIXED_HEADER + SECTION_ENTRY * self.sections.len()
    }

    pub(crate) fn encode(&self) -> Vec<u8> {
        let mut b = vec![0u8; self.header_len()];
        b[0..8].copy_from_slice(&MAGIC);
        b[8..12].copy_from_slice(&self.version.to_le_bytes());
        b[12..16].copy_from_slice(&(self.header_len() as u32).to_le_bytes());
        b[20..24].copy_from_slice(&(self.sections.len() as u32).to_le_bytes());
        b[24..28].copy_from_slice(&self.width.to_le_bytes());
        b[28..32].copy_from_slice(&self.depth.to_le_bytes());
        b[32..40].copy_from_slice(&self.cell.to_le_bytes());
        b[40..44].copy_from_slice(&self.h_min.to_le_bytes());
        b[44..48].copy_from_slice(&self.h_max.to_le_bytes());
        let src = truncate_utf8(&self.source, SOURCE_BYTES);
        b[48..48 + src.len()].copy_from_slice(src.as_bytes());
        for (i, s) in self.sections.iter().enumerate() {
            s.encode(&mut b[FIXED_HEADER + i * SECTION_ENTRY..]);
        }
        let crc = crc32fast::hash(&b);
        b[16..20].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// Decodes the header and section table at the start of `b` (a whole pack: its length is
    /// the file's), checking the magic, the version, the table's length against the file, the
    /// header checksum, the field's size and cell. Returns the header and the number of
    /// entries of kinds this build does not know (skipped, not refused: later builds may add
    /// kinds). The inverse of [`PackHeader::encode`].
    pub(crate) fn decode(b: &[u8]) -> Result<(PackHeader, usize), HeaderError> {
        let len = b.len() as u64;
        if len < 8 {
            return Err(HeaderError::Short(format!(
                "{len} bytes, shorter than the magic"
            )));
        }
        if b[0..8] != MAGIC {
            return Err(HeaderError::Magic);
        }
        if len < FIXED_HEADER as u64 {
            return Err(HeaderError::Short(format!(
                "{len} bytes, shorter than the {FIXED_HEADER}-byte header"
            )));
        }
        let version = u32_at(b, 8);
        if version != VERSION {
            return Err(HeaderError::Version(version));
        }
        let header_len = u32_at(b, 12) as usize;
        let count = u32_at(b, 20);
        if count > MAX_SECTIONS || header_len != FIXED_HEADER + SECTION_ENTRY * count as usize {
            return Err(HeaderError::Malformed(format!(
                "header length {header_len} does not fit {count} sections"
            )));
        }
        if (header_len as u64) > len {
            return Err(HeaderError::Short(format!(
                "{len} bytes, shorter than the {header_len}-byte header"
            )));
        }
        let mut head = b[..header_len].to_vec();
        let expected = u32_at(&head, 16);
        head[16..20].fill(0);
        let found = crc32fast::hash(&head);
        if found != expected {
            return Err(HeaderError::Checksum { found, expected });
        }
        let (width, depth, cell) = (u32_at(&head, 24), u32_at(&head, 28), f64_at(&head, 32));
        if width == 0 || depth == 0 || u64::from(width) * u64::from(depth) > (1u64 << 40) {
            return Err(HeaderError::Dimensions { width, depth });
        }
        if !(cell.is_finite() && cell > 0.0) {
            return Err(HeaderError::Malformed(format!(
                "cell size {cell} is not positive"
            )));
        }
        let src = &head[48..48 + SOURCE_BYTES];
        let src_end = src.iter().position(|&b| b == 0).unwrap_or(SOURCE_BYTES);
        let mut sections = Vec::with_capacity(count as usize);
        let mut unknown = 0;
        for i in 0..count as usize {
            match SectionEntry::decode(&head[FIXED_HEADER + i * SECTION_ENTRY..]) {
                Ok(e) => sections.push(e),
                Err(_) => unknown += 1,
            }
        }
        let header = PackHeader {
            version,
            width,
            depth,
            cell,
            h_min: f32_at(&head, 40),
            h_max: f32_at(&head, 44),
            source: String::from_utf8_lossy(&src[..src_end]).into_owned(),
            sections,
        };
        Ok((header, unknown))
    }
}

/// Why a pack's header does not decode ([`PackHeader::decode`]); the reader names the file
/// ([`HeaderError::at`]).
#[derive(Debug)]
pub(crate) enum HeaderError {
    /// The file ends first: how.
    Short(String),
    /// Not a pack's magic.
    Magic,
    /// A format version this build does not read.
    Version(u32),
    /// The checksum over the header and table differs.
    Checksum {
        /// Computed.
        found: u32,
        /// Stored.
        expected: u32,
    },
    /// The field's size is not usable.
    Dimensions {
        /// Columns.
        width: u32,
        /// Rows.
        depth: u32,
    },
    /// Anything else: what.
    Malformed(String),
}

impl HeaderError {
    /// The error for the pack at `path`.
    pub(crate) fn at(self, path: &Path) -> FieldError {
        let path = path.to_path_buf();
        match self {
            HeaderError::Short(detail) => FieldError::Truncated { path, detail },
            HeaderError::Magic => FieldError::BadMagic {
                path,
                format: "heightcast pack",
            },
            HeaderError::Version(found) => FieldError::UnsupportedVersion {
                path,
                found,
                supported: VERSION,
            },
            HeaderError::Checksum { found, expected } => FieldError::Checksum {
                path,
                section: "header".into(),
                found,
                expected,
            },
            HeaderError::Dimensions { width, depth } => FieldError::BadDimensions {
                path,
                width: width.into(),
                depth: depth.into(),
                why: "not a usable field size",
            },
            HeaderError::Malformed(detail) => FieldError::malformed(path, detail),
        }
    }
}

fn truncate_utf8(s: &str, max: usize) -> &str {
    if s.len() <= max {
        return s;
    }
    let mut end = max;
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

fn arr<const N: usize>(b: &[u8], at: usize) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&b[at..at + N]);
    a
}
pub(crate) fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(arr(b, at))
}
pub(crate) fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(arr(b, at))
}
pub(crate) fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(arr(b, at))
}
pub(crate) fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(arr(b, at))
}
pub(crate) fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_le_bytes(arr(b, at))
}

/// Bytes one checksum job reads: large enough that combining is negligible, small enough
/// that one large section (a pyramid's level 1 is a quarter of the heights) spreads over every
/// core.
const CRC_CHUNK: usize = 4 << 20;

/// The crc32 of each of `parts`, computed in parallel over chunks of all of them and combined
/// (crc32 of a concatenation from the parts' crcs and lengths): what the writer records and
/// what the reader checks.
pub(crate) fn crc32_parallel(parts: &[&[u8]]) -> Vec<u32> {
    crc32_hashers(parts)
        .into_iter()
        .map(crc32fast::Hasher::finalize)
        .collect()
}

/// [`crc32_parallel`]'s hashers, before finalizing: a section written in pieces combines the
/// pieces' hashers in order.
pub(crate) fn crc32_hashers(parts: &[&[u8]]) -> Vec<crc32fast::Hasher> {
    use rayon::prelude::{IntoParallelIterator, ParallelIterator};
    let jobs: Vec<(usize, &[u8])> = parts
        .iter()
        .enumerate()
        .flat_map(|(i, p)| {
            // An empty part still gets its (empty) hasher.
            let n = p.len().div_ceil(CRC_CHUNK).max(1);
            (0..n).map(move |k| {
                (
                    i,
                    &p[(k * CRC_CHUNK).min(p.len())..((k + 1) * CRC_CHUNK).min(p.len())],
                )
            })
        })
        .collect();
    let hashed: Vec<(usize, crc32fast::Hasher)> = jobs
        .into_par_iter()
        .map(|(i, bytes)| {
            let mut h = crc32fast::Hasher::new();
            h.update(bytes);
            (i, h)
        })
        .collect();
    let mut out: Vec<Option<crc32fast::Hasher>> = vec![None; parts.len()];
    // In order: chunks of a part are consecutive and combined left to right.
    for (i, h) in hashed {
        match &mut out[i] {
            Some(acc) => acc.combine(&h),
            slot @ None => *slot = Some(h),
        }
    }
    out.into_iter().map(Option::unwrap_or_default).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(
        kind: SectionKind,
        sample: u8,
        w: u32,
        d: u32,
        offset: u64,
        length: u64,
    ) -> SectionEntry {
        SectionEntry {
            kind,
            level: 0,
            sample,
            tile_shift: 0,
            width: w,
            depth: d,
            quant_scale: 1.0,
            quant_offset: 0.0,
            offset,
            length,
            crc32: 0xdead_beef,
        }
    }

    fn header() -> PackHeader {
        PackHeader {
            version: VERSION,
            width: 3,
            depth: 2,
            cell: 10.0,
            h_min: -1.5,
            h_max: 7.25,
            source: "héights.png".into(),
            sections: vec![
                entry(SectionKind::Heights, SAMPLE_F32, 3, 2, 4096, 24),
                entry(SectionKind::ShadowMask, SAMPLE_U8, 3, 2, 8192, 6),
            ],
        }
    }

    #[test]
    fn decode_is_the_inverse_of_encode() {
        let h = header();
        let mut b = h.encode();
        assert_eq!(PackHeader::decode(&b).unwrap(), (h.clone(), 0));
        // An entry of a kind this build does not know is counted and skipped.
        let mut with_unknown = PackHeader {
            sections: vec![h.sections[0].clone(); 2],
            ..h.clone()
        }
        .encode();
        with_unknown[FIXED_HEADER + SECTION_ENTRY..][..2].copy_from_slice(&999u16.to_le_bytes());
        with_unknown[16..20].fill(0);
        let crc = crc32fast::hash(&with_unknown);
        with_unknown[16..20].copy_from_slice(&crc.to_le_bytes());
        let (got, unknown) = PackHeader::decode(&with_unknown).unwrap();
        assert_eq!((got.sections.len(), unknown), (1, 1));
        // Every damaged field is refused, each for its own reason.
        let bad = |b: &[u8]| PackHeader::decode(b).unwrap_err();
        assert!(matches!(bad(&b[..7]), HeaderError::Short(_)));
        assert!(matches!(bad(&b[..100]), HeaderError::Short(_)));
        assert!(matches!(
            bad(&b[..FIXED_HEADER + 10]),
            HeaderError::Short(_)
        ));
        b[20] ^= 1;
        assert!(matches!(bad(&b), HeaderError::Malformed(_)));
        b[20] ^= 1;
        b[40] ^= 1;
        assert!(matches!(bad(&b), HeaderError::Checksum { .. }));
        b[40] ^= 1;
        b[8] = 2;
        assert!(matches!(bad(&b), HeaderError::Version(2)));
        b[0] = b'X';
        assert!(matches!(bad(&b), HeaderError::Magic));
        let zero_wide = PackHeader {
            width: 0,
            ..h.clone()
        }
        .encode();
        assert!(matches!(bad(&zero_wide), HeaderError::Dimensions { .. }));
        let no_cell = PackHeader { cell: -1.0, ..h }.encode();
        assert!(matches!(bad(&no_cell), HeaderError::Malformed(_)));
    }

    #[test]
    fn entries_are_checked_against_their_data() {
        let ok = entry(SectionKind::Heights, SAMPLE_F32, 3, 2, 4096, 24);
        assert!(ok.check(8192).is_ok());
        let why = |e: SectionEntry, len: u64| match e.check(len) {
            Err(EntryError::Malformed(w)) => w,
            other => panic!("{other:?}"),
        };
        assert!(matches!(
            ok.check(4100),
            Err(EntryError::PastEnd { end: 4120, .. })
        ));
        assert!(
            why(
                SectionEntry {
                    offset: 4097,
                    ..ok.clone()
                },
                8192
            )
            .contains("aligned")
        );
        assert!(
            why(
                SectionEntry {
                    length: 25,
                    ..ok.clone()
                },
                8192
            )
            .contains("its size needs 24")
        );
        assert!(
            why(
                SectionEntry {
                    sample: 9,
                    ..ok.clone()
                },
                8192
            )
            .contains("unknown sample")
        );
        assert!(
            why(
                SectionEntry {
                    width: 0,
                    ..ok.clone()
                },
                8192
            )
            .contains("zero width")
        );
        let u16_grid = SectionEntry {
            sample: SAMPLE_U16,
            length: 12,
            quant_scale: 0.0,
            ..ok.clone()
        };
        assert!(why(u16_grid, 8192).contains("quantization"));
        let mask_as_f32 = SectionEntry {
            kind: SectionKind::ShadowMask,
            ..ok
        };
        assert!(why(mask_as_f32, 8192).contains("does not fit the section kind"));
    }

    #[test]
    fn parallel_crc_is_the_crc_of_each_part() {
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        let mut byte = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s as u8
        };
        // Lengths around the chunk size, and an empty part.
        let lens = [0, 1, CRC_CHUNK - 1, CRC_CHUNK, 2 * CRC_CHUNK + 17, 4096];
        let data: Vec<Vec<u8>> = lens
            .iter()
            .map(|&n| (0..n).map(|_| byte()).collect())
            .collect();
        let parts: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
        let got = crc32_parallel(&parts);
        for (p, c) in parts.iter().zip(got) {
            assert_eq!(c, crc32fast::hash(p), "{} bytes", p.len());
        }
    }
}
