//! Height fields for heightcast: sample storage and layout, colour textures, the max pyramid
//! and cell mipmap types, and the memory-mapped pack file. What the renderer reads; the DEM
//! decoders that make fields from files people have live on the offline side (`hc-dem`).
//!
//! ```
//! use hc_field::{Grid, HeightField, Quant, MaxPyramid, CellMipmap, Pack, PackContents, write_pack};
//!
//! // A 3 x 2 field of 16-bit samples, 0.5 m steps above 100 m, cells 10 m apart.
//! let q = [0u16, 1, 2, 3, 4, 5];
//! let grid = Grid::from_row_major_u16(3, 2, &q, Quant { scale: 0.5, offset: 100.0 }, 3);
//! let field = HeightField::new(grid, 10.0);
//! assert_eq!(field.grid().get(2, 1), 102.5);
//!
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("tiny.hcf");
//! let (pyramid, mipmap) = (MaxPyramid::default(), CellMipmap::default());
//! let contents = PackContents { field: &field, pyramid: &pyramid, mipmap: &mipmap, texture: None, shadows: None, normals: None, tins: &[], source: "doc".into() };
//! write_pack(&path, &contents)?;
//! let pack = Pack::open(&path)?; // maps the file; checks the header and the bounds' checksums
//! assert_eq!(pack.field().grid().get(1, 0), 100.5);
//! pack.verify()?;                // reads every section and checks its crc32
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Memory per sample: 2 bytes for integer sources (`u16` with scale and offset, exact), 4 for
//! float sources that need it; plus, written by `prep`, the pyramid (about a third of a sample
//! more) and the cell mipmap's stored levels (a third of a sample: its finest level is
//! read from the heights).

mod atomic;
mod error;
mod field;
mod grid;
mod layout;
mod normals;
pub mod pack;
mod pyramid;
mod shadow;
pub mod srgb;
mod texture;
mod tin;

pub use atomic::{AtomicFile, write_atomically};
pub use error::{FieldError, Result};
pub use field::HeightField;
pub use grid::{Grid, GridView, Quant, Sample, SampleKind, TypedView, padded_capacity};
pub use layout::{DEFAULT_TILE_SHIFT, MAX_TILE_SHIFT, TileLayout, morton};
pub use normals::{
    MAX_GRADIENT, NormalMap, decode_gradient, decode_half, encode_gradient, vertex_gradient,
};
pub use pack::{Pack, PackContents, PackMeta, PackWriter, write_pack};
pub use pyramid::{
    CellMipmap, MaxPyramid, PYRAMID_MIN_SIDE, cell_max, mip_len, mipmap_sizes, pyramid_sizes,
    reduced_len,
};
pub use shadow::{ShadowMask, Sun};
pub use texture::{DEFAULT_MAX_TEXTURE_SIDE, MipLevel, Texture, TextureReport};
pub use tin::{Tin, TinError, clip_convex};
