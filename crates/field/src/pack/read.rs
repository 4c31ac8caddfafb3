//! Opening a pack: map the file, check the header, wrap the sections without reading them.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use memmap2::Mmap;

use super::format::{
    FIXED_HEADER, MAGIC, MAX_SECTIONS, PackHeader, SAMPLE_F16X2, SAMPLE_F32, SAMPLE_RGBA8,
    SAMPLE_TIN, SAMPLE_U8, SAMPLE_U16, SECTION_ALIGN, SECTION_ENTRY, SOURCE_BYTES, SectionEntry,
    SectionKind, VERSION, f32_at, f64_at, u32_at,
};
use crate::error::{FieldError, Result};
use crate::field::HeightField;
use crate::grid::{Grid, Quant, SampleKind, Store};
use crate::layout::{MAX_TILE_SHIFT, TileLayout};
use crate::normals::NormalMap;
use crate::pyramid::{CellMipmap, MaxPyramid, mipmap_sizes, pyramid_sizes};
use crate::shadow::{ShadowMask, Sun};
use crate::texture::{MipLevel, Texture};
use crate::tin::Tin;

#[cfg(not(target_endian = "little"))]
compile_error!(
    "pack sections are mapped as little-endian samples; big-endian hosts are not supported"
);

/// What a checksum pass read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Checked {
    /// Sections checked.
    pub sections: usize,
    /// Their bytes.
    pub bytes: u64,
}

/// An open pack: the header parsed and checked, every section mapped, the bounding sections'
/// checksums checked when opened for rendering.
pub struct Pack {
    path: PathBuf,
    /// The file, for dropping its pages from the page cache ([`Pack::evict`]).
    file: File,
    map: Arc<Mmap>,
    header: PackHeader,
    field: HeightField,
    pyramid: MaxPyramid,
    mipmap: CellMipmap,
    texture: Option<Texture>,
    shadows: Option<ShadowMask>,
    normals: Option<NormalMap>,
    tins: Vec<Tin>,
    unknown_sections: usize,
}

impl std::fmt::Debug for Pack {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pack")
            .field("path", &self.path)
            .field("header", &self.header)
            .finish()
    }
}

impl Pack {
    /// Opens `path` for rendering: [`Pack::open_unverified`], then the checksums of the
    /// sections that bound the surface ([`Pack::verify_bounds`]). Every traversal but the naive
    /// one skips space by trusting those bounds, so a damaged level could hide real hits, the
    /// one failure a renderer must not have; the heights and the shading sections are not read
    /// here (damage there changes the picture, not what is found): [`Pack::verify`] reads them.
    ///
    /// The bounds are under 1.5 bytes a sample in all, read in parallel; `heightcast info`
    /// prints what the check costs.
    ///
    /// It also reads the TINs (their checksums are among the bounds'): each is checked to
    /// tile the field ([`Tin::check`]) before anything indexes it.
    pub fn open(path: &Path) -> Result<Pack> {
        let mut pack = Self::open_unverified(path)?;
        pack.verify_bounds()?;
        pack.tins = pack.read_tins()?;
        Ok(pack)
    }

    /// The TIN sections, parsed and checked, finest first.
    fn read_tins(&self) -> Result<Vec<Tin>> {
        let mut entries: Vec<&SectionEntry> = self
            .header
            .sections
            .iter()
            .filter(|e| e.kind == SectionKind::Tin)
            .collect();
        entries.sort_by_key(|e| e.level);
        let mut tins = Vec::with_capacity(entries.len());
        for (i, e) in entries.iter().enumerate() {
            let bad = |why: String| {
                FieldError::malformed(&self.path, format!("section {}: {why}", e.label()))
            };
            if usize::from(e.level) != i + 1 {
                return Err(bad(format!(
                    "TINs are numbered 1.. without gaps; this is number {}",
                    i + 1
                )));
            }
            let bytes = &self.map[e.offset as usize..(e.offset + e.length) as usize];
            let tin = Tin::from_bytes(
                bytes,
                e.width as usize,
                e.depth as usize,
                e.quant_scale,
                e.quant_offset,
            )
            .ok_or_else(|| bad("its length does not fit its counts".into()))?;
            tin.check(self.header.width, self.header.depth)
                .map_err(bad)?;
            if let Some(prev) = tins.last().map(Tin::len).filter(|&p| tin.len() > p) {
                return Err(bad(format!(
                    "{} triangles after a TIN of {prev}: TINs go finest first",
                    tin.len()
                )));
            }
            tins.push(tin);
        }
        Ok(tins)
    }

