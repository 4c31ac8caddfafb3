//! The numerical hard cases of the caster, each against the f64 reference on every pixel, for
//! every exact method, every bounding level and both surfaces.
#![allow(clippy::unwrap_used)] // test code

mod common;

use common::{Terrain, check_all, from_field, from_heights, terrain};
use glam::DVec3;
use hc_cast::{
    AnyField, Camera, GridRay, RayStats, SurfaceKind, cast_reference, naive, with_field,
};
use hc_field::{Grid, HeightField, Quant};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

const W: u32 = 31; // odd, so the centre column's rays have no sideways component
const H: u32 = 21;

fn cam(eye: DVec3, yaw: f64, pitch: f64) -> Camera {
    Camera {
        eye,
        yaw,
        pitch,
        fov_y: 40f64.to_radians(),
        width: W,
        height: H,
    }
}

fn fbm(w: u32, d: u32) -> Terrain {
    terrain(hc_gen::Kind::Fbm, w, d, 3, 2)
}

#[test]
fn grazing_rays_at_the_horizon() {
    // Flat ground, the eye just above it, looking level: rays from just above to just below
    // the horizon, the lowest meeting the ground at very long range.
    let t = from_heights(64, 64, &[100.0; 64 * 64], 10.0);
    for dy in [0.001, 0.5, 5.0] {
        let s = check_all(&t, &cam(DVec3::new(300.0, 100.0 + dy, 10.0), 0.3, 0.0));
        assert!(
            s.hits > 0 && s.hits < s.pixels,
            "{dy}: {} hits of {}",
            s.hits,
            s.pixels
        );
    }
    // Rolling terrain seen level from its highest point.
    let t = fbm(96, 96);
    let (_, top) = t.field.grid().min_max();
    check_all(
        &t,
        &cam(
            DVec3::new(10.0, f64::from(top) + 0.01, 10.0),
            FRAC_PI_4,
            0.0,
        ),
    );
}

#[test]
fn rays_along_grid_axes_and_through_vertices() {
    let t = fbm(80, 80);
    let (_, top) = t.field.grid().min_max();
    let y = f64::from(top) + 20.0;
    // Eye exactly over a grid line, looking exactly along +z and -z (zero x component in the
    // centre column), and along the diagonal through vertices.
    for (yaw, pitch) in [
        (0.0, -0.3),
        (std::f64::consts::PI, -0.2),
        (FRAC_PI_4, -0.25),
        (-3.0 * FRAC_PI_4, -0.1),
    ] {
        check_all(&t, &cam(DVec3::new(400.0, y, 400.0), yaw, pitch));
    }
    check_all(&t, &cam(DVec3::new(0.0, y, 0.0), FRAC_PI_4, -0.3)); // from the corner vertex
}

#[test]
fn vertical_rays() {
    let t = fbm(50, 50);
    // From 300 m above the middle the view falls inside the field: every ray hits.
    let s = check_all(&t, &cam(DVec3::new(250.0, 300.0, 250.0), 0.0, -FRAC_PI_2));
    assert_eq!(s.hits, s.pixels);
    // Straight down onto a sample and onto a cell edge.
    check_all(&t, &cam(DVec3::new(120.0, 900.0, 130.0), 1.0, -FRAC_PI_2));
    // Straight up from below the field: every ray starts under the surface.
    check_all(&t, &cam(DVec3::new(250.0, -50.0, 250.0), 0.0, FRAC_PI_2));
}

#[test]
fn eye_on_a_sample_at_surface_height_inside_the_volume_and_below_the_terrain() {
    let t = fbm(60, 60);
    let g = t.field.grid();
    let h = f64::from(g.get(20, 30));
    // Exactly on a sample, looking down and level.
    check_all(&t, &cam(DVec3::new(200.0, h, 300.0), 0.4, -0.5));
    check_all(&t, &cam(DVec3::new(200.0, h, 300.0), 0.4, 0.0));
    // Just above the surface: inside every bounding level, above the field.
    check_all(&t, &cam(DVec3::new(200.0, h + 0.01, 300.0), 2.0, -0.1));
    // Below the terrain.
    check_all(&t, &cam(DVec3::new(200.0, h - 30.0, 300.0), -1.0, 0.2));
    // Flat terrain, eye exactly at its height, looking level and a little up.
    let flat = from_heights(40, 40, &[7.5; 1600], 1.0);
    let s = check_all(&flat, &cam(DVec3::new(20.0, 7.5, 20.0), 1.0, 0.1));
    assert!(s.hits > 0);
}

