//! CPU ray casting of height fields: cameras and rays, the surface tests of paper section 6.4,
//! the traversal methods, and the f64 reference caster that tests them.
//!
//! ```
//! use hc_cast::{AnyField, Camera, SurfaceKind, cast_reference, naive, with_field};
//! use hc_field::{CellMipmap, Grid, HeightField, Quant};
//! use glam::DVec3;
//!
//! // A 3 x 3 field with a bump in the middle, 10 m cells.
//! let q = [0u16, 0, 0, 0, 50, 0, 0, 0, 0];
//! let field = HeightField::new(Grid::from_row_major_u16(3, 3, &q, Quant::IDENTITY, 0), 10.0);
//! let mipmap = CellMipmap::default();
//! let any = AnyField::new(&field, &mipmap);
//! let cam = Camera::look_at(DVec3::new(10.0, 100.0, 10.0), DVec3::new(10.0, 0.0, 10.0), 30.0, 1, 1).unwrap();
//! with_field!(&any, f => {
//!     let exact = cast_reference(f, SurfaceKind::Bilinear, &cam.ray_f64(0, 0)).unwrap();
//!     let g = hc_cast::GridRay::new(&cam.ray(0, 0), f.cell);
//!     let hit = naive::cast_dda(f, SurfaceKind::Bilinear, &g, 0.0, &mut Default::default()).unwrap();
//!     assert!((exact - 50.0).abs() < 1e-9 && (f64::from(hit.t) - exact).abs() < 1e-4);
//! });
//! ```

mod bound_chunks;
mod bound_tin;
mod camera;
pub mod distance;
pub mod methods;
pub mod objects;
pub mod packet;
mod params;
mod reference;
mod render;
pub mod shade;
pub mod surface;
mod tile;
mod tile_raster;
mod traverse;

pub use bound_chunks::{
    BoundChunks, CHUNK_STEPS, ChunkGrid, ChunkLayout, ChunkPlan, chunk_threshold,
};
pub use bound_tin::BoundTin;
pub use camera::{Camera, Ray, RayD, RayGen, RayGen32};
pub use distance::{
    BYPASS, BoundKind, BoundLevel, BoundSel, Bounding, Bounds, Column, DistanceBuffer, INSIDE,
    NoBound, fill_cpu,
};
pub use methods::{naive, quadtree, raster};
pub use objects::{ObjectStart, Objects};
pub use packet::{Kernel, Starts, avx2_available, avx512_available};
pub use params::{NormalSource, ParamsError, Recon, RenderParams};
pub use reference::cast_reference;
pub use render::{Frame, Method, TileStats, UnknownMethod, tiles_for};
pub use shade::{Drape, Effect, EffectStats, Effects, EffectsError, Shading};
pub use surface::SurfaceKind;
pub use tile::{Tile, frame_tiles, hilbert_index};
pub use tile_raster::{RasterFrame, RasterStats, TileRaster};
pub use traverse::{AnyField, CastField, Dda, GridRay, Hit, RayStats, clip_box, y_slack};
