//! The packet kernels (AVX-512 and AVX2) against their scalar twin: on every pixel of random cameras, tiles,
//! terrains (16-bit in every tile layout, and f32), surfaces, bounding levels and plane
//! distances, each lane's hit is the scalar `raster` walk's on the same f32 ray, bit for bit,
//! and a tile's work counters are the scalar walk's sum. (That both agree with the f64
//! reference is `agree.rs`'s check, which covers the packets too.) Every packet kernel the CPU
//! runs is checked, and the tests print which; on a CPU with neither they say so and check
//! nothing, and in CI that is a failure. The gathers of fields past 2^29 samples (64-bit
//! offsets) are checked twice: every test here again in a child process that takes them for
//! every field (`HC_WIDE_GATHERS_FROM=0`), and on a 65536^2 field whose samples past 2^31 are
//! read (`packets_reach_samples_past_2_pow_31`).
#![allow(clippy::unwrap_used)]

mod common;

use common::{Terrain, from_heights, terrain};
use glam::DVec3;
use hc_cast::{
    AnyField, BoundLevel, Camera, DistanceBuffer, Effects, Frame, GridRay, Hit, Kernel, Method,
    NormalSource, RayStats, Recon, Shading, SurfaceKind, TileStats, fill_cpu, packet, quadtree,
    raster, with_field,
};
use proptest::prelude::*;

/// The packet kernels this CPU runs (none: the caller skips, which CI refuses).
fn kernels() -> Vec<Kernel> {
    let k = Kernel::packets_here();
    if k.is_empty() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI's machines run AVX2 at least: the packet kernels must be tested there"
        );
    }
    static SAID: std::sync::Once = std::sync::Once::new();
    SAID.call_once(|| {
        if k.is_empty() {
            println!("skipped: this CPU has neither AVX-512F nor AVX2 with F16C, so no packet kernel runs here");
        } else {
            println!(
                "packet kernels checked: {}; gathers wide from {} samples",
                common::kernels_covered(),
                packet::wide_gathers_from()
            );
        }
    });
    k
}

/// What the kernel emitted for a pixel: hit, whether it was cast, the ray's direction.
type Emitted = (Option<Hit>, bool, [f32; 3]);

/// Compares the packet kernel with the scalar walk on every pixel of `cam`, in tiles of
/// `tile_w x tile_h`, with the distance buffer `dist`.
#[allow(clippy::too_many_arguments)] // test helper: the kernel and every axis the property varies
fn check(
    kernel: Kernel,
    t: &Terrain,
    cam: &Camera,
    recon: Recon,
    dist: &DistanceBuffer,
    walk: packet::Walk,
    from: From,
    tile_w: u32,
    tile_h: u32,
) -> Result<u64, String> {
    let any = AnyField::new(&t.field, &t.mipmap);
    let rays = cam.rays().f32();
    with_field!(&any, f => {
        if !packet::supports(f) {
            return Err("field unsupported".into());
        }
        let mut hits = 0;
        for tile in hc_cast::frame_tiles(cam.width, cam.height, tile_w.max(1), false).into_iter().map(|mut tl| {
            tl.h = tl.h.min(tile_h);
            tl
        }) {
            let mut got: Vec<Option<Emitted>> = vec![None; (tile.w * tile.h) as usize];
            let mut st = RayStats::default();
            // The tile's own copy of its starts, row-major `tile.w` wide.
            let local: Vec<f32> = (tile.y0..tile.y0 + tile.h)
                .flat_map(|py| (tile.x0..tile.x0 + tile.w).map(move |px| (px, py)))
                .map(|(px, py)| dist.get(px, py))
                .collect();
            let starts = match from {
                From::Frame => packet::Starts::Frame(dist),
                From::Tile => packet::Starts::Tile(&local),
                From::Eye => packet::Starts::Eye,
            };
            packet::cast_tile(kernel, f, recon, &rays, starts, walk, tile, None, &mut st, &mut Default::default(), &mut |px, py, hit, g, cast, _| {
                let i = ((py - tile.y0) * tile.w + (px - tile.x0)) as usize;
                assert!(got[i].is_none(), "pixel ({px}, {py}) emitted twice");
                got[i] = Some((hit, cast, g.d));
            });
            let mut want_st = RayStats::default();
            for py in tile.y0..tile.y0 + tile.h {
                for px in tile.x0..tile.x0 + tile.w {
                    let g = GridRay::new(&rays.ray(px, py), f.cell);
                    let v = if from == From::Eye { 0.0 } else { dist.get(px, py) };
                    let cast = raster::start_of(v).is_some();
                    let want = match (walk, from) {
                        (_, From::Eye) => quadtree::cast_quadtree(f, recon, &g, 0.0, &mut want_st),
                        (packet::Walk::Cells, _) => raster::cast_raster(f, recon, &g, v, &mut want_st),
                        (packet::Walk::Mipmap, _) => raster::cast_hybrid(f, recon, &g, v, &mut want_st),
                    };
                    let i = ((py - tile.y0) * tile.w + (px - tile.x0)) as usize;
                    let Some((hit, was_cast, d)) = got[i] else {
                        return Err(format!("pixel ({px}, {py}) of {tile:?} never emitted"));
                    };
                    if (hit, was_cast) != (want, cast) || d != g.d {
                        return Err(format!(
                            "{}: pixel ({px}, {py}) of {cam:?}, {recon:?}, {walk:?}, t_start {v}: scalar {want:?} (cast {cast}), packet {hit:?} (cast {was_cast}); ray {:?} vs {d:?}",
                            kernel.name(), g.d
                        ));
                    }
                    hits += u64::from(hit.is_some());
                }
            }
            if st != want_st {
                return Err(format!("{}: tile {tile:?} of {cam:?}: work {st:?}, scalar {want_st:?}", kernel.name()));
            }
        }
        Ok(hits)
    })
}

