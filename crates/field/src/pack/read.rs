//! Opening a pack: map the file, check the header, wrap the sections without reading them.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use memmap2::Mmap;

use super::format::{PackHeader, SAMPLE_U16, SectionEntry, SectionKind};
use crate::error::{FieldError, Result};
use crate::field::HeightField;
use crate::grid::{Grid, Quant, SampleKind, Store};
use crate::layout::TileLayout;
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
            let bytes = &self.map[e.range()];
            let tin = Tin::from_bytes(
                bytes,
                e.width as usize,
                e.depth as usize,
                e.quant_scale,
                e.quant_offset,
            )
            .ok_or_else(|| bad("its length does not fit its counts".into()))?;
            tin.check(self.header.width, self.header.depth)
                .map_err(|e| bad(e.to_string()))?;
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
        let (file, file_len, map) = map_file(path)?;
        let (header, unknown_sections) = PackHeader::decode(&map).map_err(|e| e.at(path))?;
        for e in &header.sections {
            e.check(file_len).map_err(|why| why.at(path, e))?;
        }
        let sections = Sections {
            path,
            header: &header,
            map: &map,
        };
        let field = sections.field()?;
        let (pyramid, mipmap) = sections.hierarchies()?;
        let texture = sections.texture()?;
        let shadows = sections.shadow_mask()?;
        let normals = sections.normals()?;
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
        let data: Vec<&[u8]> = entries.iter().map(|e| &self.map[e.range()]).collect();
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

/// Opens and maps the file: the file, its length and the map.
fn map_file(path: &Path) -> Result<(File, u64, Arc<Mmap>)> {
    let file = File::open(path).map_err(|e| FieldError::io(path, "cannot open", e))?;
    let file_len = file
        .metadata()
        .map_err(|e| FieldError::io(path, "cannot open", e))?
        .len();
    if file_len < 8 {
        // What the header's decoder says of a file this short, without mapping it.
        return Err(FieldError::Truncated {
            path: path.to_path_buf(),
            detail: format!("{file_len} bytes, shorter than the magic"),
        });
    }
    // SAFETY: the map is read-only and private to this process. Another process truncating
    // or rewriting the file while it is mapped would break this (SIGBUS or changed data),
    // which is why packs are only ever replaced by rename, never rewritten in place.
    let map = unsafe { Mmap::map(&file) }.map_err(|e| FieldError::io(path, "cannot map", e))?;
    Ok((file, file_len, Arc::new(map)))
}

/// A checked header's sections over the mapped file: each kind's entries made into what the
/// pack holds, checked against the field's size.
struct Sections<'a> {
    path: &'a Path,
    header: &'a PackHeader,
    map: &'a Arc<Mmap>,
}

