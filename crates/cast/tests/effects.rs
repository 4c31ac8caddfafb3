//! "Simulate only the effects a scene calls for": an effect that is not listed does no work —
//! the counters of texels read and shadow rays cast stay at zero, and the frame is not even
//! handed the texture — while a listed one does.
#![allow(clippy::unwrap_used)] // test code

mod common;

use common::terrain;
use glam::DVec3;
use hc_cast::{
    AnyField, Camera, Drape, Effects, Frame, Method, Shading, SurfaceKind, Tile, TileStats,
    with_field,
};

fn render(
    t: &common::Terrain,
    effects: Effects,
    texture: Option<&hc_field::Texture>,
    mask: Option<&hc_field::ShadowMask>,
    sun: glam::Vec3,
) -> (TileStats, Vec<u8>) {
    let any = AnyField::new(&t.field, &t.mipmap);
    let (_, top) = t.field.grid().min_max();
    let cam = Camera::look_at(
        DVec3::new(-100.0, f64::from(top) * 2.0, -100.0),
        DVec3::new(400.0, 0.0, 400.0),
        50.0,
        48,
        32,
    )
    .unwrap();
    let n = (cam.width * cam.height) as usize;
    let (mut rgba, mut t_hit) = (vec![0u8; 4 * n], vec![0f32; n]);
    let st = with_field!(&any, f => {
        let drape = texture.map(|texture| Drape {
            texture,
            extent: [(t.field.width() - 1) as f32, (t.field.depth() - 1) as f32],
            pixel_angle: (2.0 * (cam.fov_y * 0.5).tan() / f64::from(cam.height)) as f32,
            cell: f.cell,
            mip_bias: 0.0,
        });
        let shading = Shading { sun, ..Shading::for_range(f.h_min, f.h_max) };
        let frame = Frame { field: f, cam: &cam, method: Method::Quadtree, surface: SurfaceKind::Bilinear.into(), dist: None, shading, rays: cam.rays(), effects, drape, shadow_mask: mask, kernel: hc_cast::Kernel::Auto, objects: None };
        frame.render_tile(Tile { x0: 0, y0: 0, w: cam.width, h: cam.height }, &mut rgba, &mut t_hit)
    });
    (st, rgba)
}

#[test]
fn unlisted_effects_do_no_work() {
    let t = terrain(hc_gen::Kind::Ridged, 81, 81, 2, 4);
    let texels: Vec<u8> = (0..64 * 64)
        .flat_map(|i| [(i % 64 * 4) as u8, (i / 64 * 4) as u8, 90, 255])
        .collect();
    let texture = hc_field::Texture::from_rgba8(64, 64, texels, 1 << 14);
    let low_sun = glam::Vec3::new(1.0, 0.15, 0.2).normalize();

    let (basic, img_basic) = render(&t, Effects::BASIC, None, None, low_sun);
    assert!(basic.hits > 0);
    assert_eq!((basic.effects.texels, basic.effects.shadow_rays), (0, 0));

    let textured = Effects {
        texture: true,
        mip: true,
        ..Effects::BASIC
    };
    let (tx, img_tx) = render(&t, textured, Some(&texture), None, low_sun);
    assert!(tx.effects.texels >= 4 * tx.hits && tx.effects.shadow_rays == 0);
    assert_ne!(img_basic, img_tx);

    let shadows = Effects {
        traced_shadows: true,
        ..Effects::BASIC
    };
    let (sh, img_sh) = render(&t, shadows, None, None, low_sun);
    assert!(sh.effects.shadow_rays > 0 && sh.effects.texels == 0);
    // A low sun over ridged terrain puts some lit faces in shadow: darker, never brighter.
    let (mut darker, mut brighter) = (0, 0);
    for (a, b) in img_basic.chunks_exact(4).zip(img_sh.chunks_exact(4)) {
        darker += usize::from(b[0] < a[0]);
        brighter += usize::from(b[0] > a[0]);
    }
    assert!(
        darker > 0 && brighter == 0,
        "{darker} darker, {brighter} brighter"
    );

    // Baked shadows for the same low sun: the mask is read only when listed, and darkens.
    let sun = hc_field::Sun {
        azimuth_deg: 90.0 - 11.3,
        elevation_deg: 8.4,
    };
    let mask = hc_prep::bake_shadows(&t.field, sun);
    let sun_dir = glam::Vec3::from(sun.dir());
    let (plain, img_plain) = render(&t, Effects::BASIC, None, Some(&mask), sun_dir);
    assert_eq!(plain.effects.mask_reads, 0);
    let (baked, img_baked) = render(
        &t,
        Effects {
            baked_shadows: true,
            ..Effects::BASIC
        },
        None,
        Some(&mask),
        sun_dir,
    );
    assert!(baked.effects.mask_reads > 0 && baked.effects.shadow_rays == 0);
    let darker = img_plain
        .chunks_exact(4)
        .zip(img_baked.chunks_exact(4))
        .filter(|(a, b)| b[0] < a[0])
        .count();
    let brighter = img_plain
        .chunks_exact(4)
        .zip(img_baked.chunks_exact(4))
        .filter(|(a, b)| b[0] > a[0])
        .count();
    assert!(
        darker > 0 && brighter == 0,
        "{darker} darker, {brighter} brighter"
    );

    // Names parse, and nonsense is refused.
    assert_eq!(
        Effects::from_names(["normals", "sky"], 1.0).unwrap(),
        Effects::BASIC
    );
    assert!(Effects::from_names(["sparkles"], 1.0).is_err());
    assert!(Effects::from_names(["mip"], 1.0).is_err());
    assert!(Effects::from_names(["baked-shadows"], 1.0).is_err());
}