/// Where the packets take their starts in [`check`]: the frame's buffer, a copy of the tile's
/// part of it, or the eye (`quadtree`, which the scalar walk casts from `t = 0`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum From {
    Frame,
    Tile,
    Eye,
}

/// The cpu distance source's buffer at `level`, with a few pixels forced to `INSIDE` and
/// `BYPASS` (a bypassed pixel that hits is the caller's loss, but the kernel must still skip
/// it exactly as the scalar walk does).
fn distances(t: &Terrain, cam: &Camera, level: usize, salt: u64) -> DistanceBuffer {
    let mut dist = DistanceBuffer::new(cam.width, cam.height);
    let (h_min, _) = t.field.grid().min_max();
    match BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min) {
        Some(b) => fill_cpu(&mut dist, cam, &b),
        None => dist.t.fill(0.0),
    }
    for (i, v) in dist.t.iter_mut().enumerate() {
        match (i as u64 ^ salt) % 29 {
            0 => *v = hc_cast::INSIDE,
            1 => *v = hc_cast::BYPASS,
            _ => {}
        }
    }
    dist
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(48), ..ProptestConfig::default() })]

    #[test]
    fn packets_equal_the_scalar_walk(
        kind in prop::sample::select(hc_gen::Kind::ALL.to_vec()),
        (w, d) in (2u32..90, 2u32..90),
        seed in 0u64..1000,
        shift in 0u32..5,
        float in any::<bool>(),
        level in 1usize..5,
        (triangles, hybrid, from) in (any::<bool>(), any::<bool>(), prop::sample::select(vec![From::Frame, From::Tile, From::Eye])),
        plane_beyond in prop::option::of(1.0f32..400.0),
        (tile_w, tile_h) in (1u32..40, 1u32..40),
        ((ex, ez, ey), (tx, tz), fov) in ((-0.5f64..1.5, -0.5f64..1.5, -0.2f64..3.0), (0.0f64..1.0, 0.0f64..1.0), 10.0f64..100.0),
    ) {
        let kernels = kernels();
        let t = stored(kind, w, d, seed, shift, float);
        let extent = f64::from(w.max(d) - 1) * hc_gen::CELL_METRES;
        let (_, top) = t.field.grid().min_max();
        let top = f64::from(top).max(1.0);
        let eye = DVec3::new(ex * extent, ey * top, ez * extent);
        let target = DVec3::new(tx * extent, 0.2 * top, tz * extent);
        let Some(cam) = Camera::look_at(eye, target, fov, 37, 23) else { return Ok(()) };
        let recon = Recon {
            kind: if triangles { SurfaceKind::Triangles } else { SurfaceKind::Bilinear },
            plane_beyond: plane_beyond.unwrap_or(f32::INFINITY),
        };
        let dist = distances(&t, &cam, level, seed);
        let walk = if hybrid || from == From::Eye { packet::Walk::Mipmap } else { packet::Walk::Cells };
        for k in kernels {
            let r = check(k, &t, &cam, recon, &dist, walk, from, tile_w, tile_h);
            prop_assert!(r.is_ok(), "{}", r.unwrap_err());
        }
    }
}

