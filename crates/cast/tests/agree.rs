//! Exact methods agree with `reference` on every pixel of random cameras over random and hard
//! terrains: the same hit or miss, and hit distances within a stated tolerance.
#![allow(clippy::unwrap_used)] // test code

mod common;

use common::{Seen, compare, terrain};
use glam::DVec3;
use hc_cast::{Camera, SurfaceKind};
use proptest::prelude::*;

fn kinds() -> impl Strategy<Value = hc_gen::Kind> {
    prop::sample::select(hc_gen::Kind::ALL.to_vec())
}

/// Camera parameters as fractions of the field: eye from inside the footprint to well outside,
/// from below the lowest point to far above, looking at a random point of the field.
type CamParams = ((f64, f64, f64), (f64, f64, f64), f64);

fn cam_params() -> impl Strategy<Value = CamParams> {
    (
        (-0.5f64..1.5, -0.5f64..1.5, -0.2f64..3.0),
        (0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0),
        20.0f64..90.0,
    )
}

fn camera(p: CamParams, extent: f64, top: f64) -> Option<Camera> {
    let ((ex, ez, ey), (tx, tz, ty), fov) = p;
    let eye = DVec3::new(ex * extent, ey * top, ez * extent);
    let target = DVec3::new(tx * extent, ty * top * 0.5, tz * extent);
    Camera::look_at(eye, target, fov, 24, 16)
}

static SEEN: std::sync::Mutex<Seen> = std::sync::Mutex::new(Seen {
    pixels: 0,
    hits: 0,
    ambiguous: 0,
});

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(48), ..ProptestConfig::default() })]

    #[test]
    fn exact_methods_agree_with_reference(
        kind in kinds(),
        (w, d) in (2u32..70, 2u32..70),
        seed in 0u64..1000,
        shift in 0u32..5,
        cams in prop::collection::vec(cam_params(), 4),
        triangles in any::<bool>(),
        level in 1usize..5,
    ) {
        let t = terrain(kind, w, d, seed, shift);
        let extent = f64::from(w.max(d) - 1) * hc_gen::CELL_METRES;
        let (_, top) = t.field.grid().min_max();
        let surface = if triangles { SurfaceKind::Triangles } else { SurfaceKind::Bilinear };
        for p in cams {
            if let Some(cam) = camera(p, extent, f64::from(top).max(1.0)) {
                let mut seen = SEEN.lock().unwrap();
                prop_assert_eq!(compare(&t, &cam, surface, level, &mut seen), Ok(()));
            }
        }
        let seen = SEEN.lock().unwrap();
        println!("agreement so far ({}): {} pixels, {} hits, {} f32-ambiguous method results", common::kernels_covered(), seen.pixels, seen.hits, seen.ambiguous);
    }
}
