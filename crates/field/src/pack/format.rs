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
        let lens = [
            0,
            1,
            super::CRC_CHUNK - 1,
            super::CRC_CHUNK,
            2 * super::CRC_CHUNK + 17,
            4096,
        ];
        let data: Vec<Vec<u8>> = lens
            .iter()
            .map(|&n| (0..n).map(|_| byte()).collect())
            .collect();
        let parts: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
        let got = super::crc32_parallel(&parts);
        for (p, c) in parts.iter().zip(got) {
            assert_eq!(c, crc32fast::hash(p), "{} bytes", p.len());
        }
    }
}