    /// Maps `path` and checks its header and section table (magic, version, header checksum,
    /// sizes, alignment, consistency of the levels). Section data is not read: for inspecting
    /// a pack (`heightcast info`), not for rendering from it ([`Pack::open`]).
    pub fn open_unverified(path: &Path) -> Result<Pack> {
        let file = File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
        let file_len = file
            .metadata()
            .map_err(|e| FieldError::io(path, "cannot open", e))?
            .len();
        let trunc = |detail: String| FieldError::Truncated {
            path: path.to_path_buf(),
            detail,
        };
        if file_len < 8 {
            return Err(trunc(format!("{file_len} bytes, shorter than the magic")));
        }
        // SAFETY: the map is read-only and private to this process. Another process truncating
        // or rewriting the file while it is mapped would break this (SIGBUS or changed data),
        // which is why packs are only ever replaced by rename, never rewritten in place.
        let map = unsafe { Mmap::map(&file) }.map_err(|e| FieldError::io(path, "cannot map", e))?;
        let map = Arc::new(map);
        if map[0..8] != MAGIC {
            return Err(FieldError::BadMagic {
                path: path.to_path_buf(),
                format: "heightcast pack",
            });
        }
        if file_len < FIXED_HEADER as u64 {
            return Err(trunc(format!(
                "{file_len} bytes, shorter than the {FIXED_HEADER}-byte header"
            )));
        }
        let version = u32_at(&map, 8);
        if version != VERSION {
            return Err(FieldError::UnsupportedVersion {
                path: path.to_path_buf(),
                found: version,
                supported: VERSION,
            });
        }
        let header_len = u32_at(&map, 12) as usize;
        let count = u32_at(&map, 20);
        if count > MAX_SECTIONS || header_len != FIXED_HEADER + SECTION_ENTRY * count as usize {
            return Err(FieldError::malformed(
                path,
                format!("header length {header_len} does not fit {count} sections"),
            ));
        }
        if (header_len as u64) > file_len {
            return Err(trunc(format!(
                "{file_len} bytes, shorter than the {header_len}-byte header"
            )));
        }
        let mut head = map[..header_len].to_vec();
        let crc_stored = u32_at(&head, 16);
        head[16..20].fill(0);
        let crc = crc32fast::hash(&head);
        if crc != crc_stored {
            return Err(FieldError::Checksum {
                path: path.to_path_buf(),
                section: "header".into(),
                found: crc,
                expected: crc_stored,
            });
        }
        let width = u32_at(&head, 24);
        let depth = u32_at(&head, 28);
        let cell = f64_at(&head, 32);
        if width == 0 || depth == 0 || u64::from(width) * u64::from(depth) > (1u64 << 40) {
            return Err(FieldError::BadDimensions {
                path: path.to_path_buf(),
                width: width.into(),
                depth: depth.into(),
                why: "not a usable field size",
            });
        }
        if !(cell.is_finite() && cell > 0.0) {
            return Err(FieldError::malformed(
                path,
                format!("cell size {cell} is not positive"),
            ));
        }
        let src = &head[48..48 + SOURCE_BYTES];
        let src_end = src.iter().position(|&b| b == 0).unwrap_or(SOURCE_BYTES);
        let source = String::from_utf8_lossy(&src[..src_end]).into_owned();

        let mut sections = Vec::with_capacity(count as usize);
        let mut unknown_sections = 0;
        for i in 0..count as usize {
            match SectionEntry::decode(&head[FIXED_HEADER + i * SECTION_ENTRY..]) {
                Ok(e) => sections.push(e),
                // Sections of kinds added by later builds are skipped, not refused.
                Err(_) => unknown_sections += 1,
            }
        }
        let header = PackHeader {
            version,
            width,
            depth,
            cell,
            h_min: f32_at(&head, 40),
            h_max: f32_at(&head, 44),
            source,
            sections,
        };

        for e in &header.sections {
            let bad =
                |why: String| FieldError::malformed(path, format!("section {}: {why}", e.label()));
            if e.offset % SECTION_ALIGN != 0 {
                return Err(bad(format!(
                    "offset {} is not {SECTION_ALIGN}-aligned",
                    e.offset
                )));
            }
            if e.offset
                .checked_add(e.length)
                .is_none_or(|end| end > file_len)
            {
                return Err(trunc(format!(
                    "section {} needs bytes {}..{} but the file has {file_len}",
                    e.label(),
                    e.offset,
                    e.offset.saturating_add(e.length)
                )));
            }
            if e.width == 0 || e.depth == 0 {
                return Err(bad("zero width or depth".into()));
            }
            let expected = match e.sample {
                SAMPLE_U16 | SAMPLE_F32 => {
                    if u32::from(e.tile_shift) > MAX_TILE_SHIFT {
                        return Err(bad(format!("tile shift {} is out of range", e.tile_shift)));
                    }
                    let per = if e.sample == SAMPLE_U16 { 2 } else { 4 };
                    TileLayout::new(e.width, e.depth, e.tile_shift.into()).storage_len() as u64
                        * per
                }
                SAMPLE_RGBA8 | SAMPLE_F16X2 => 4 * u64::from(e.width) * u64::from(e.depth),
                SAMPLE_TIN => Tin::stored_len(e.width as usize, e.depth as usize),
                SAMPLE_U8 => u64::from(e.width) * u64::from(e.depth),
                s => return Err(bad(format!("unknown sample encoding {s}"))),
            };
            if e.length != expected {
                return Err(bad(format!(
                    "{} bytes, its size needs {expected}",
                    e.length
                )));
            }
            if e.sample == SAMPLE_U16
                && !(e.quant_scale.is_finite() && e.quant_scale > 0.0 && e.quant_offset.is_finite())
            {
                return Err(bad(format!(
                    "bad quantization {} / {}",
                    e.quant_scale, e.quant_offset
                )));
            }
            if (e.kind == SectionKind::Texture) != (e.sample == SAMPLE_RGBA8)
                || (e.kind == SectionKind::ShadowMask) != (e.sample == SAMPLE_U8)
                || (e.kind == SectionKind::Normals) != (e.sample == SAMPLE_F16X2)
                || (e.kind == SectionKind::Tin) != (e.sample == SAMPLE_TIN)
            {
                return Err(bad("sample encoding does not fit the section kind".into()));
            }
        }

        let grid_of = |e: &SectionEntry| -> Grid {
            let kind = if e.sample == SAMPLE_U16 {
                SampleKind::U16
            } else {
                SampleKind::F32
            };
            let layout = TileLayout::new(e.width, e.depth, e.tile_shift.into());
            let quant = Quant {
                scale: e.quant_scale,
                offset: e.quant_offset,
            };
            let range = e.offset as usize..(e.offset + e.length) as usize;
            Grid::from_mapped(
                e.width,
                e.depth,
                layout,
                kind,
                quant,
                Arc::clone(&map),
                range,
            )
        };
        let of_kind = |k: SectionKind| -> Vec<&SectionEntry> {
            let mut v: Vec<_> = header.sections.iter().filter(|e| e.kind == k).collect();
            v.sort_by_key(|e| e.level);
            v
        };
        let heights = of_kind(SectionKind::Heights);
        let [h] = heights.as_slice() else {
            return Err(FieldError::malformed(
                path,
                format!("{} heights sections, expected 1", heights.len()),
            ));
        };
        if (h.width, h.depth) != (width, depth) {
            return Err(FieldError::malformed(
                path,
                "heights section size differs from the header".to_string(),
            ));
        }
        let (h_min, h_max) = (header.h_min, header.h_max);
        if !(h_min.is_finite() && h_max.is_finite() && h_min <= h_max) {
            return Err(FieldError::malformed(
                path,
                format!("height range {h_min} .. {h_max} is not a range"),
            ));
        }
        let field = HeightField::with_range(grid_of(h), cell, (h_min, h_max));

        let check_levels = |k: SectionKind,
                            entries: &[&SectionEntry],
                            sizes: &[(u32, u32)],
                            first: u16|
         -> Result<()> {
            for (i, e) in entries.iter().enumerate() {
                let level = first + i as u16;
                if e.level != level || sizes.get(i) != Some(&(e.width, e.depth)) {
                    return Err(FieldError::malformed(
                        path,
                        format!(
                            "{} level {} is {} x {}, which does not fit a {width} x {depth} field",
                            k.name(),
                            e.level,
                            e.width,
                            e.depth
                        ),
                    ));
                }
            }
            Ok(())
        };
        let pyr = of_kind(SectionKind::Pyramid);
        check_levels(SectionKind::Pyramid, &pyr, &pyramid_sizes(width, depth), 1)?;
        let mip = of_kind(SectionKind::CellMip);
        check_levels(SectionKind::CellMip, &mip, &mipmap_sizes(width, depth), 1)?;
        let tex = of_kind(SectionKind::Texture);
        let texture = if tex.is_empty() {
            None
        } else {
            let mut sizes = vec![(tex[0].width, tex[0].depth)];
            while let Some(&(w, d)) = sizes.last().filter(|&&(w, d)| w > 1 || d > 1) {
                sizes.push((w.div_ceil(2), d.div_ceil(2)));
            }
            check_levels(SectionKind::Texture, &tex, &sizes, 0)?;
            Some(Texture::from_levels(
                tex.iter()
                    .map(|e| {
                        let range = e.offset as usize..(e.offset + e.length) as usize;
                        MipLevel::new(
                            e.width,
                            e.depth,
                            Store::Mapped {
                                map: Arc::clone(&map),
                                bytes: range,
                            },
                        )
                    })
                    .collect(),
            ))
        };
        let shadow_entries = of_kind(SectionKind::ShadowMask);
        let shadows = match shadow_entries.as_slice() {
            [] => None,
            [e] => {
                if (e.width, e.depth) != (width, depth) {
                    return Err(FieldError::malformed(
                        path,
                        "shadow mask size differs from the field".to_string(),
                    ));
                }
                let sun = Sun {
                    azimuth_deg: e.quant_scale,
                    elevation_deg: e.quant_offset,
                };
                if !(sun.azimuth_deg.is_finite()
                    && sun.elevation_deg > 0.0
                    && sun.elevation_deg <= 90.0)
                {
                    return Err(FieldError::malformed(
                        path,
                        format!("shadow mask sun {sun:?} is not a sun above the horizon"),
                    ));
                }
                let range = e.offset as usize..(e.offset + e.length) as usize;
                Some(ShadowMask::from_store(
                    width,
                    depth,
                    sun,
                    Store::Mapped {
                        map: Arc::clone(&map),
                        bytes: range,
                    },
                ))
            }
            _ => return Err(FieldError::malformed(path, "more than one shadow mask")),
        };
        let normal_entries = of_kind(SectionKind::Normals);
        let normals = match normal_entries.as_slice() {
            [] => None,
            [e] => {
                if (e.width, e.depth) != (width, depth) {
                    return Err(FieldError::malformed(
                        path,
                        "normals section size differs from the field".to_string(),
                    ));
                }
                let range = e.offset as usize..(e.offset + e.length) as usize;
                Some(NormalMap::from_store(
                    width,
                    depth,
                    Store::Mapped {
                        map: Arc::clone(&map),
                        bytes: range,
                    },
                ))
            }
            _ => return Err(FieldError::malformed(path, "more than one normals section")),
        };
        let pyramid = MaxPyramid::new(pyr.iter().map(|e| grid_of(e)).collect());
        let mipmap = CellMipmap::new(mip.iter().map(|e| grid_of(e)).collect());
        Ok(Pack {
            path: path.to_path_buf(),
            file,
            map,
            header,
            field,
            pyramid,
            mipmap,
            texture,
            shadows,
            normals,
            tins: Vec::new(),
            unknown_sections,
        })
    }

