//! A session with a scene's objects keeps casting them whatever is changed between runs: a
//! new render profile or thread count (which rebuilds the caster), and new proxies or a new
//! search start (`Session::set_objects`, the bench's variants) give the same object pixels,
//! from the `cpu` source and, where a Vulkan device opens (lavapipe in CI), the GPU module.
#![allow(clippy::unwrap_used)]

use glam::DVec3;
use hc_field::{Grid, HeightField, Pack, Quant};
use hc_pipeline::Capture;
use hc_session::{CameraSpec, DistanceChoice, GpuAccess, Recorder, RenderConfig, RunMode, Session};

/// Object pixels and hits of one frame.
fn frame(s: &mut Session<'_>) -> (u64, u64) {
    let (mut source, mut sink, mut rec) =
        (s.fixed_source(1), Capture::default(), Recorder::default());
    s.run(&mut source, &mut sink, &mut [&mut rec], RunMode::Sequential)
        .unwrap();
    (rec.object_hits, rec.hits)
}

#[test]
fn objects_survive_new_profiles_threads_and_proxies() {
    let dir = tempfile::tempdir().unwrap();
    let t = hc_gen::generate(hc_gen::Kind::Fbm, 65, 65, 3);
    let quant = Quant {
        scale: hc_gen::Z_SCALE as f32,
        offset: 0.0,
    };
    let field = HeightField::new(
        Grid::from_row_major_u16(65, 65, &t.decimetres, quant, 4),
        10.0,
    );
    let path = dir.path().join("t.hcf");
    hc_prep::build_and_write(
        &field,
        None,
        &hc_prep::Bake::default(),
        "objects".into(),
        &path,
        false,
    )
    .unwrap();
    let obj = dir.path().join("cube.obj");
    let mut text = String::new();
    for i in 0..8 {
        text += &format!("v {} {} {}\n", i & 1, (i >> 1) & 1, (i >> 2) & 1);
    }
    for f in [
        [1, 5, 7, 3],
        [2, 4, 8, 6],
        [1, 2, 6, 5],
        [3, 7, 8, 4],
        [1, 3, 4, 2],
        [5, 6, 8, 7],
    ] {
        text += &format!(
            "f {} {} {}\nf {} {} {}\n",
            f[0], f[1], f[2], f[0], f[2], f[3]
        );
    }
    std::fs::write(&obj, text).unwrap();
    let pack = Pack::open(&path).unwrap();
    let top = f64::from(field.height_range().1);
    let mut choices = vec![DistanceChoice::Cpu];
    match hc_gpu::gpu_for_tests() {
        Some(_) => choices.push(DistanceChoice::Vulkan),
        None => println!("no Vulkan device: the cpu source only"),
    }
    for choice in choices {
        let mut cfg = RenderConfig::new(&path);
        cfg.method = hc_cast::Method::Raster;
        cfg.size = (64, 48);
        cfg.distance = choice;
        cfg.camera = CameraSpec::LookAt {
            eye: DVec3::new(320.0, top + 250.0, -300.0),
            target: DVec3::new(320.0, top * 0.5, 300.0),
            fov: 50.0,
        };
        cfg.objects.base = dir.path().to_path_buf();
        for (k, x) in [200.0, 420.0].into_iter().enumerate() {
            cfg.objects.specs.push(hc_scene::ObjectSpec {
                model: "cube.obj".into(),
                texture: None,
                scale: 60.0,
                yaw: 20.0 * k as f64,
                position: Some([x, 250.0]),
                scatter: None,
                lift: 0.0,
            });
        }
        let mut s = Session::new(&cfg, &pack, GpuAccess::Open).unwrap();
        assert_eq!(s.object_size(), (2, 24));
        let first = frame(&mut s);
        println!("{choice:?}: {} object pixels, {} hits", first.0, first.1);
        assert!(
            first.0 > 50,
            "{choice:?}: the cubes cover only {} pixels",
            first.0
        );
        // A new profile and thread count rebuild the caster.
        let mut params = hc_cast::RenderParams::exact();
        params.name = "other".into();
        s.set_params(params, 1).unwrap();
        assert_eq!(
            frame(&mut s),
            first,
            "{choice:?}: a new profile lost the objects"
        );
        for (kind, budget, from) in [
            (hc_scene::ProxyKind::Boxes, 12, hc_cast::ObjectStart::TStart),
            (
                hc_scene::ProxyKind::Oriented,
                2400,
                hc_cast::ObjectStart::Camera,
            ),
            (
                hc_scene::ProxyKind::Oriented,
                24,
                hc_cast::ObjectStart::TStart,
            ),
        ] {
            s.set_objects(kind, budget, from).unwrap();
            assert!(s.proxy_count() >= 1);
            assert_eq!(
                frame(&mut s),
                first,
                "{choice:?}: {kind:?} proxies within {budget}, from {from:?}: other object pixels"
            );
        }
        assert!(
            s.set_objects(hc_scene::ProxyKind::Boxes, 11, hc_cast::ObjectStart::TStart)
                .is_err()
        );
    }
}
