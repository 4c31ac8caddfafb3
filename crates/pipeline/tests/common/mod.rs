//! Fixtures shared by the pipeline tests.
#![allow(dead_code, clippy::unwrap_used)]

use hc_cast::{Camera, Effects, Method, SurfaceKind};
use hc_field::{CellMipmap, Grid, HeightField, MaxPyramid, Quant};
use hc_pipeline::{CameraPath, Extent, PathSource, Sink, StageError, View, Workspace};

pub struct Terrain {
    pub field: HeightField,
    pub mipmap: CellMipmap,
    pub pyramid: MaxPyramid,
}

pub fn terrain(kind: hc_gen::Kind, side: u32, seed: u64) -> Terrain {
    let t = hc_gen::generate(kind, side, side, seed);
    let quant = Quant {
        scale: hc_gen::Z_SCALE as f32,
        offset: 0.0,
    };
    let grid = Grid::from_row_major_u16(side, side, &t.decimetres, quant, 4);
    let field = HeightField::new(grid, hc_gen::CELL_METRES);
    let bar = indicatif::ProgressBar::hidden();
    Terrain {
        mipmap: hc_prep::build_cell_mipmap(&field, &bar),
        pyramid: hc_prep::build_max_pyramid(&field, &bar),
        field,
    }
}

/// A path with a level change and an effect toggle on the way.
pub const PATH: &str = r#"
    units = "extent"
    frames = 8
    [[key]]
    t = 0
    eye = [0.5, 0.45, 1.3]
    target = [0.5, 0.0, 0.45]
    [[key]]
    t = 1
    eye = [0.6, 0.3, 1.0]
    target = [0.45, 0.0, 0.3]
    level = 2
    [[key]]
    t = 2
    eye = [0.3, 0.2, 0.7]
    target = [0.6, 0.0, 0.2]
    effects = ["normals", "sky", "fog", "traced-shadows"]
"#;

pub fn base_view(method: Method, w: u32, h: u32) -> View {
    View {
        camera: Camera {
            eye: glam::DVec3::ZERO,
            yaw: 0.0,
            pitch: 0.0,
            fov_y: 0.8,
            width: w,
            height: h,
        },
        method,
        bound: hc_cast::BoundKind::Pyramid,
        level: 1,
        effects: Effects::BASIC,
        surface: SurfaceKind::Bilinear,
        profile: 0,
        supersample: 1,
        auto: false,
        source: None,
    }
}

pub fn path_source(t: &Terrain, method: Method, w: u32, h: u32, frames: u32) -> PathSource {
    let path = CameraPath::parse(PATH).unwrap();
    PathSource::new(
        path,
        Some(frames),
        base_view(method, w, h),
        Extent::of(&t.field),
        300.0,
    )
    .unwrap()
}

/// Keeps every frame: (frame, view, rgba, t_hit).
#[derive(Default)]
pub struct Record {
    pub frames: Vec<(u64, View, Vec<u8>, Vec<f32>)>,
}

impl Sink for Record {
    fn show(&mut self, ws: &Workspace) -> Result<(), StageError> {
        let mut t = vec![0.0; (ws.color.width * ws.color.height) as usize];
        ws.color.write_t_hit(&mut t);
        self.frames.push((ws.frame, ws.view, ws.color.to_rgba(), t));
        Ok(())
    }
}