#[allow(clippy::too_many_arguments)] // test helper: every axis the property varies
/// Renders `cam` over `t` with `kernel` as the cast stage does (tiles of `tile`), returning
/// the image, the hit distances and the summed tile counters (time left out).
fn render(
    t: &Terrain,
    cam: &Camera,
    method: Method,
    fx: Effects,
    normals: NormalSource,
    dist: &DistanceBuffer,
    kernel: Kernel,
    tile: u32,
) -> (Vec<u8>, Vec<f32>, Vec<TileStats>) {
    // Baked normals: the map `prep --normals` writes, attached as the session attaches it.
    let map = (normals == NormalSource::Baked).then(|| hc_prep::bake_normals(&t.field));
    let mut any = AnyField::new(&t.field, &t.mipmap);
    if let Some(m) = &map {
        any = any.with_normals(m);
    }
    with_field!(&any, f => {
        let frame = Frame {
            field: f,
            cam,
            method,
            surface: SurfaceKind::Bilinear.into(),
            dist: Some(dist),
            shading: Shading { normals, ..Shading::for_range(f.h_min, f.h_max) },
            rays: cam.rays(),
            effects: fx,
            drape: None,
            shadow_mask: None,
            kernel,
            objects: None,
        };
        let n = (cam.width * cam.height) as usize;
        let (mut rgba, mut t_hit) = (vec![0u8; 4 * n], vec![0f32; n]);
        let stats = hc_cast::frame_tiles(cam.width, cam.height, tile, false)
            .into_iter()
            .map(|tl| TileStats { nanos: 0, ..frame.render_tile(tl, &mut rgba, &mut t_hit) })
            .collect();
        (rgba, t_hit, stats)
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(24), ..ProptestConfig::default() })]

    /// Whole frames through `Frame`: the packets (which shade flat albedo, any of the three
    /// normals (smooth, the cell's patch, baked), traced
    /// shadows, fog and the sky themselves) give the scalar kernel's image, distances and
    /// counters (shadow rays' walks included) exactly, for every set of effects without data,
    /// on 16-bit and f32 fields in every tile layout (shift 0 leaves one-sample mip levels).
    #[test]
    fn packet_frames_equal_scalar_frames(
        kind in prop::sample::select(hc_gen::Kind::ALL.to_vec()),
        (w, d) in (2u32..80, 2u32..80),
        seed in 0u64..1000,
        level in 1usize..4,
        method in prop::sample::select(vec![Method::Raster, Method::Oracle, Method::Hybrid, Method::Quadtree]),
        (normals, sky, fog, shadows, cell) in (any::<bool>(), any::<bool>(), any::<bool>(), any::<bool>(), 0u8..3),
        tile in 1u32..40,
        (shift, f32_samples) in (0u32..5, any::<bool>()),
        ((ex, ez, ey), (tx, tz), fov) in ((-0.5f64..1.5, -0.5f64..1.5, 0.0f64..3.0), (0.0f64..1.0, 0.0f64..1.0), 20.0f64..90.0),
    ) {
        let t = stored(kind, w, d, seed, shift, f32_samples);
        frames_agree(&t, (ex, ey, ez), (tx, tz), fov, (normals, sky, fog, shadows, cell), level, method, tile, seed)?;
    }

    /// The same on larger fields (more mipmap levels for the shadow rays' walk), shadows on.
    #[test]
    fn packet_shadows_equal_scalar_shadows_on_larger_fields(
        kind in prop::sample::select(hc_gen::Kind::ALL.to_vec()),
        (w, d) in (80u32..400, 80u32..400),
        seed in 0u64..1000,
        (shift, f32_samples, fog, cell) in (0u32..5, any::<bool>(), any::<bool>(), 0u8..3),
        method in prop::sample::select(vec![Method::Raster, Method::Hybrid, Method::Quadtree]),
        ((ex, ez, ey), (tx, tz), fov) in ((-0.5f64..1.5, -0.5f64..1.5, 0.0f64..3.0), (0.0f64..1.0, 0.0f64..1.0), 20.0f64..90.0),
    ) {
        let t = stored(kind, w, d, seed, shift, f32_samples);
        frames_agree(&t, (ex, ey, ez), (tx, tz), fov, (true, true, fog, true, cell), 2, method, 16, seed)?;
    }
}

