//! The pack file (`.hcf`): one versioned, little-endian, memory-mappable file holding a field,
//! its max pyramid, its cell mipmap and its texture mips. See [`format`] for the layout.

pub mod format;
mod read;
mod write;

pub use read::{Checked, Pack, Residency, evict_file, page_size};
pub use write::{
    PackContents, PackMeta, PackWriter, grid_section, normals_section, shadow_section,
    texture_sections, tin_sections, write_pack,
};