impl Sections<'_> {
    /// The entries of kind `k`, by level.
    fn of_kind(&self, k: SectionKind) -> Vec<&SectionEntry> {
        let mut v: Vec<_> = self
            .header
            .sections
            .iter()
            .filter(|e| e.kind == k)
            .collect();
        v.sort_by_key(|e| e.level);
        v
    }

    fn malformed(&self, detail: impl Into<String>) -> FieldError {
        FieldError::malformed(self.path, detail)
    }

    /// The mapped bytes of `e`.
    fn store<T: bytemuck::Pod>(&self, e: &SectionEntry) -> Store<T> {
        Store::Mapped {
            map: Arc::clone(self.map),
            bytes: e.range(),
        }
    }

    /// A grid section, mapped.
    fn grid(&self, e: &SectionEntry) -> Grid {
        let kind = if e.sample == SAMPLE_U16 {
            SampleKind::U16
        } else {
            SampleKind::F32
        };
        let quant = Quant {
            scale: e.quant_scale,
            offset: e.quant_offset,
        };
        Grid::from_mapped(
            e.width,
            e.depth,
            TileLayout::new(e.width, e.depth, e.tile_shift.into()),
            kind,
            quant,
            Arc::clone(self.map),
            e.range(),
        )
    }

    /// The one heights section, of the header's size and height range.
    fn field(&self) -> Result<HeightField> {
        let h = self.header;
        let heights = self.of_kind(SectionKind::Heights);
        let [e] = heights.as_slice() else {
            return Err(self.malformed(format!("{} heights sections, expected 1", heights.len())));
        };
        if (e.width, e.depth) != (h.width, h.depth) {
            return Err(self.malformed("heights section size differs from the header"));
        }
        let (h_min, h_max) = (h.h_min, h.h_max);
        if !(h_min.is_finite() && h_max.is_finite() && h_min <= h_max) {
            return Err(self.malformed(format!("height range {h_min} .. {h_max} is not a range")));
        }
        Ok(HeightField::with_range(
            self.grid(e),
            h.cell,
            (h_min, h_max),
        ))
    }

    /// Checks that `entries` (of kind `k`) are levels `first, first + 1, ...` of the sizes
    /// `sizes`.
    fn check_levels(
        &self,
        k: SectionKind,
        entries: &[&SectionEntry],
        sizes: &[(u32, u32)],
        first: u16,
    ) -> Result<()> {
        let (width, depth) = (self.header.width, self.header.depth);
        for (i, e) in entries.iter().enumerate() {
            let level = first + i as u16;
            if e.level != level || sizes.get(i) != Some(&(e.width, e.depth)) {
                return Err(self.malformed(format!(
                    "{} level {} is {} x {}, which does not fit a {width} x {depth} field",
                    k.name(),
                    e.level,
                    e.width,
                    e.depth
                )));
            }
        }
        Ok(())
    }

    /// The max pyramid and the cell mipmap, each level of the size the field's needs.
    fn hierarchies(&self) -> Result<(MaxPyramid, CellMipmap)> {
        let (width, depth) = (self.header.width, self.header.depth);
        let pyr = self.of_kind(SectionKind::Pyramid);
        self.check_levels(SectionKind::Pyramid, &pyr, &pyramid_sizes(width, depth), 1)?;
        let mip = self.of_kind(SectionKind::CellMip);
        self.check_levels(SectionKind::CellMip, &mip, &mipmap_sizes(width, depth), 1)?;
        Ok((
            MaxPyramid::new(pyr.iter().map(|e| self.grid(e)).collect()),
            CellMipmap::new(mip.iter().map(|e| self.grid(e)).collect()),
        ))
    }

    /// The texture's mip levels, each half the one before, when there are any.
    fn texture(&self) -> Result<Option<Texture>> {
        let tex = self.of_kind(SectionKind::Texture);
        let Some(first) = tex.first() else {
            return Ok(None);
        };
        let mut sizes = vec![(first.width, first.depth)];
        while let Some(&(w, d)) = sizes.last().filter(|&&(w, d)| w > 1 || d > 1) {
            sizes.push((w.div_ceil(2), d.div_ceil(2)));
        }
        self.check_levels(SectionKind::Texture, &tex, &sizes, 0)?;
        Ok(Some(Texture::from_levels(
            tex.iter()
                .map(|e| MipLevel::new(e.width, e.depth, self.store(e)))
                .collect(),
        )))
    }

    /// The one entry of kind `k` (of the field's size, `what` in messages), or none.
    fn single(&self, k: SectionKind, what: &str) -> Result<Option<&SectionEntry>> {
        match self.of_kind(k).as_slice() {
            [] => Ok(None),
            [e] if (e.width, e.depth) != (self.header.width, self.header.depth) => {
                Err(self.malformed(format!("{what} size differs from the field")))
            }
            [e] => Ok(Some(e)),
            _ => Err(self.malformed(format!("more than one {what}"))),
        }
    }

    /// The baked shadow mask, for a sun above the horizon.
    fn shadow_mask(&self) -> Result<Option<ShadowMask>> {
        let Some(e) = self.single(SectionKind::ShadowMask, "shadow mask")? else {
            return Ok(None);
        };
        let sun = Sun {
            azimuth_deg: e.quant_scale,
            elevation_deg: e.quant_offset,
        };
        if !(sun.azimuth_deg.is_finite() && sun.elevation_deg > 0.0 && sun.elevation_deg <= 90.0) {
            return Err(self.malformed(format!(
                "shadow mask sun {sun:?} is not a sun above the horizon"
            )));
        }
        let (w, d) = (self.header.width, self.header.depth);
        Ok(Some(ShadowMask::from_store(w, d, sun, self.store(e))))
    }

    /// The baked normals.
    fn normals(&self) -> Result<Option<NormalMap>> {
        let Some(e) = self.single(SectionKind::Normals, "normals section")? else {
            return Ok(None);
        };
        let (w, d) = (self.header.width, self.header.depth);
        Ok(Some(NormalMap::from_store(w, d, self.store(e))))
    }
}