/// A generated terrain stored with tile shift `shift`, as 16-bit or f32 samples.
fn stored(kind: hc_gen::Kind, w: u32, d: u32, seed: u64, shift: u32, f32_samples: bool) -> Terrain {
    if !f32_samples {
        return terrain(kind, w, d, seed, shift);
    }
    let g = hc_gen::generate(kind, w, d, seed);
    let h: Vec<f32> = g
        .decimetres
        .iter()
        .map(|&v| f32::from(v) * hc_gen::Z_SCALE as f32)
        .collect();
    common::from_field(hc_field::HeightField::new(
        hc_field::Grid::from_row_major_f32(w, d, &h, shift),
        hc_gen::CELL_METRES,
    ))
}

/// Renders one camera (eye and target in extent units, as the properties draw them) with
/// the scalar kernel and the packets and checks that image, distances and counters agree.
#[allow(clippy::too_many_arguments)] // test helper: every axis the properties vary
fn frames_agree(
    t: &Terrain,
    (ex, ey, ez): (f64, f64, f64),
    (tx, tz): (f64, f64),
    fov: f64,
    (normals, sky, fog, shadows, source): (bool, bool, bool, bool, u8),
    level: usize,
    method: Method,
    tile: u32,
    seed: u64,
) -> Result<(), TestCaseError> {
    let (w, d) = (t.field.width(), t.field.depth());
    let extent = f64::from(w.max(d) - 1) * hc_gen::CELL_METRES;
    let (lo, top) = t.field.grid().min_max();
    let top = f64::from(top).max(1.0);
    let eye = DVec3::new(ex * extent, f64::from(lo) + ey * top, ez * extent);
    let target = DVec3::new(tx * extent, 0.2 * top, tz * extent);
    let Some(cam) = Camera::look_at(eye, target, fov, 29, 19) else {
        return Ok(());
    };
    let mut fx = Effects::NONE;
    fx.normals = normals || shadows;
    fx.sky = sky;
    fx.fog = fog.then_some(300.0);
    fx.traced_shadows = shadows;
    // 0 smooth, 1 the cell's patch, 2 baked.
    let source = [
        NormalSource::Smooth,
        NormalSource::Cell,
        NormalSource::Baked,
    ][usize::from(source)];
    let dist = distances(t, &cam, level, seed);
    let want = render(t, &cam, method, fx, source, &dist, Kernel::Scalar, tile);
    for kernel in kernels() {
        let got = render(t, &cam, method, fx, source, &dist, kernel, tile);
        let k = kernel.name();
        prop_assert!(
            want.1 == got.1,
            "{k} {fx:?} {source:?}: hit distances differ"
        );
        if let Some(i) = (0..want.0.len()).find(|&i| want.0[i] != got.0[i]) {
            let p = i / 4;
            prop_assert!(
                false,
                "{k} {fx:?} {source:?}: pixel ({}, {}) channel {}: scalar {} packets {}",
                p as u32 % cam.width,
                p as u32 / cam.width,
                i % 4,
                want.0[i],
                got.0[i]
            );
        }
        prop_assert!(want.2 == got.2, "{k}: tile counters differ");
    }
    Ok(())
}

