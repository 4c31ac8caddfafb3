//! Terrain and objects in one frame (issue 14): for random cameras over terrains scattered
//! with the bundled meshes, and the hard cases (an object straddling the field's border, one
//! floating above every terrain level, two coincident copies, a box whose flat top rays
//! graze, an eye inside an object), every pixel of every method and kernel agrees with a
//! brute-force f64 reference that tests the terrain exactly and every triangle — hit or miss,
//! and the nearest distance — and the `cpu` source's start (the terrain's bound folded with
//! the objects' proxies, both kinds, budgets from one box a copy to many) is never past the
//! hit. Fresh seeds each run (`HC_SEED` to replay).
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use common::{Terrain, same, terrain};
use glam::DVec3;
use hc_cast::objects::{ShadowBound, fold_proxies};
use hc_cast::{
    AnyField, BoundLevel, Camera, DistanceBuffer, Effect, Effects, Frame, Kernel, Method,
    ObjectStart, Objects, RayD, Shading, SurfaceKind, cast_reference, fill_cpu, raster, with_field,
};
use hc_scene::{ObjectSpec, ProxyKind, Scatter, Scene};

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data")
}

/// A closed unit cube `[0, 1]^3`, faces wound outwards, written once per process.
fn cube_obj() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hc-objects-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("cube.obj");
    let mut s = String::new();
    for i in 0..8 {
        s += &format!("v {} {} {}\n", i & 1, (i >> 1) & 1, (i >> 2) & 1);
    }
    // Corner i: x = bit 0, y = bit 1, z = bit 2 (1-based in OBJ).
    for f in [
        [1, 5, 7, 3], // x = 0
        [2, 4, 8, 6], // x = 1
        [1, 2, 6, 5], // y = 0
        [3, 7, 8, 4], // y = 1
        [1, 3, 4, 2], // z = 0
        [5, 6, 8, 7], // z = 1
    ] {
        s += &format!(
            "f {} {} {}\nf {} {} {}\n",
            f[0], f[1], f[2], f[0], f[2], f[3]
        );
    }
    std::fs::write(&p, s).unwrap();
    p
}

fn at(model: PathBuf, scale: f64, yaw: f64, position: [f64; 2], lift: f64) -> ObjectSpec {
    ObjectSpec {
        model,
        texture: None,
        scale,
        yaw,
        position: Some(position),
        scatter: None,
        lift,
    }
}

/// The scene over `t`: a scatter of Spot, a Spot straddling the border at x = 0, a teapot
/// floating above every terrain level, two coincident cubes and a cube of its own.
fn scene_for(t: &Terrain, seed: u64) -> (Scene, DVec3) {
    let (ex, ez) = t.field.extent_xz();
    let (h_min, h_max) = t.field.height_range();
    let relief = f64::from(h_max - h_min).max(1.0);
    let spot = PathBuf::from("meshes/spot_triangulated.obj");
    let teapot = PathBuf::from("meshes/teapot.obj");
    let cube = cube_obj();
    let high = f64::from(h_max) + relief;
    let specs = vec![
        ObjectSpec {
            model: spot.clone(),
            texture: None,
            scale: ex * 0.05,
            yaw: 0.0,
            position: None,
            scatter: Some(Scatter {
                count: 5,
                seed,
                min_gap: 1.0,
            }),
            lift: 0.0,
        },
        at(spot, ex * 0.08, 75.0, [0.0, ez * 0.5], 0.0),
        at(teapot, ex * 0.02, 20.0, [ex * 0.6, ez * 0.35], high),
        at(cube.clone(), ex * 0.06, 10.0, [ex * 0.3, ez * 0.7], 0.0),
        at(cube.clone(), ex * 0.06, 10.0, [ex * 0.3, ez * 0.7], 0.0),
        at(cube, ex * 0.05, 0.0, [ex * 0.75, ez * 0.8], relief * 0.2),
    ];
    let scene = Scene::load(&specs, &data(), [ex, ez], &|x, z| {
        t.field.height_at(x, z).unwrap_or(0.0)
    })
    .unwrap();
    // A point inside the floating teapot (its body is about 3 x 3 x 4 model units above
    // its origin): an eye there is inside the object and its proxies.
    let inside = DVec3::new(ex * 0.6, high + ex * 0.02 * 1.5, ez * 0.35);
    (scene, inside)
}

/// The nearest of the terrain's exact hit and every triangle's, in f64.
fn reference(
    f: &hc_cast::CastField<'_, impl hc_field::Sample>,
    scene: &Scene,
    r: &RayD,
) -> Option<f64> {
    let terrain = cast_reference(f, SurfaceKind::Bilinear, r);
    let object = scene.reference_hit(r.o, r.d, 0.0, terrain.unwrap_or(f64::INFINITY));
    object.map(|h| h.t).or(terrain)
}