/// Baked normals are smooth normals from half-float gradients: within a few 1e-4 rad of them
/// at random points of random cells, on every terrain kind; without a map, smooth exactly.
#[test]
fn baked_normals_are_smooth_normals_within_half_precision() {
    let seed = common::seed(5);
    let mut s = seed | 1;
    // Uniform in [0, 1), never 1: 24 bits fit an f32 exactly. (53 bits divided by 2^53 round
    // to 1.0 near the top, which drew the cell past the last one: CI seed 1797516676273190061.)
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut worst = 0f32;
    for (k, kind) in hc_gen::Kind::ALL.into_iter().enumerate() {
        let t = terrain(kind, 57 + k as u32, 45, seed.wrapping_add(k as u64), 3);
        let map = hc_prep::bake_normals(&t.field);
        let plain = AnyField::new(&t.field, &t.mipmap);
        let baked = AnyField::new(&t.field, &t.mipmap).with_normals(&map);
        let (AnyField::U16(p), AnyField::U16(b)) = (&plain, &baked) else {
            panic!("16-bit terrain")
        };
        for _ in 0..2000 {
            let (c, r) = (
                (rnd() * (t.field.width() - 1) as f32) as u32,
                (rnd() * (t.field.depth() - 1) as f32) as u32,
            );
            // Relative to the hit's own cell, as a primary ray's positions are.
            let (x, z) = (rnd(), rnd());
            let g = hc_cast::GridRay {
                o: [x, 1e4, z],
                d: [0.0, -1.0, 0.0],
                base: [i64::from(c), i64::from(r)],
            };
            let hit = hc_cast::Hit { t: 1e4, c, r };
            let smooth = hc_cast::shade::smooth_normal(p, &g, &hit);
            assert_eq!(
                hc_cast::shade::baked_normal(p, &g, &hit),
                smooth,
                "no map: smooth"
            );
            let n = hc_cast::shade::baked_normal(b, &g, &hit);
            let angle = n.dot(smooth).clamp(-1.0, 1.0).acos();
            worst = worst.max(angle);
            assert!(
                angle < 2e-3,
                "seed {seed} {kind:?} ({x}, {z}): baked {n} smooth {smooth}, {angle} rad"
            );
        }
    }
    println!("largest angle between baked and smooth normals: {worst:.2e} rad");
}
