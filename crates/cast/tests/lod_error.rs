//! The height-plane reconstruction level of detail (paper section 6.4) against the exact
//! reference: its error measured and printed for each profile, not asserted away; the exact
//! profile must show none.
#![allow(clippy::unwrap_used)] // test code

mod common;

use common::{ambiguous, same, terrain};
use glam::DVec3;
use hc_cast::{
    AnyField, Camera, GridRay, RayStats, RenderParams, SurfaceKind, cast_reference, quadtree,
    with_field,
};

#[test]
fn plane_lod_error_by_profile() {
    let t = terrain(hc_gen::Kind::Fbm, 400, 400, 9, 4);
    let (_, top) = t.field.grid().min_max();
    // Low over one edge looking across: distances from near to the far side.
    let cam = Camera {
        eye: DVec3::new(2000.0, f64::from(top) + 60.0, -50.0),
        yaw: 0.1,
        pitch: -0.12,
        fov_y: 50f64.to_radians(),
        width: 80,
        height: 60,
    };
    let any = AnyField::new(&t.field, &t.mipmap);
    for params in RenderParams::presets() {
        let recon = params.recon(
            SurfaceKind::Bilinear,
            cam.fov_y,
            cam.height,
            t.field.cell() as f32,
        );
        let (mut wrong, mut off, mut max_rel) = (0u32, 0u32, 0f64);
        with_field!(&any, f => {
            for py in 0..cam.height {
                for px in 0..cam.width {
                    let ray = cam.ray_f64(px, py);
                    let want = cast_reference(f, SurfaceKind::Bilinear, &ray);
                    let g = GridRay::new(&cam.ray(px, py), f.cell);
                    let got = quadtree::cast_quadtree(f, recon, &g, 0.0, &mut RayStats::default()).map(|h| f64::from(h.t));
                    if let (Some(a), Some(b)) = (want, got) {
                        max_rel = max_rel.max((a - b).abs() / a);
                    }
                    if same(want, got) || ambiguous(f, SurfaceKind::Bilinear, &ray, want, got) {
                        continue;
                    }
                    if want.is_some() == got.is_some() { off += 1 } else { wrong += 1 }
                }
            }
        });
        let n = cam.width * cam.height;
        println!(
            "profile {:>8} (planes beyond {:.0} m): {wrong} wrong hit/miss, {off} distances off by more than the tolerance, of {n} pixels; max relative distance error {max_rel:.2e}",
            params.name, recon.plane_beyond
        );
        if params.name == "exact" {
            assert_eq!((wrong, off), (0, 0));
        }
    }
}