    /// Reads every section and checks its crc32 against the header.
    pub fn verify(&self) -> Result<Checked> {
        self.check(|_| true, false)
    }

    /// Reads the sections that bound the surface (every max-pyramid and cell-mipmap level and
    /// every TIN) and checks their crc32s; a mismatch is [`FieldError::DamagedBound`] naming
    /// the section.
    pub fn verify_bounds(&self) -> Result<Checked> {
        self.check(
            |k| {
                matches!(
                    k,
                    SectionKind::Pyramid | SectionKind::CellMip | SectionKind::Tin
                )
            },
            true,
        )
    }

    fn check(&self, which: impl Fn(SectionKind) -> bool, bound: bool) -> Result<Checked> {
        let entries: Vec<&SectionEntry> = self
            .header
            .sections
            .iter()
            .filter(|e| which(e.kind))
            .collect();
        let data: Vec<&[u8]> = entries
            .iter()
            .map(|e| &self.map[e.offset as usize..(e.offset + e.length) as usize])
            .collect();
        let found = super::format::crc32_parallel(&data);
        // The first damaged section in file order, so that the message is the same every run.
        if let Some((e, &found)) = entries.iter().zip(&found).find(|(e, f)| **f != e.crc32) {
            let (path, section, expected) = (self.path.clone(), e.label(), e.crc32);
            return Err(if bound {
                FieldError::DamagedBound {
                    path,
                    section,
                    found,
                    expected,
                }
            } else {
                FieldError::Checksum {
                    path,
                    section,
                    found,
                    expected,
                }
            });
        }
        Ok(Checked {
            sections: entries.len(),
            bytes: data.iter().map(|d| d.len() as u64).sum(),
        })
    }

