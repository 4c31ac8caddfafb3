//! `--distance auto` over sources (issue 30, item 2), through whole sessions: without a
//! device, and beside a CPU implementation of Vulkan (lavapipe, in CI), every frame's starts
//! come from the `tiles` source; on a real device the GPU module serves first and the `tiles`
//! source is measured beside it; `--distance vulkan` still takes a CPU device, and every
//! source gives the image the `cpu` source gives at the same level; each frame's statistics
//! name the source that served it.
#![allow(clippy::unwrap_used)]

use std::sync::Arc;

use glam::DVec3;
use hc_field::{Grid, HeightField, Pack, Quant};
use hc_pipeline::{Capture, Source};
use hc_session::{CameraSpec, DistanceChoice, GpuAccess, Recorder, RenderConfig, RunMode, Session};

fn pack(dir: &std::path::Path) -> std::path::PathBuf {
    let t = hc_gen::generate(hc_gen::Kind::Fbm, 257, 225, 11);
    let quant = Quant {
        scale: hc_gen::Z_SCALE as f32,
        offset: 0.0,
    };
    let field = HeightField::new(
        Grid::from_row_major_u16(257, 225, &t.decimetres, quant, 4),
        10.0,
    );
    let path = dir.join("auto.hcf");
    hc_prep::build_and_write(
        &field,
        None,
        &hc_prep::Bake::default(),
        "auto".into(),
        &path,
        false,
    )
    .unwrap();
    path
}

fn config(path: &std::path::Path, pack: &Pack) -> RenderConfig {
    let top = f64::from(pack.field().height_range().1);
    let mut cfg = RenderConfig::new(path);
    cfg.method = hc_cast::Method::Hybrid;
    cfg.size = (96, 64);
    cfg.camera = CameraSpec::LookAt {
        eye: DVec3::new(-300.0, top + 500.0, -200.0),
        target: DVec3::new(1500.0, top * 0.3, 1200.0),
        fov: 55.0,
    };
    // As the command line's defaults: `--level auto` over the best kind of volume.
    cfg.auto = true;
    cfg.best_bound = true;
    cfg.level = None;
    cfg
}

/// Runs `frames` frames; returns the recorder and the last image.
fn run(s: &mut Session<'_>, frames: u64, mode: RunMode) -> (Recorder, Vec<u8>) {
    let (mut source, mut sink, mut rec) = (
        s.fixed_source(frames),
        Capture::default(),
        Recorder::default(),
    );
    s.run(&mut source, &mut sink, &mut [&mut rec], mode)
        .unwrap();
    (rec, sink.rgba)
}

#[test]
fn without_a_device_auto_is_the_tiles_source() {
    let dir = tempfile::tempdir().unwrap();
    let path = pack(dir.path());
    let pack = Pack::open(&path).unwrap();
    let cfg = config(&path, &pack);
    let mut s = Session::new(&cfg, &pack, GpuAccess::Shared(None)).unwrap();
    assert_eq!(s.distance_name(cfg.method), "tiles");
    let (rec, _) = run(&mut s, 24, RunMode::Pipelined { workspaces: 3 });
    let counts = rec.source_counts();
    assert!(counts.get("tiles").copied().unwrap_or(0) > 0, "{counts:?}");
    assert!(
        counts.keys().all(|k| ["tiles", "none"].contains(k)),
        "{counts:?}"
    );
    let auto = s.auto().unwrap();
    assert_eq!(auto.sources(), vec![Some(Source::Tiles)]);
    // The tiles source's rasterization is counted where it runs: in the cast stage.
    let tiles_frames: Vec<f64> = rec
        .sources
        .iter()
        .zip(&rec.tile_starts)
        .filter(|(s, _)| **s == "tiles")
        .map(|(_, t)| *t)
        .collect();
    assert!(tiles_frames.iter().all(|&t| t > 0.0), "{tiles_frames:?}");
}

#[test]
fn beside_a_cpu_device_auto_is_the_tiles_source_and_vulkan_stays_selectable() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let cpu_device = gpu.kind() == hc_gpu::DeviceKind::Cpu;
    let gpu = Arc::new(gpu);
    let dir = tempfile::tempdir().unwrap();
    let path = pack(dir.path());
    let pack = Pack::open(&path).unwrap();
    let cfg = config(&path, &pack);
    for mode in [RunMode::Sequential, RunMode::Pipelined { workspaces: 3 }] {
        let mut s = Session::new(&cfg, &pack, GpuAccess::Shared(Some(gpu.clone()))).unwrap();
        let (rec, _) = run(&mut s, 16, mode);
        let counts = rec.source_counts();
        if cpu_device {
            // No GPU module is built beside a CPU device, and the session says why.
            assert!(!s.has_gpu());
            assert!(
                s.notices().iter().any(|n| n.contains("CPU implementation")),
                "{:?}",
                s.notices()
            );
            assert_eq!(s.auto().unwrap().sources(), vec![Some(Source::Tiles)]);
            assert!(
                counts.keys().all(|k| ["tiles", "none"].contains(k)),
                "{mode:?}: {counts:?}"
            );
        } else {
            // A real device: the GPU module first, the tiles source probed beside it.
            println!(
                "{} is a real device: auto measures both sources",
                gpu.name()
            );
            let auto = s.auto().unwrap();
            assert_eq!(
                auto.sources(),
                vec![Some(Source::Vulkan), Some(Source::Tiles)]
            );
            assert_eq!(rec.sources[0], "vulkan", "{mode:?}: {:?}", rec.sources);
            assert!(counts.get("tiles").copied().unwrap_or(0) >= 2, "{counts:?}");
        }
    }
    // Both sources, asked for at one level, give the `cpu` source's image there.
    let mut images = Vec::new();
    for distance in [
        DistanceChoice::Cpu,
        DistanceChoice::Tiles,
        DistanceChoice::Vulkan,
    ] {
        let mut c = cfg.clone();
        c.distance = distance;
        c.auto = false;
        c.best_bound = false;
        c.bound = hc_cast::BoundKind::Pyramid;
        c.level = Some(2);
        let mut s = Session::new(&c, &pack, GpuAccess::Shared(Some(gpu.clone()))).unwrap();
        let (rec, image) = run(&mut s, 2, RunMode::Pipelined { workspaces: 3 });
        assert_eq!(
            rec.sources,
            vec![s.distance_name(c.method); 2],
            "{distance:?}"
        );
        images.push((distance, image));
    }
    assert!(
        images[1].1 == images[0].1,
        "the tiles source changed the image"
    );
    // The GPU module's starts are another rasterization (f32, on the device): the same hits,
    // shading within one step in all but a few pixels.
    let (a, b) = (&images[0].1, &images[2].1);
    assert_eq!(a.len(), b.len());
    let off = a
        .chunks(4)
        .zip(b.chunks(4))
        .filter(|(p, q)| p.iter().zip(*q).any(|(x, y)| x.abs_diff(*y) > 1))
        .count();
    assert!(
        off * 200 <= a.len() / 4,
        "the GPU module's starts changed {off} pixels"
    );
    let msgs = gpu.validation_messages();
    assert!(msgs.is_empty(), "validation: {msgs:#?}");
}
