//! The `tiles` source through a whole session (issue 30): frames whose starts are rasterized
//! inside the casting jobs render the image the `cpu` source's starts do, for every method
//! that reads starts, pipelined and one after the other; the session names the source.
#![allow(clippy::unwrap_used)]

use glam::DVec3;
use hc_field::{Grid, HeightField, Pack, Quant};
use hc_pipeline::Capture;
use hc_session::{CameraSpec, DistanceChoice, GpuAccess, Recorder, RenderConfig, RunMode, Session};

#[test]
fn tiles_render_what_the_cpu_source_renders() {
    let t = hc_gen::generate(hc_gen::Kind::Fbm, 193, 161, 5);
    let quant = Quant {
        scale: hc_gen::Z_SCALE as f32,
        offset: 0.0,
    };
    let field = HeightField::new(
        Grid::from_row_major_u16(193, 161, &t.decimetres, quant, 4),
        10.0,
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.hcf");
    hc_prep::build_and_write(
        &field,
        None,
        &hc_prep::Bake::default(),
        "tiles".into(),
        &path,
        false,
    )
    .unwrap();
    let pack = Pack::open(&path).unwrap();
    let top = f64::from(pack.field().height_range().1);
    for method in [hc_cast::Method::Raster, hc_cast::Method::Hybrid] {
        for mode in [RunMode::Sequential, RunMode::Pipelined { workspaces: 3 }] {
            let mut images = Vec::new();
            for distance in [DistanceChoice::Cpu, DistanceChoice::Tiles] {
                let mut cfg = RenderConfig::new(&path);
                cfg.method = method;
                cfg.size = (97, 61);
                cfg.distance = distance;
                cfg.bound = hc_cast::BoundKind::Pyramid;
                cfg.level = Some(2);
                cfg.camera = CameraSpec::LookAt {
                    eye: DVec3::new(-300.0, top + 400.0, -200.0),
                    target: DVec3::new(1200.0, top * 0.3, 900.0),
                    fov: 55.0,
                };
                let mut s = Session::new(&cfg, &pack, GpuAccess::Open).unwrap();
                let want = if distance == DistanceChoice::Tiles {
                    "tiles"
                } else {
                    "cpu"
                };
                assert_eq!(s.distance_name(method), want);
                let (mut source, mut sink, mut rec) =
                    (s.fixed_source(3), Capture::default(), Recorder::default());
                s.run(&mut source, &mut sink, &mut [&mut rec], mode)
                    .unwrap();
                assert!(
                    rec.hits > 0 && rec.hits < rec.rays,
                    "{} of {}",
                    rec.hits,
                    rec.rays
                );
                images.push((sink.rgba.clone(), rec.hits));
            }
            assert!(!images[0].0.is_empty());
            assert_eq!(images[0].1, images[1].1, "{method} {mode:?}: hits differ");
            assert!(
                images[0].0 == images[1].0,
                "{method} {mode:?}: the tiles source changed the image"
            );
        }
    }
}
