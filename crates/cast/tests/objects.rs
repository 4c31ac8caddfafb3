//! Terrain and objects in one frame (issue 14): for random cameras over terrains scattered
//! with the bundled meshes, and the hard cases (an object straddling the field's border, one
//! floating above every terrain level, two coincident copies, a box whose flat top rays
//! graze, an eye inside an object), every pixel of every method and kernel agrees with a
//! brute-force f64 reference that tests the terrain exactly and every triangle — hit or miss,
//! and the nearest distance — and the `cpu` source's start (the terrain's bound folded with
//! the objects' proxies, both kinds, budgets from one box a copy to many) is never past the
//! hit (`common/objects.rs`, shared with the GPU module's test). Fresh seeds each run
//! (`HC_SEED` to replay).
#![allow(clippy::unwrap_used)]

mod common;

use common::objects::{Bounding, Rng, Seen, cameras, check_frame, scene_for, terrains};
use common::terrain;
use hc_cast::objects::{ShadowBound, fold_proxies};
use hc_cast::{
    AnyField, BoundLevel, DistanceBuffer, Effect, Effects, Frame, Kernel, Method, ObjectStart,
    Objects, Shading, SurfaceKind, fill_cpu, with_field,
};
use hc_scene::ProxyKind;

#[test]
fn terrain_and_objects_agree_with_the_exact_reference_on_every_pixel() {
    let seed = common::seed(5);
    let mut rng = Rng(seed | 1);
    let (mut seen, mut cams) = (Seen::default(), 0u64);
    for (t, scene, inside) in terrains(seed) {
        let any = AnyField::new(&t.field, &t.mipmap);
        let (h_min, h_max) = t.field.height_range();
        let cell = t.field.cell() as f32;
        for cam in cameras(&t, &scene, inside, &mut rng) {
            cams += 1;
            let b = Bounding::draw(&mut rng, &scene, 3);
            let mut dist = DistanceBuffer::new(cam.width, cam.height);
            match BoundLevel::new(&t.pyramid, b.level, cell, h_min) {
                Some(l) => fill_cpu(&mut dist, &cam, &l),
                None => dist.t.fill(0.0),
            }
            fold_proxies(&mut dist, &cam, &b.proxies, cell, 1.0);
            with_field!(&any, f => {
                seen += check_frame(f, (h_min, h_max), &scene, &cam, &dist,
                    &format!("seed {seed}, cpu source, {b}"));
            });
        }
    }
    seen.report(cams);
}

/// With shading and traced shadows, the packets keep their own colours where no object is in
/// view or in the sun's way ([`ShadowBound`]) and hand the rest to the scalar shading: the
/// image must be the scalar kernel's, bit for bit, object shadows on the terrain included.
#[test]
fn packets_with_objects_shade_as_the_scalar_kernel() {
    let seed = common::seed(9);
    let kernels = Kernel::packets_here();
    if kernels.is_empty() {
        println!("no packet kernel on this CPU: nothing to compare");
        return;
    }
    let mut rng = Rng(seed | 1);
    let t = terrain(hc_gen::Kind::Fbm, 97, 81, seed, 2);
    let (scene, inside) = scene_for(&t, seed ^ 0xfade);
    let any = AnyField::new(&t.field, &t.mipmap);
    let (h_min, h_max) = t.field.height_range();
    let cell = t.field.cell() as f32;
    let (ex, _) = t.field.extent_xz();
    let effects = Effects::from_list(
        &[
            Effect::Normals,
            Effect::Sky,
            Effect::TracedShadows,
            Effect::Fog,
        ],
        (4.0 * ex) as f32,
    )
    .unwrap();
    let shading = Shading::for_range(h_min, h_max);
    let (mut pixels, mut shadowed, mut reshaded) = (0u64, 0u64, 0u64);
    for cam in cameras(&t, &scene, inside, &mut rng) {
        let proxies = scene.proxies(ProxyKind::Oriented, 2400);
        let bound = ShadowBound::new(&proxies, shading.sun).unwrap();
        let mut dist = DistanceBuffer::new(cam.width, cam.height);
        fill_cpu(
            &mut dist,
            &cam,
            &BoundLevel::new(&t.pyramid, 2, cell, h_min).unwrap(),
        );
        fold_proxies(&mut dist, &cam, &proxies, cell, 1.0);
        with_field!(&any, f => {
            let n = (cam.width * cam.height) as usize;
            let render = |kernel: Kernel, objects: Option<Objects<'_>>| {
                let frame = Frame {
                    field: f,
                    cam: &cam,
                    method: Method::Raster,
                    surface: SurfaceKind::Bilinear.into(),
                    dist: Some(&dist),
                    shading,
                    rays: cam.rays(),
                    effects,
                    drape: None,
                    shadow_mask: None,
                    kernel,
                    objects,
                };
                let (mut rgba, mut t_hit) = (vec![0u8; 4 * n], vec![0f32; n]);
                for tile in hc_cast::tiles_for(Method::Raster, cam.width, cam.height, 16) {
                    frame.render_tile(tile, &mut rgba, &mut t_hit);
                }
                (rgba, t_hit)
            };
            let with = |_: Kernel, shadows| Some(Objects { scene: &scene, from: ObjectStart::TStart, shadows });
            let want = render(Kernel::Scalar, with(Kernel::Scalar, None));
            let terrain_only = render(kernels[0], None);
            for &k in &kernels {
                let got = render(k, with(k, Some(&bound)));
                for i in 0..n {
                    assert!(got.0[4 * i..4 * i + 4] == want.0[4 * i..4 * i + 4] && got.1[i].to_bits() == want.1[i].to_bits(),
                        "seed {seed}: {} pixel {i} of {cam:?}: {:?} at {} against the scalar kernel's {:?} at {}",
                        k.name(), &got.0[4 * i..4 * i + 4], got.1[i], &want.0[4 * i..4 * i + 4], want.1[i]);
                }
            }
            // Terrain pixels (the same hit with and without objects) that objects darken.
            for i in 0..n {
                pixels += 1;
                let same_hit = terrain_only.1[i].to_bits() == want.1[i].to_bits() && want.1[i] >= 0.0;
                shadowed += u64::from(same_hit && terrain_only.0[4 * i..4 * i + 4] != want.0[4 * i..4 * i + 4]);
                let r = cam.ray_f64(i as u32 % cam.width, i as u32 / cam.width);
                reshaded += u64::from(same_hit && {
                    let p = r.o + r.d * f64::from(want.1[i]);
                    bound.may_shadow(p, f64::from(cell))
                });
            }
        });
    }
    println!(
        "{pixels} pixels: {shadowed} terrain pixels in an object's shadow, {reshaded} terrain pixels the bound sent to the scalar shading; packets equal the scalar kernel on every pixel"
    );
    assert!(
        shadowed > 0,
        "no object shadow on the terrain: the test would not see a lost one"
    );
    assert!(
        reshaded < pixels / 2,
        "the bound sends most pixels to the scalar shading: {reshaded} of {pixels}"
    );
}
