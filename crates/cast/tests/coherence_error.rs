//! `coherence` against the reference: exact (up to f32 rounding) with a level camera, and its
//! known error under a pitched camera measured and printed, not asserted away.
#![allow(clippy::unwrap_used)] // test code

mod common;

use common::{Terrain, ambiguous, same, terrain};
use glam::DVec3;
use hc_cast::{
    AnyField, Camera, Frame, Method, Shading, SurfaceKind, Tile, cast_reference, with_field,
};

/// (pixels, wrong hit/miss, hits with a distance error, f32-ambiguous) for one camera.
fn errors(t: &Terrain, cam: &Camera) -> (u32, u32, u32, u32) {
    let any = AnyField::new(&t.field, &t.mipmap);
    let n = (cam.width * cam.height) as usize;
    let (mut rgba, mut t_hit) = (vec![0u8; 4 * n], vec![0f32; n]);
    let (mut wrong, mut off, mut amb) = (0, 0, 0);
    with_field!(&any, f => {
        let frame = Frame {
            field: f, cam, method: Method::Coherence, surface: SurfaceKind::Bilinear.into(), dist: None,
            shading: Shading::for_range(f.h_min, f.h_max), rays: cam.rays(), effects: hc_cast::Effects::BASIC, drape: None, shadow_mask: None, kernel: hc_cast::Kernel::Auto, objects: None,
        };
        frame.render_tile(Tile { x0: 0, y0: 0, w: cam.width, h: cam.height }, &mut rgba, &mut t_hit);
        for py in 0..cam.height {
            for px in 0..cam.width {
                let ray = cam.ray_f64(px, py);
                let want = cast_reference(f, SurfaceKind::Bilinear, &ray);
                let th = t_hit[(py * cam.width + px) as usize];
                let got = (th >= 0.0).then_some(f64::from(th));
                if same(want, got) {
                    continue;
                }
                if ambiguous(f, SurfaceKind::Bilinear, &ray, want, got) {
                    amb += 1;
                } else if want.is_some() == got.is_some() {
                    off += 1;
                } else {
                    wrong += 1;
                }
            }
        }
    });
    (cam.width * cam.height, wrong, off, amb)
}

#[test]
fn exact_for_a_level_camera_and_measured_when_pitched() {
    let t = terrain(hc_gen::Kind::Fbm, 200, 200, 4, 4);
    let (_, top) = t.field.grid().min_max();
    let eye = DVec3::new(300.0, f64::from(top) + 30.0, 200.0);
    let level = Camera {
        eye,
        yaw: 0.6,
        pitch: 0.0,
        fov_y: 50f64.to_radians(),
        width: 64,
        height: 48,
    };
    let (n, wrong, off, amb) = errors(&t, &level);
    assert_eq!(
        (wrong, off),
        (0, 0),
        "level camera: {wrong} wrong hit/miss, {off} wrong distances ({amb} ambiguous) of {n}"
    );
    for kind in [hc_gen::Kind::Fbm, hc_gen::Kind::Cliffs] {
        let t = terrain(kind, 200, 200, 4, 4);
        for pitch_deg in [-10.0f64, -30.0, -60.0] {
            let cam = Camera {
                pitch: pitch_deg.to_radians(),
                ..level
            };
            let (n, wrong, off, amb) = errors(&t, &cam);
            println!(
                "coherence, {} pitch {pitch_deg} deg: {wrong} wrong hit/miss and {off} wrong distances of {n} pixels ({:.2}%), {amb} f32-ambiguous",
                kind.name(),
                100.0 * f64::from(wrong + off) / f64::from(n)
            );
        }
    }
}
