//! The `tiles` distance source (`hc_cast::TileRaster`): the level's volume rasterized tile by
//! tile gives, on every pixel of random cameras over random terrains, levels and tile sizes,
//! the start its twin (the `cpu` source's per-ray walk) gives, to rounding; never a start past
//! the f64 reference's hit, never a bypass where the reference hits; and every method started
//! from it agrees with the reference on both surfaces. The eye ranges over, beside, inside and
//! below the field (below the floor: the per-ray path). The hard cases (`hard_cases.rs`) run it
//! too, through `common::check_all`.
#![allow(clippy::unwrap_used)]

mod common;

use common::{Seen, compare_buffer, terrain, tile_starts, twin_of_tiles};
use glam::DVec3;
use hc_cast::{Camera, SurfaceKind};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(48), ..ProptestConfig::default() })]

    #[test]
    fn tiles_equal_the_cpu_source_and_start_before_every_hit(
        kind in prop::sample::select(hc_gen::Kind::ALL.to_vec()),
        (w, d) in (2u32..150, 2u32..150),
        seed in 0u64..1000,
        shift in 0u32..5,
        level in 1usize..6,
        size in 1u32..24,
        bilinear in any::<bool>(),
        eyes in prop::collection::vec(((-0.5f64..1.5, -0.5f64..1.5, -0.3f64..3.0), (0.0f64..1.0, 0.0f64..1.0), 20.0f64..100.0), 3),
    ) {
        let t = terrain(kind, w, d, seed, shift);
        let extent = f64::from(w.max(d) - 1) * hc_gen::CELL_METRES;
        let (lo, top) = t.field.grid().min_max();
        let (lo, top) = (f64::from(lo), f64::from(top).max(1.0));
        let surface = if bilinear { SurfaceKind::Bilinear } else { SurfaceKind::Triangles };
        let mut seen = Seen::default();
        for ((ex, ez, ey), (tx, tz), fov) in eyes {
            // Heights from under the floor to three times the top.
            let eye = DVec3::new(ex * extent, lo + ey * (top - lo).max(1.0), ez * extent);
            let target = DVec3::new(tx * extent, 0.2 * top, tz * extent);
            let Some(cam) = Camera::look_at(eye, target, fov, 29, 23) else { continue };
            let Some(dist) = tile_starts(&t, &cam, level, size) else { return Ok(()) };
            if let Err(e) = twin_of_tiles(&t, &cam, level, &dist) {
                prop_assert!(false, "{}", e);
            }
            let what = format!("tiles source at level {level}, tiles of {size}");
            if let Err(e) = compare_buffer(&t, &cam, surface, &dist, &what, &mut seen) {
                prop_assert!(false, "{}", e);
            }
        }
    }
}

/// Straight down and straight up, the eye on the field's border lines, and a camera whose
/// frame is one tile: the degenerate frusta of the walk.
#[test]
fn degenerate_views() {
    let t = terrain(hc_gen::Kind::Fbm, 65, 49, 11, 2);
    let (_, top) = t.field.grid().min_max();
    let top = f64::from(top);
    let mut seen = Seen::default();
    for (eye, pitch) in [
        (
            DVec3::new(320.0, top * 2.0, 240.0),
            -std::f64::consts::FRAC_PI_2,
        ),
        (DVec3::new(0.0, top * 1.5, 240.0), -1.2),
        (DVec3::new(640.0, top * 1.1, 0.0), -0.4),
        (DVec3::new(-200.0, -50.0, 100.0), 1.0),
        (DVec3::new(300.0, top + 1.0, 200.0), 0.0),
    ] {
        for (w, h, size) in [(33, 17, 16), (8, 8, 8), (1, 1, 1)] {
            let cam = Camera {
                eye,
                yaw: 0.7,
                pitch,
                fov_y: 50f64.to_radians(),
                width: w,
                height: h,
            };
            for level in 1..=3 {
                let dist = tile_starts(&t, &cam, level, size).unwrap();
                twin_of_tiles(&t, &cam, level, &dist).unwrap();
                compare_buffer(&t, &cam, SurfaceKind::Triangles, &dist, "tiles", &mut seen)
                    .unwrap();
            }
        }
    }
    assert!(seen.hits > 0);
}
