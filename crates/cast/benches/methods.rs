//! Every traversal method on one generated 4096^2 fBm terrain at 800x600, one thread, the
//! frame cast tile by tile as `heightcast render` does (shading included, distance buffer
//! precomputed: its cost is the distance stage's, measured separately as `cpu-distance-L*`; `raster-L*` is the
//! paper's method at the neighbouring bounding levels).
//!
//! `cargo bench -p hc-cast --bench methods` (`HC_BENCH_SIZE=N` for another terrain size).

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use hc_cast::{
    AnyField, BoundLevel, Camera, DistanceBuffer, Effects, Frame, Method, RenderParams, Shading,
    SurfaceKind, fill_cpu, frame_tiles, tiles_for, with_field,
};
use hc_field::{Grid, HeightField, Quant};

fn methods(c: &mut Criterion) {
    let size: u32 = std::env::var("HC_BENCH_SIZE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(4096);
    let t = hc_gen::generate(hc_gen::Kind::Fbm, size, size, 1);
    let quant = Quant {
        scale: hc_gen::Z_SCALE as f32,
        offset: 0.0,
    };
    let field = HeightField::new(
        Grid::from_row_major_vec(
            size,
            size,
            t.decimetres,
            quant,
            hc_field::DEFAULT_TILE_SHIFT,
        ),
        hc_gen::CELL_METRES,
    );
    let bar = indicatif::ProgressBar::hidden();
    let mipmap = hc_prep::build_cell_mipmap(&field, &bar);
    let pyramid = hc_prep::build_max_pyramid(&field, &bar);
    let (h_min, h_max) = field.height_range();
    // The default view of `heightcast render`: from beyond the south edge, the field filling
    // most of the frame.
    let (ex, ez) = field.extent_xz();
    let span = ex.max(ez);
    let centre = DVec3::new(ex / 2.0, f64::from(h_min + h_max) / 2.0, ez * 0.45);
    let eye = DVec3::new(
        ex * 0.5,
        f64::from(h_max) + 0.5 * span,
        ez / 2.0 + 0.8 * span,
    );
    let cam = Camera::look_at(eye, centre, 45.0, 800, 600).unwrap_or_else(|| unreachable!());
    let params = RenderParams::exact();
    let level = params.level_for(size, pyramid.len());
    let bound = BoundLevel::new(&pyramid, level, field.cell() as f32, h_min)
        .unwrap_or_else(|| unreachable!());
    let mut dist = DistanceBuffer::new(800, 600);
    fill_cpu(&mut dist, &cam, &bound);
    let any = AnyField::new(&field, &mipmap);
    let n = 800 * 600;
    let (mut rgba, mut t_hit) = (vec![0u8; 4 * n], vec![0f32; n]);
    let tile_list = frame_tiles(800, 600, params.tile, false);
    let mut group = c.benchmark_group(format!("methods/{size}"));
    group.sample_size(10);
    group.bench_function(format!("cpu-distance-L{level}"), |b| {
        b.iter(|| fill_cpu(&mut dist, &cam, &bound))
    });
    // The oracle's distance buffer: the exact hits, less the cpu source's margin.
    let mut exact = dist.clone();
    with_field!(&any, f => {
        let frame = Frame { field: f, cam: &cam, method: Method::Hybrid, surface: SurfaceKind::Bilinear.into(), dist: Some(&dist), shading: Shading::for_range(h_min, h_max), rays: cam.rays(), effects: Effects::BASIC, drape: None, shadow_mask: None, kernel: hc_cast::Kernel::Auto, objects: None };
        for tile in &tile_list {
            frame.render_tile(*tile, &mut rgba, &mut t_hit);
        }
    });
    for (d, &th) in exact.t.iter_mut().zip(&t_hit) {
        *d = if th < 0.0 {
            hc_cast::BYPASS
        } else {
            (th - hc_cast::distance::margin(th, field.cell() as f32)).max(0.0)
        };
    }
    for method in Method::ALL.into_iter().filter(|&m| m != Method::Reference) {
        let d = if method == Method::Oracle {
            &exact
        } else {
            &dist
        };
        let method_tiles = tiles_for(method, 800, 600, params.tile);
        with_field!(&any, f => {
            let frame = Frame { field: f, cam: &cam, method, surface: SurfaceKind::Bilinear.into(), dist: Some(d), shading: Shading::for_range(h_min, h_max), rays: cam.rays(), effects: Effects::BASIC, drape: None, shadow_mask: None, kernel: hc_cast::Kernel::Auto, objects: None };
            group.bench_function(method.name(), |b| {
                b.iter(|| {
                    for tile in &method_tiles {
                        frame.render_tile(*tile, &mut rgba, &mut t_hit);
                    }
                })
            });
        });
    }
    // The paper's method at neighbouring bounding levels: finer levels start rays closer to
    // their hits and cost the distance stage more (which the GPU module takes off the CPU).
    for l in [level.saturating_sub(1).max(1), level + 1] {
        let Some(b) = BoundLevel::new(&pyramid, l, field.cell() as f32, h_min) else {
            continue;
        };
        let mut dl = DistanceBuffer::new(800, 600);
        fill_cpu(&mut dl, &cam, &b);
        group.bench_function(format!("cpu-distance-L{l}"), |bch| {
            bch.iter(|| fill_cpu(&mut dl, &cam, &b))
        });
        with_field!(&any, f => {
            let frame = Frame { field: f, cam: &cam, method: Method::Raster, surface: SurfaceKind::Bilinear.into(), dist: Some(&dl), shading: Shading::for_range(h_min, h_max), rays: cam.rays(), effects: Effects::BASIC, drape: None, shadow_mask: None, kernel: hc_cast::Kernel::Auto, objects: None };
            group.bench_function(format!("raster-L{l}"), |bch| {
                bch.iter(|| {
                    for tile in &tile_list {
                        frame.render_tile(*tile, &mut rgba, &mut t_hit);
                    }
                })
            });
        });
    }
    group.finish();
}

criterion_group!(benches, methods);
criterion_main!(benches);