    /// The file this pack was opened from.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// The parsed header and section table.
    pub fn header(&self) -> &PackHeader {
        &self.header
    }
    /// The full-resolution field (mapped).
    pub fn field(&self) -> &HeightField {
        &self.field
    }
    /// The max pyramid (mapped).
    pub fn pyramid(&self) -> &MaxPyramid {
        &self.pyramid
    }
    /// The per-cell max mipmap (mapped).
    pub fn mipmap(&self) -> &CellMipmap {
        &self.mipmap
    }
    /// The texture, if the pack has one (mapped).
    pub fn texture(&self) -> Option<&Texture> {
        self.texture.as_ref()
    }
    /// The baked shadow mask, if the pack has one (mapped).
    pub fn shadows(&self) -> Option<&ShadowMask> {
        self.shadows.as_ref()
    }
    /// The baked normals, if the pack has them (mapped).
    pub fn normals(&self) -> Option<&NormalMap> {
        self.normals.as_ref()
    }
    /// The conservative TINs, finest first: index `k` is section `tin[k + 1]` (read and
    /// checked by [`Pack::open`]; empty after
    /// [`Pack::open_unverified`], whose header still lists them).
    pub fn tins(&self) -> &[Tin] {
        &self.tins
    }
    /// Sections of kinds this build does not know (written by a later build), skipped.
    pub fn unknown_sections(&self) -> usize {
        self.unknown_sections
    }
    /// Size of the file in bytes.
    pub fn file_len(&self) -> u64 {
        self.map.len() as u64
    }

