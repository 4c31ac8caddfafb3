//! Sample layout: row-major against square tiles, on the access pattern of ray casting.
//!
//! A frame's worth of primary rays (a 320 x 240 fan from a camera low over one edge, looking
//! across the field, as in the paper's fly-overs) walks the field cell by cell with a 2D DDA
//! and reads the four corners of every cell until the ray drops below their maximum. The
//! same rays run over the same fBm terrain stored in each layout; only the layout differs.
//!
//! `cargo bench -p hc-field --bench layout` — the default tile shift in `src/layout.rs` is the
//! winner of this benchmark on the project's machines (figures in docs/field.md, "Sample layout").

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use hc_field::{Grid, GridView, Quant, Sample, TypedView};

struct Ray {
    o: [f32; 3],
    d: [f32; 3],
}

/// Camera at the middle of the row-0 edge, `height` above the terrain's top, fanning rays
/// 90 degrees wide and from 1 to 20 degrees below the horizon.
fn frame_rays(w: u32, h_top: f32) -> Vec<Ray> {
    let (iw, ih) = (320, 240);
    let mut rays = Vec::with_capacity(iw * ih);
    for py in 0..ih {
        for px in 0..iw {
            let yaw = (px as f32 / (iw - 1) as f32 - 0.5) * std::f32::consts::FRAC_PI_2;
            let pitch = -(1.0 + 19.0 * py as f32 / (ih - 1) as f32).to_radians();
            let d = [
                yaw.sin() * pitch.cos(),
                pitch.sin(),
                yaw.cos() * pitch.cos(),
            ];
            rays.push(Ray {
                o: [w as f32 * 0.5, h_top * 1.05, 0.5],
                d,
            });
        }
    }
    rays
}

/// Walks every ray cell by cell; returns the number of cells visited (so nothing is optimised
/// away). Heights are in the same units as the ray (cell = 1).
fn walk<S: Sample>(v: &TypedView<'_, S>, rays: &[Ray]) -> u64 {
    let (w, d) = (v.width() as i32 - 1, v.depth() as i32 - 1);
    let mut visited = 0u64;
    for ray in rays {
        let [ox, oy, oz] = ray.o;
        let [dx, dy, dz] = ray.d;
        let (mut c, mut r) = (ox as i32, oz as i32);
        let step_c = if dx >= 0.0 { 1 } else { -1 };
        let step_r = if dz >= 0.0 { 1 } else { -1 };
        let inv_x = if dx != 0.0 {
            1.0 / dx.abs()
        } else {
            f32::INFINITY
        };
        let inv_z = if dz != 0.0 {
            1.0 / dz.abs()
        } else {
            f32::INFINITY
        };
        let frac_x = if dx >= 0.0 {
            (c + 1) as f32 - ox
        } else {
            ox - c as f32
        };
        let frac_z = if dz >= 0.0 {
            (r + 1) as f32 - oz
        } else {
            oz - r as f32
        };
        let (mut t_x, mut t_z) = (frac_x * inv_x, frac_z * inv_z);
        let mut t = 0.0f32;
        while c >= 0 && r >= 0 && c < w && r < d {
            visited += 1;
            let h = v.cell_corners(c as u32, r as u32);
            let top = h[0].max(h[1]).max(h[2].max(h[3]));
            let t_exit = t_x.min(t_z);
            if oy + dy * t_exit <= top {
                break;
            }
            t = t_exit;
            if t_x < t_z {
                c += step_c;
                t_x += inv_x;
            } else {
                r += step_r;
                t_z += inv_z;
            }
        }
        std::hint::black_box(t);
    }
    visited
}

fn run(v: &GridView<'_>, rays: &[Ray]) -> u64 {
    match v {
        GridView::U16(v) => walk(v, rays),
        GridView::F32(v) => walk(v, rays),
    }
}

/// The fBm terrain of a size, its quantization and the frame of rays over it.
fn scene(size: u32) -> (hc_gen::Terrain, Quant, Vec<Ray>) {
    let t = hc_gen::generate(hc_gen::Kind::Fbm, size, size, 1);
    // Heights in cell units: 0.1 m units over 10 m cells.
    let quant = Quant {
        scale: 0.01,
        offset: 0.0,
    };
    let top = t.decimetres.iter().copied().max().unwrap_or(0);
    let rays = frame_rays(size, quant.decode(top));
    (t, quant, rays)
}

/// `LAYOUT_AB=1`: row-major and 16x16 tiles interleaved (A B A B ...) per size, medians and
/// their ratio printed — the comparison to trust on a noisy machine.
fn interleaved() {
    for size in [1024u32, 4096, 8192] {
        let (t, quant, rays) = scene(size);
        let grids =
            [0u32, 4].map(|s| Grid::from_row_major_u16(size, size, &t.decimetres, quant, s));
        let mut times = [Vec::new(), Vec::new()];
        for _ in 0..7 {
            for (g, ts) in grids.iter().zip(times.iter_mut()) {
                let start = std::time::Instant::now();
                std::hint::black_box(run(&g.view(), &rays));
                ts.push(start.elapsed().as_secs_f64() * 1e3);
            }
        }
        let med = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (a, b) = (med(&mut times[0]), med(&mut times[1]));
        println!(
            "layout A/B {size}^2 u16: row-major {a:.0} ms, tiles16 {b:.0} ms, row-major/tiled = {:.2}",
            a / b
        );
    }
}

fn layouts(c: &mut Criterion) {
    if std::env::var_os("LAYOUT_AB").is_some() {
        interleaved();
        return;
    }
    for size in [1024u32, 4096, 8192] {
        let (t, quant, rays) = scene(size);
        let mut group = c.benchmark_group(format!("layout/{size}"));
        group.sample_size(10);
        group.warm_up_time(std::time::Duration::from_millis(500));
        group.measurement_time(std::time::Duration::from_secs(3));
        for shift in [0u32, 2, 3, 4, 5] {
            let g16 = Grid::from_row_major_u16(size, size, &t.decimetres, quant, shift);
            let cells = run(&g16.view(), &rays);
            group.throughput(Throughput::Elements(cells));
            group.bench_function(
                BenchmarkId::new("u16", format!("tiles{}", 1 << shift)),
                |b| b.iter(|| run(&g16.view(), &rays)),
            );
            drop(g16);
            if size == 8192 {
                let h: Vec<f32> = t.decimetres.iter().map(|&q| quant.decode(q)).collect();
                let g32 = Grid::from_row_major_f32(size, size, &h, shift);
                drop(h);
                group.bench_function(
                    BenchmarkId::new("f32", format!("tiles{}", 1 << shift)),
                    |b| b.iter(|| run(&g32.view(), &rays)),
                );
            }
        }
        group.finish();
    }
}

criterion_group!(benches, layouts);
criterion_main!(benches);
