//! Pipelined output equals non-pipelined output pixel for pixel over a camera path, for any
//! ring size and thread count, and both equal the tile kernel run directly, frame by frame.
#![allow(clippy::unwrap_used)]

mod common;

use hc_cast::{DistanceBuffer, Frame, Method, RenderParams, Shading, with_field};
use hc_pipeline::{
    CpuDistanceStage, DistanceStage, PipelineConfig, Stages, TileCaster, run_pipelined,
    run_sequential,
};

use common::{Record, Terrain, path_source, terrain};

fn render(t: &Terrain, method: Method, threads: usize, ring: Option<usize>) -> Record {
    let (w, h) = (96, 64);
    let mut source = path_source(t, method, w, h, 8);
    let (h_min, _) = t.field.height_range();
    let mut distance = CpuDistanceStage::new(&t.pyramid, t.field.cell() as f32, h_min, 1.0);
    let mut params = RenderParams::exact();
    params.tile = 12;
    let mut caster = TileCaster::new(&t.field, &t.mipmap, params, threads).unwrap();
    let mut sink = Record::default();
    let stages = Stages {
        source: &mut source,
        distance: &mut distance,
        cast: &mut caster,
        sink: &mut sink,
        observers: &mut [],
    };
    let summary = match ring {
        Some(n) => run_pipelined(&PipelineConfig { workspaces: n }, stages),
        None => run_sequential(stages),
    }
    .unwrap();
    assert_eq!(summary.frames, 8);
    sink
}

#[test]
fn pipelined_equals_sequential_equals_the_kernel() {
    let t = terrain(hc_gen::Kind::Fbm, 97, 5);
    for method in [
        Method::Raster,
        Method::Hybrid,
        Method::Coherence,
        Method::Quadtree,
    ] {
        let seq = render(&t, method, 1, None);
        // The frames are what the tile kernel gives, directly, for each frame's view.
        let source = path_source(&t, method, 96, 64, 8);
        let (h_min, h_max) = t.field.height_range();
        let mut dist_stage = CpuDistanceStage::new(&t.pyramid, t.field.cell() as f32, h_min, 1.0);
        let any = hc_cast::AnyField::new(&t.field, &t.mipmap);
        for (k, (frame, view, rgba, t_hit)) in seq.frames.iter().enumerate() {
            assert_eq!(*frame, k as u64);
            let v = source.view(k as u32).unwrap();
            assert_eq!(*view, v, "frame {k}: the view travelled with its frame");
            let mut dist = DistanceBuffer::new(96, 64);
            dist_stage.fill(&v, &mut dist).unwrap();
            let (mut want, mut want_t) = (vec![0u8; 96 * 64 * 4], vec![0f32; 96 * 64]);
            with_field!(&any, f => {
                let frame = Frame {
                    field: f,
                    cam: &v.camera,
                    method,
                    surface: RenderParams::exact().recon(v.surface, v.camera.fov_y, 64, t.field.cell() as f32),
                    dist: Some(&dist),
                    shading: Shading::for_range(h_min, h_max),
                    rays: v.camera.rays(),
                    effects: v.effects,
                    drape: None,
                    shadow_mask: None,
                    kernel: hc_cast::Kernel::Auto,
                    objects: None,
                };
                for tile in hc_cast::tiles_for(method, 96, 64, 12) {
                    frame.render_tile(tile, &mut want, &mut want_t);
                }
            });
            assert!(
                rgba == &want,
                "{}: frame {k} differs from the kernel",
                method.name()
            );
            assert!(
                t_hit == &want_t,
                "{}: frame {k} hit distances differ",
                method.name()
            );
        }
        // The path's scene changes arrived: level 2 from frame 3 on, shadows at the end.
        assert_eq!(seq.frames[0].1.level, 1);
        assert_eq!(seq.frames[7].1.level, 2);
        assert!(seq.frames[7].1.effects.traced_shadows && !seq.frames[0].1.effects.traced_shadows);
        for (threads, ring) in [(1, 3), (2, 3), (3, 4), (2, 6)] {
            let pip = render(&t, method, threads, Some(ring));
            assert_eq!(pip.frames.len(), seq.frames.len());
            for (a, b) in seq.frames.iter().zip(&pip.frames) {
                assert_eq!(a.0, b.0);
                assert_eq!(a.1, b.1);
                assert!(
                    a.2 == b.2 && a.3 == b.3,
                    "{} threads {threads} ring {ring}: frame {} differs",
                    method.name(),
                    a.0
                );
            }
        }
    }
}

#[test]
fn threaded_distance_equals_one_thread() {
    let t = terrain(hc_gen::Kind::Cliffs, 150, 9);
    let (h_min, _) = t.field.height_range();
    let cell = t.field.cell() as f32;
    let mut one = CpuDistanceStage::new(&t.pyramid, cell, h_min, 1.0);
    let mut three = CpuDistanceStage::new(&t.pyramid, cell, h_min, 1.0)
        .with_threads(3)
        .unwrap();
    assert_eq!(three.threads(), 3);
    // Viewport sizes change between frames, odd heights included (a short last band).
    for (k, (w, h)) in [(96u32, 64u32), (96, 61), (33, 7), (96, 64)]
        .into_iter()
        .enumerate()
    {
        let source = path_source(&t, Method::Raster, w, h, 4);
        let v = source.view(k as u32).unwrap();
        let (mut a, mut b) = (DistanceBuffer::new(w, h), DistanceBuffer::new(w, h));
        one.fill(&v, &mut a).unwrap();
        three.fill(&v, &mut b).unwrap();
        assert!(a == b, "frame {k} ({w}x{h})");
        assert!(
            a.t.iter().any(|&x| x.is_finite()),
            "frame {k} sees the terrain"
        );
    }
}

/// The GPU module as the distance stage, on the calling (GPU/display) thread: pipelined equals
/// sequential. Skips outside CI without a Vulkan device, saying so; fails in CI.
#[test]
fn vulkan_stage_pipelined_equals_sequential() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let gpu = std::sync::Arc::new(gpu);
    let t = terrain(hc_gen::Kind::Fbm, 97, 5);
    let (h_min, _) = t.field.height_range();
    let mut runs = Vec::new();
    for ring in [None, Some(3), Some(4)] {
        let module = hc_gpu::VulkanDistance::new(
            gpu.clone(),
            &t.pyramid,
            t.field.cell(),
            h_min,
            hc_gpu::DepthMode::ReverseZ { near: 1e-2 },
            1.0,
        )
        .unwrap();
        let mut distance = hc_pipeline::VulkanStage { module };
        let mut source = path_source(&t, Method::Raster, 96, 64, 8);
        let mut caster = TileCaster::new(&t.field, &t.mipmap, RenderParams::exact(), 2).unwrap();
        let mut sink = Record::default();
        let stages = Stages {
            source: &mut source,
            distance: &mut distance,
            cast: &mut caster,
            sink: &mut sink,
            observers: &mut [],
        };
        match ring {
            Some(n) => run_pipelined(&PipelineConfig { workspaces: n }, stages),
            None => run_sequential(stages),
        }
        .unwrap();
        runs.push(sink.frames);
    }
    for r in &runs[1..] {
        assert_eq!(r.len(), 8);
        for (a, b) in runs[0].iter().zip(r) {
            assert!(
                a.0 == b.0 && a.2 == b.2 && a.3 == b.3,
                "frame {} differs",
                a.0
            );
        }
    }
    let msgs = gpu.validation_messages();
    assert!(msgs.is_empty(), "validation: {msgs:#?}");
}