    /// The entry of the heights section.
    pub fn heights_entry(&self) -> &SectionEntry {
        self.header
            .sections
            .iter()
            .find(|e| e.kind == SectionKind::Heights)
            .unwrap_or_else(|| unreachable!("open checked there is one heights section"))
    }

    /// Bytes of the pack resident in memory now (`mincore` over its mapping): all of it, and
    /// of the heights section.
    pub fn resident(&self) -> std::io::Result<Residency> {
        let page = page_size();
        let pages = self.map.len().div_ceil(page);
        let mut vec = vec![0u8; pages];
        // SAFETY: the range is this process's mapping of `map.len()` bytes, whose start is
        // page-aligned (mmap returns aligned addresses); `vec` holds one byte per page of it.
        let rc = unsafe {
            libc::mincore(
                self.map.as_ptr() as *mut libc::c_void,
                self.map.len(),
                vec.as_mut_ptr().cast(),
            )
        };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
        let h = self.heights_entry();
        let (h0, h1) = (
            h.offset as usize / page,
            (h.offset + h.length).div_ceil(page as u64) as usize,
        );
        let count = |v: &[u8]| v.iter().filter(|&&b| b & 1 != 0).count() as u64 * page as u64;
        Ok(Residency {
            total: count(&vec),
            heights: count(&vec[h0..h1.min(pages)]),
            file: self.map.len() as u64,
        })
    }

