//! Fixtures shared by the Vulkan tests.
#![allow(dead_code)]

use std::sync::Arc;

use hc_field::{CellMipmap, Grid, HeightField, MaxPyramid, Quant};
use hc_gpu::{DepthMode, Gpu, VulkanDistance};

/// A generated terrain with its pyramid and cell mipmap.
pub struct Terrain {
    pub field: HeightField,
    pub mipmap: CellMipmap,
    pub pyramid: MaxPyramid,
}

/// A `side x side` terrain of `kind` (decimetre heights, 10 m cells, 16x16 tiles).
pub fn terrain(kind: hc_gen::Kind, side: u32, seed: u64) -> Terrain {
    from_decimetres(&hc_gen::generate(kind, side, side, seed))
}

/// A generated terrain's field (10 m cells, 16x16 tiles) with its pyramid and mipmap.
pub fn from_decimetres(t: &hc_gen::Terrain) -> Terrain {
    let q = Quant {
        scale: hc_gen::Z_SCALE as f32,
        offset: 0.0,
    };
    let field = HeightField::new(
        Grid::from_row_major_u16(t.width, t.depth, &t.decimetres, q, 4),
        hc_gen::CELL_METRES,
    );
    let bar = indicatif::ProgressBar::hidden();
    Terrain {
        mipmap: hc_prep::build_cell_mipmap(&field, &bar),
        pyramid: hc_prep::build_max_pyramid(&field, &bar),
        field,
    }
}

/// The GPU module over `pyramid` (of `field`), reverse-Z with its near plane at `near`, the
/// margins unscaled: the set-up the Vulkan tests share.
pub fn module<'a>(
    gpu: &Arc<Gpu>,
    pyramid: &'a MaxPyramid,
    field: &HeightField,
    near: f64,
) -> VulkanDistance<'a> {
    let (h_min, _) = field.height_range();
    VulkanDistance::new(
        gpu.clone(),
        pyramid,
        field.cell(),
        h_min,
        DepthMode::ReverseZ { near },
        1.0,
    )
    .unwrap()
}