#[test]
fn straight_down_level_and_from_below() {
    let kernels = kernels();
    if kernels.is_empty() {
        return;
    }
    // Axis-aligned rays (zero direction components, exactly), a flat field seen level (the
    // grazing limit), and an eye under the terrain looking up.
    let flat = from_heights(40, 40, &[50.0; 1600], 10.0);
    let hills = terrain(hc_gen::Kind::Fbm, 64, 48, 7, 2);
    let cams = [
        Camera {
            eye: DVec3::new(200.0, 300.0, 200.0),
            yaw: 0.0,
            pitch: -std::f64::consts::FRAC_PI_2,
            fov_y: 0.6,
            width: 31,
            height: 21,
        },
        Camera {
            eye: DVec3::new(5.0, 50.01, 5.0),
            yaw: 0.0,
            pitch: 0.0,
            fov_y: 0.5,
            width: 31,
            height: 21,
        },
        Camera {
            eye: DVec3::new(5.0, 50.01, 5.0),
            yaw: std::f64::consts::FRAC_PI_2,
            pitch: 0.0,
            fov_y: 0.5,
            width: 31,
            height: 21,
        },
        Camera {
            eye: DVec3::new(300.0, -20.0, 200.0),
            yaw: 1.0,
            pitch: 0.8,
            fov_y: 1.2,
            width: 31,
            height: 21,
        },
    ];
    let mut hits = 0;
    for t in [&flat, &hills] {
        for cam in &cams {
            for kind in [SurfaceKind::Bilinear, SurfaceKind::Triangles] {
                let dist = distances(t, cam, 1, 3);
                for (walk, from) in [
                    (packet::Walk::Cells, From::Frame),
                    (packet::Walk::Mipmap, From::Frame),
                    (packet::Walk::Cells, From::Tile),
                    (packet::Walk::Mipmap, From::Eye),
                ] {
                    for &k in &kernels {
                        hits += check(k, t, cam, kind.into(), &dist, walk, from, 16, 16).unwrap();
                    }
                }
            }
        }
    }
    assert!(
        hits > 1000,
        "{hits} hits: the cameras should see the ground"
    );
}

/// Every test of this file again in a child process whose packet kernels gather every field
/// with 64-bit offsets (as fields past 2^29 samples are): the same bits as the scalar walk.
#[test]
fn wide_gathers_equal_the_scalar_walk() {
    if std::env::var_os("HC_WIDE_GATHERS_FROM").is_some() {
        return; // the child itself
    }
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--skip",
            "wide_gathers_equal",
            "--skip",
            "past_2_pow_31",
            "--nocapture",
        ])
        .env("HC_WIDE_GATHERS_FROM", "0")
        .env("PROPTEST_CASES", "64")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "with wide gathers:\n{text}");
    if !kernels().is_empty() {
        assert!(text.contains("gathers wide from 0 samples"), "{text}");
    }
    assert!(text.contains("test result: ok"), "{text}");
}

/// A 65536^2 field (2^32 samples, zero but for a few hills at its far corner, its pages
/// allocated lazily), cast from just above that corner: the packets read samples whose byte
/// offsets pass 2^31 (and 2^32 for the u16 words), and every lane is the scalar walk's.
#[test]
fn packets_reach_samples_past_2_pow_31() {
    let ks = kernels();
    if ks.is_empty() {
        return;
    }
    let side = 65536u32;
    let shift = 4;
    let layout = hc_field::TileLayout::new(side, side, shift);
    let n = layout.storage_len();
    assert_eq!(n, 1 << 32);
    let mut samples = vec![0u16; n];
    let quant = hc_field::Quant {
        scale: 0.1,
        offset: 0.0,
    };
    // Hills in the last 200 x 200 samples.
    for r in side - 200..side {
        for c in side - 200..side {
            let (x, z) = (f64::from(c % 50) - 25.0, f64::from(r % 50) - 25.0);
            let h = (4000.0 - 6.0 * (x * x + z * z)).max(0.0);
            samples[layout.index(c, r)] = h as u16;
        }
    }
    let grid = hc_field::Grid::from_tiled_vec::<u16>(side, side, samples, quant, shift);
    let field = hc_field::HeightField::new(grid, 1.0);
    let mipmap = hc_field::CellMipmap::default();
    let t = Terrain {
        field,
        mipmap,
        pyramid: hc_field::MaxPyramid::default(),
    };
    let far = f64::from(side - 1);
    let cam = Camera::look_at(
        DVec3::new(far - 5.0, 450.0, far - 5.0),
        DVec3::new(far - 120.0, 0.0, far - 120.0),
        60.0,
        48,
        32,
    )
    .unwrap();
    // Every ray cast cell by cell from the eye.
    let mut dist = DistanceBuffer::new(cam.width, cam.height);
    dist.t.fill(0.0);
    for k in ks {
        for recon in [SurfaceKind::Bilinear, SurfaceKind::Triangles].map(Recon::from) {
            let hits = check(
                k,
                &t,
                &cam,
                recon,
                &dist,
                packet::Walk::Cells,
                From::Frame,
                16,
                16,
            )
            .unwrap_or_else(|e| panic!("{k:?} {recon:?}: {e}"));
            assert!(hits > 100, "{k:?} {recon:?}: {hits} hits");
        }
    }
}