/// Whether `got` is the exact answer for the ray moved by rounding's size along some axis
/// (f32 at a decision boundary: a field edge, a triangle's edge, a grazing face).
fn ambiguous(
    f: &hc_cast::CastField<'_, impl hc_field::Sample>,
    scene: &Scene,
    r: &RayD,
    got: Option<f64>,
) -> bool {
    let scale = 2e-6 * (r.o.length() + got.unwrap_or(0.0) + f64::from(f.cell) * 100.0);
    [
        DVec3::X,
        DVec3::Y,
        DVec3::Z,
        -DVec3::X,
        -DVec3::Y,
        -DVec3::Z,
    ]
    .iter()
    .any(|&a| {
        same(
            reference(
                f,
                scene,
                &RayD {
                    o: r.o + a * scale,
                    d: r.d,
                },
            ),
            got,
        )
    })
}

struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Cameras looking at the objects and the field from all around, the eye inside an object
/// among them, and one level with the lone cube's flat top (rays grazing it).
fn cameras(t: &Terrain, scene: &Scene, inside: DVec3, rng: &mut Rng) -> Vec<Camera> {
    let (ex, ez) = t.field.extent_xz();
    let (_, h_max) = t.field.height_range();
    let top = f64::from(h_max).max(1.0);
    let targets: Vec<DVec3> = scene
        .objects
        .iter()
        .flat_map(|o| {
            o.instances
                .iter()
                .map(|i| i.position + DVec3::Y * (0.5 * i.scale))
        })
        .collect();
    let mut v = Vec::new();
    while v.len() < 6 {
        let (eye, target) = if rng.unit() < 0.7 {
            // Near an object, from any side and a little above.
            let target = targets[(rng.unit() * targets.len() as f64) as usize % targets.len()];
            let a = rng.unit() * std::f64::consts::TAU;
            let away = (0.05 + 0.2 * rng.unit()) * ex;
            let up = (0.05 + 0.5 * rng.unit()) * away;
            (
                target + DVec3::new(a.cos() * away, up, a.sin() * away),
                target,
            )
        } else {
            let eye = DVec3::new(
                (rng.unit() * 1.6 - 0.3) * ex,
                (rng.unit() * 2.5 + 0.05) * top,
                (rng.unit() * 1.6 - 0.3) * ez,
            );
            (
                eye,
                DVec3::new(rng.unit() * ex, rng.unit() * top * 0.5, rng.unit() * ez),
            )
        };
        if let Some(c) = Camera::look_at(eye, target, 25.0 + rng.unit() * 60.0, 40, 28) {
            v.push(c);
        }
    }
    let heading = DVec3::new(rng.unit() - 0.5, 0.0, rng.unit() - 0.5);
    v.push(
        Camera::look_at(
            inside,
            inside + heading + DVec3::new(0.0, -0.3, 0.0),
            80.0,
            40,
            28,
        )
        .unwrap(),
    );
    // Level with the lone cube's top: its origin stands at (0.75 ex, ground + lift, 0.8 ez).
    let cube = &scene.objects[5];
    let p = cube.instances[0].position;
    let y_top = p.y + cube.instances[0].scale;
    let eye = DVec3::new(p.x - 0.3 * ex, y_top, p.z - 0.1 * ez);
    v.push(
        Camera::look_at(
            eye,
            DVec3::new(p.x + 0.02 * ex, y_top, p.z + 0.02 * ez),
            30.0,
            40,
            28,
        )
        .unwrap(),
    );
    v
}

