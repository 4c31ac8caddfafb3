//! Exact methods agree with `reference` on every pixel of random cameras over random and hard
//! terrains: the same hit or miss, and hit distances within a stated tolerance.
#![allow(clippy::unwrap_used)] // test code

use glam::DVec3;
use hc_cast::{AnyField, Camera, GridRay, RayStats, SurfaceKind, cast_reference, naive, with_field};
use hc_field::{CellMipmap, Grid, HeightField, Quant};
use proptest::prelude::*;

/// Hit distances of fast methods (f32) may differ from the f64 reference by this much,
/// relative to the distance (coordinates and heights are f32: ~1e-7 relative each, amplified
/// by grazing angles).
const T_TOL_REL: f64 = 2e-4;

struct Terrain {
    field: HeightField,
    mipmap: CellMipmap,
}

fn terrain(kind: hc_gen::Kind, w: u32, d: u32, seed: u64, shift: u32) -> Terrain {
    let t = hc_gen::generate(kind, w, d, seed);
    let quant = Quant { scale: hc_gen::Z_SCALE as f32, offset: 0.0 };
    let grid = Grid::from_row_major_u16(w, d, &t.decimetres, quant, shift);
    let field = HeightField::new(grid, hc_gen::CELL_METRES);
    let mipmap = hc_prep::build_cell_mipmap(&field, &indicatif::ProgressBar::hidden());
    Terrain { field, mipmap }
}

/// Compares `naive` with `reference` on every pixel; returns (pixels, hits) or the first
/// disagreement.
fn compare(t: &Terrain, cam: &Camera, kind: SurfaceKind) -> Result<(u32, u32), String> {
    let any = AnyField::new(&t.field, &t.mipmap);
    let mut hits = 0;
    with_field!(&any, f => {
        for py in 0..cam.height {
            for px in 0..cam.width {
                let want = cast_reference(f, kind, &cam.ray_f64(px, py));
                let g = GridRay::new(&cam.ray(px, py), f.cell);
                let got = naive::cast_dda(f, kind, &g, 0.0, &mut RayStats::default()).map(|h| f64::from(h.t));
                match (want, got) {
                    (None, None) => {}
                    (Some(a), Some(b)) if (a - b).abs() <= T_TOL_REL * a.max(1.0) => hits += 1,
                    _ => return Err(format!("pixel ({px}, {py}) of {cam:?}: reference {want:?}, naive {got:?}")),
                }
            }
        }
        Ok((cam.width * cam.height, hits))
    })
}

fn kinds() -> impl Strategy<Value = hc_gen::Kind> {
    prop::sample::select(hc_gen::Kind::ALL.to_vec())
}

/// Camera parameters as fractions of the field: eye from inside the footprint to well outside,
/// from below the lowest point to far above, looking at a random point of the field.
type CamParams = ((f64, f64, f64), (f64, f64, f64), f64);

fn cam_params() -> impl Strategy<Value = CamParams> {
    ((-0.5f64..1.5, -0.5f64..1.5, -0.2f64..3.0), (0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0), 20.0f64..90.0)
}

fn camera(p: CamParams, extent: f64, top: f64) -> Option<Camera> {
    let ((ex, ez, ey), (tx, tz, ty), fov) = p;
    let eye = DVec3::new(ex * extent, ey * top, ez * extent);
    let target = DVec3::new(tx * extent, ty * top * 0.5, tz * extent);
    Camera::look_at(eye, target, fov, 24, 16)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn naive_agrees_with_reference(
        kind in kinds(),
        (w, d) in (2u32..70, 2u32..70),
        seed in 0u64..1000,
        shift in 0u32..5,
        cams in prop::collection::vec(cam_params(), 4),
        triangles in any::<bool>(),
    ) {
        let t = terrain(kind, w, d, seed, shift);
        let extent = f64::from(w.max(d) - 1) * hc_gen::CELL_METRES;
        let (_, top) = t.field.grid().min_max();
        let surface = if triangles { SurfaceKind::Triangles } else { SurfaceKind::Bilinear };
        for p in cams {
            if let Some(cam) = camera(p, extent, f64::from(top).max(1.0)) {
                prop_assert_eq!(compare(&t, &cam, surface).map(|_| ()), Ok(()));
            }
        }
    }
}