    /// Drops the pack's pages from this process and from the page cache (when no other
    /// process maps them), so that the next frames read it from the disk: cold-cache
    /// measurements.
    pub fn evict(&self) -> std::io::Result<()> {
        use std::os::fd::AsRawFd;
        // SAFETY: the mapping is private and read-only: dropping its pages only makes later
        // reads fault them in again from the file, with the same contents.
        unsafe {
            self.map
                .unchecked_advise(memmap2::UncheckedAdvice::DontNeed)
        }?;
        // SAFETY: a plain advisory call on an open descriptor.
        let rc =
            unsafe { libc::posix_fadvise(self.file.as_raw_fd(), 0, 0, libc::POSIX_FADV_DONTNEED) };
        if rc != 0 {
            return Err(std::io::Error::from_raw_os_error(rc));
        }
        Ok(())
    }

    /// Asks the kernel to start reading bytes `offset..offset + len` of the pack
    /// (`madvise(WILLNEED)`), rounded out to whole pages; returns at once.
    pub fn will_need(&self, offset: u64, len: u64) -> std::io::Result<()> {
        let page = page_size() as u64;
        let a = offset / page * page;
        let b = (offset + len).div_ceil(page) * page;
        let b = b.min(self.map.len() as u64);
        if b <= a {
            return Ok(());
        }
        self.map
            .advise_range(memmap2::Advice::WillNeed, a as usize, (b - a) as usize)
    }
}

/// Drops the pages of the file at `path` from the page cache (`posix_fadvise(DONTNEED)`;
/// pages some process maps stay): the next reads come from the disk.
pub fn evict_file(path: &Path) -> Result<()> {
    use std::os::fd::AsRawFd;
    let f = File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    // SAFETY: a plain advisory call on an open descriptor.
    let rc = unsafe { libc::posix_fadvise(f.as_raw_fd(), 0, 0, libc::POSIX_FADV_DONTNEED) };
    if rc != 0 {
        return Err(FieldError::io(
            path,
            "cannot drop from the page cache",
            std::io::Error::from_raw_os_error(rc),
        ));
    }
    Ok(())
}

/// What of a pack is resident ([`Pack::resident`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Residency {
    /// Bytes of the pack in memory.
    pub total: u64,
    /// Of them, the heights section's.
    pub heights: u64,
    /// Bytes of the pack file.
    pub file: u64,
}

/// The page size.
pub fn page_size() -> usize {
    // SAFETY: sysconf has no preconditions.
    let p = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    if p > 0 { p as usize } else { 4096 }
}