#[test]
fn outside_the_footprint_looking_in_through_the_side() {
    let t = fbm(64, 64);
    let (lo, top) = t.field.grid().min_max();
    let mid = f64::from(lo + top) / 2.0;
    // Level with the terrain, outside each side, looking in: low rays meet the side walls.
    for (eye, yaw) in [
        (DVec3::new(-100.0, mid, 320.0), FRAC_PI_2),
        (DVec3::new(740.0, mid, 320.0), -FRAC_PI_2),
        (DVec3::new(320.0, mid, -100.0), 0.0),
        (DVec3::new(320.0, mid, 740.0), std::f64::consts::PI),
    ] {
        let s = check_all(&t, &cam(eye, yaw, -0.05));
        assert!(s.hits > 0);
    }
}

#[test]
fn spikes_cliffs_terraces_and_half_dome() {
    for kind in [
        hc_gen::Kind::Spikes,
        hc_gen::Kind::Cliffs,
        hc_gen::Kind::Terraces,
    ] {
        let t = terrain(kind, 129, 97, 7, 3);
        let (_, top) = t.field.grid().min_max();
        check_all(
            &t,
            &cam(
                DVec3::new(-50.0, f64::from(top) * 1.2, -50.0),
                FRAC_PI_4,
                -0.35,
            ),
        );
        check_all(
            &t,
            &cam(DVec3::new(640.0, f64::from(top) * 0.6, 480.0), 2.5, -0.05),
        );
    }
    // The bundled Half Dome DEM: 500 m walls between neighbouring samples.
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/half_dome_ned.asc");
    let (field, _) = hc_dem::import_heights(&path, &Default::default()).unwrap();
    let t = from_field(field);
    for (eye, target) in [
        (
            DVec3::new(6500.0, 2300.0, 11500.0),
            DVec3::new(12100.0, 2000.0, 13040.0),
        ),
        (
            DVec3::new(12100.0, 4000.0, 9000.0),
            DVec3::new(12100.0, 1500.0, 13040.0),
        ),
    ] {
        let c = Camera::look_at(eye, target, 30.0, 21, 15).unwrap();
        let s = check_all(&t, &c);
        assert!(s.hits > 0);
    }
}

#[test]
fn large_heights_and_coordinates() {
    // Heights around 1e5 and coordinates up to 1e5: 101 x 101 samples 1000 apart.
    let t = hc_gen::generate(hc_gen::Kind::Fbm, 101, 101, 5);
    let quant = Quant {
        scale: 0.1,
        offset: 100_000.0,
    };
    let field = HeightField::new(
        Grid::from_row_major_u16(101, 101, &t.decimetres, quant, 4),
        1000.0,
    );
    let t = from_field(field);
    let (_, top) = t.field.grid().min_max();
    check_all(
        &t,
        &cam(
            DVec3::new(95_000.0, f64::from(top) + 2000.0, 99_000.0),
            -2.4,
            -0.3,
        ),
    );
    check_all(
        &t,
        &cam(
            DVec3::new(50_000.0, f64::from(top) + 100.0, -5_000.0),
            0.1,
            -0.05,
        ),
    );
}

#[test]
fn tiny_fields() {
    let cam_at = |eye: DVec3| Camera::look_at(eye, DVec3::new(0.5, 0.0, 0.5), 60.0, W, H).unwrap();
    // 1 x 1 and 1 x N have no cell, so no area: every method and the reference miss.
    for (w, d) in [(1u32, 1u32), (1, 9), (9, 1)] {
        let t = from_heights(w, d, &vec![3.0; (w * d) as usize], 1.0);
        let any = AnyField::new(&t.field, &t.mipmap);
        let c = cam_at(DVec3::new(0.5, 10.0, -3.0));
        with_field!(&any, f => {
            for py in 0..H {
                for px in 0..W {
                    assert_eq!(cast_reference(f, SurfaceKind::Bilinear, &c.ray_f64(px, py)), None);
                    let g = GridRay::new(&c.ray(px, py), f.cell);
                    assert_eq!(naive::cast_dda(f, SurfaceKind::Bilinear, &g, 0.0, &mut RayStats::default()), None);
                }
            }
        });
    }
    // 2 x 2: one cell, seen from above and from the side.
    let t = from_heights(2, 2, &[0.0, 1.0, 2.0, 0.5], 1.0);
    let s = check_all(&t, &cam_at(DVec3::new(0.5, 5.0, -1.0)));
    assert!(s.hits > 0);
    check_all(&t, &cam_at(DVec3::new(-2.0, 0.6, 0.5)));
    // 3 x 2 and 2 x 3.
    check_all(
        &from_heights(3, 2, &[0.0, 1.0, 0.0, 2.0, 0.0, 1.0], 1.0),
        &cam_at(DVec3::new(1.0, 4.0, -2.0)),
    );
    check_all(
        &from_heights(2, 3, &[0.0, 1.0, 0.0, 2.0, 0.0, 1.0], 1.0),
        &cam_at(DVec3::new(1.0, 4.0, -2.0)),
    );
}