#[test]
fn terrain_and_objects_agree_with_the_exact_reference_on_every_pixel() {
    let seed = std::env::var("HC_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(5, |d| d.as_nanos() as u64)
        });
    println!("seed {seed} (HC_SEED={seed} to replay)");
    let mut rng = Rng(seed | 1);
    let (mut pixels, mut hits, mut object_hits, mut cams, mut amb, mut results) =
        (0u64, 0u64, 0u64, 0u64, 0u64, 0u64);
    for (k, kind) in [hc_gen::Kind::Fbm, hc_gen::Kind::Cliffs]
        .into_iter()
        .enumerate()
    {
        let t = terrain(kind, 81 + 16 * k as u32, 73, seed.wrapping_add(k as u64), 2);
        let (scene, inside) = scene_for(&t, seed ^ 0x5eed);
        let any = AnyField::new(&t.field, &t.mipmap);
        let (h_min, h_max) = t.field.height_range();
        let cell = t.field.cell() as f32;
        for cam in cameras(&t, &scene, inside, &mut rng) {
            cams += 1;
            let level = 1 + (rng.unit() * 3.0) as usize;
            let kind_p = if rng.unit() < 0.5 {
                ProxyKind::Boxes
            } else {
                ProxyKind::Oriented
            };
            let budget = [12, 240, 2400][(rng.unit() * 3.0) as usize % 3];
            let proxies = scene.proxies(kind_p, budget);
            let mut dist = DistanceBuffer::new(cam.width, cam.height);
            match BoundLevel::new(&t.pyramid, level, cell, h_min) {
                Some(b) => fill_cpu(&mut dist, &cam, &b),
                None => dist.t.fill(0.0),
            }
            fold_proxies(&mut dist, &cam, &proxies, cell, 1.0);
            with_field!(&any, f => {
                // Per pixel the terrain's exact hit and the nearest triangle's (any distance):
                // the reference is the nearer.
                let exact: Vec<(Option<f64>, Option<f64>)> = (0..cam.height)
                    .flat_map(|py| (0..cam.width).map(move |px| (px, py)))
                    .map(|(px, py)| {
                        let r = cam.ray_f64(px, py);
                        (
                            cast_reference(f, SurfaceKind::Bilinear, &r),
                            scene.reference_hit(r.o, r.d, 0.0, f64::INFINITY).map(|h| h.t),
                        )
                    })
                    .collect();
                let want: Vec<Option<f64>> = exact
                    .iter()
                    .map(|&(t, o)| match (t, o) {
                        (Some(t), Some(o)) => Some(t.min(o)),
                        (t, o) => t.or(o),
                    })
                    .collect();
                for (i, &(terrain_hit, object_hit)) in exact.iter().enumerate() {
                    let (px, py) = (i as u32 % cam.width, i as u32 / cam.width);
                    pixels += 1;
                    hits += u64::from(want[i].is_some());
                    object_hits += u64::from(want[i].is_some() && want[i] != terrain_hit);
                    // The terrain's start is at or before the terrain's hit, the proxies' at
                    // or before the objects'.
                    for (what, th, start) in [("terrain", terrain_hit, dist.t[i]), ("objects", object_hit, dist.objects[i])] {
                        if let Some(th) = th {
                            let ts = raster::start_of(start);
                            assert!(ts.is_some_and(|ts| f64::from(ts) <= th),
                                "seed {seed}: pixel ({px}, {py}) of {cam:?} (level {level}, {kind_p:?} proxies within {budget}): {what}' start {start} against their hit {th}");
                        }
                    }
                }
                let mut runs: Vec<(Method, Kernel, ObjectStart)> = vec![
                    (Method::Naive, Kernel::Scalar, ObjectStart::TStart),
                    (Method::Quadtree, Kernel::Scalar, ObjectStart::TStart),
                    (Method::Raster, Kernel::Scalar, ObjectStart::TStart),
                    (Method::Raster, Kernel::Scalar, ObjectStart::Camera),
                    (Method::Hybrid, Kernel::Scalar, ObjectStart::TStart),
                ];
                for kp in Kernel::packets_here() {
                    runs.push((Method::Raster, kp, ObjectStart::TStart));
                    runs.push((Method::Hybrid, kp, ObjectStart::TStart));
                }
                for (method, kernel, from) in runs {
                    let frame = Frame {
                        field: f,
                        cam: &cam,
                        method,
                        surface: SurfaceKind::Bilinear.into(),
                        dist: Some(&dist),
                        shading: Shading::for_range(h_min, h_max),
                        rays: cam.rays(),
                        effects: Effects::NONE,
                        drape: None,
                        shadow_mask: None,
                        kernel,
                        objects: Some(Objects { scene: &scene, from, shadows: None }),
                    };
                    let n = (cam.width * cam.height) as usize;
                    let (mut rgba, mut t_hit) = (vec![0u8; 4 * n], vec![0f32; n]);
                    for tile in hc_cast::tiles_for(method, cam.width, cam.height, 16) {
                        frame.render_tile(tile, &mut rgba, &mut t_hit);
                    }
                    for (i, w) in want.iter().enumerate() {
                        let got = (t_hit[i] >= 0.0).then(|| f64::from(t_hit[i]));
                        results += 1;
                        if same(*w, got) {
                            continue;
                        }
                        let (px, py) = (i as u32 % cam.width, i as u32 / cam.width);
                        assert!(ambiguous(f, &scene, &cam.ray_f64(px, py), got),
                            "seed {seed}: {} ({}, objects from {}) pixel ({px}, {py}) of {cam:?}: {got:?}, reference {w:?} (level {level}, {kind_p:?} proxies within {budget})",
                            method.name(), kernel.name(), from.name());
                        amb += 1;
                    }
                }
            });
        }
    }
    println!(
        "{cams} cameras, {pixels} pixels ({hits} hits, {object_hits} on objects), {results} method results: 0 t_start violations, {amb} f32-ambiguous results (the reference's for a ray moved by 2e-6 relative)"
    );
    assert!(
        object_hits * 20 > pixels,
        "the cameras saw too few objects: {object_hits} of {pixels} pixels"
    );
    assert!(amb * 200 <= results, "{amb} ambiguous of {results}");
}

/// With shading and traced shadows, the packets keep their own colours where no object is in
/// view or in the sun's way ([`ShadowBound`]) and hand the rest to the scalar shading: the
/// image must be the scalar kernel's, bit for bit, object shadows on the terrain included.
#[test]
fn packets_with_objects_shade_as_the_scalar_kernel() {
    let seed = std::env::var("HC_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(9, |d| d.as_nanos() as u64)
        });
    println!("seed {seed} (HC_SEED={seed} to replay)");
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
