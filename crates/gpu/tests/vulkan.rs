//! The GPU module on a real Vulkan device (lavapipe in CI), with the validation layer on:
//! every pixel's `t_start` is at or before the exact hit of the full-resolution surface, the
//! CPU twin of `distance.frag` reproduces the device's output from its depth and facing, and
//! the layer reports nothing. Outside CI a machine without Vulkan skips, saying why; in CI
//! that is a failure.
#![allow(clippy::unwrap_used)]

mod common;

use common::{Terrain, terrain};

use glam::DVec3;
use hc_cast::{
    AnyField, BYPASS, Bounding, Camera, DistanceBuffer, INSIDE, SurfaceKind, cast_reference,
    with_field,
};
use hc_gpu::{DepthMode, VulkanDistance, twin};

/// The distance buffer as characters (`I` INSIDE, `B` BYPASS, `#` the pixel in question), for
/// a failure's message.
fn map_of(dist: &DistanceBuffer, px: u32, py: u32) -> String {
    let mut out = String::new();
    for y in 0..dist.height {
        for x in 0..dist.width {
            let v = dist.get(x, y);
            out.push(match v {
                _ if (x, y) == (px, py) => '#',
                INSIDE => 'I',
                BYPASS => 'B',
                _ => '.',
            });
        }
        out.push('\n');
    }
    out
}

/// Hit distances equal within 2e-4 relative (hc-cast's agreement tolerance), or both misses.
fn close(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => (a - b).abs() <= 2e-4 * a.max(1.0),
        _ => false,
    }
}

/// `1e-6 (|eye| + t + 100 cell)`: the nudge of the tests over fields near the corner (the
/// world-scale test's grows with the distance alone, as hc-cast's agreement test's does).
fn eye_scale<S: hc_field::Sample>(
    f: &hc_cast::CastField<'_, S>,
    ray: &hc_cast::RayD,
    got: Option<f64>,
) -> f64 {
    1e-6 * (ray.o.length() + got.unwrap_or(0.0) + f64::from(f.cell) * 100.0)
}

/// Whether the reference gives `got` for the ray moved by `scale` along an axis: an f32
/// result at a decision boundary, as hc-cast's agreement test accepts (and counts).
fn moved_ray_agrees<S: hc_field::Sample>(
    f: &hc_cast::CastField<'_, S>,
    ray: &hc_cast::RayD,
    got: Option<f64>,
    scale: f64,
) -> bool {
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
        let moved = hc_cast::RayD {
            o: ray.o + a * scale,
            d: ray.d,
        };
        close(cast_reference(f, SurfaceKind::Bilinear, &moved), got)
    })
}

fn cameras(t: &Terrain, n: usize, seed: u64) -> Vec<Camera> {
    let (ex, _) = t.field.extent_xz();
    let (_, top) = t.field.height_range();
    let top = f64::from(top).max(1.0);
    let mut s = seed | 1;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut v = Vec::new();
    while v.len() < n {
        let eye = DVec3::new(
            (rnd() * 2.0 - 0.5) * ex,
            (rnd() * 3.0 - 0.2) * top,
            (rnd() * 2.0 - 0.5) * ex,
        );
        let target = DVec3::new(rnd() * ex, rnd() * top * 0.5, rnd() * ex);
        if let Some(c) = Camera::look_at(eye, target, 20.0 + rnd() * 70.0, 48, 32) {
            v.push(c);
        }
    }
    v
}

#[test]
fn t_start_never_passes_the_hit_and_the_twin_matches() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    println!(
        "device: {} ({}), driver {}, {} sub-pixel bits",
        gpu.name(),
        gpu.kind().name(),
        gpu.driver(),
        gpu.subpixel_bits()
    );
    let seed = std::env::var("HC_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(7, |d| d.as_nanos() as u64)
        });
    println!("seed {seed}");
    let gpu = std::sync::Arc::new(gpu);
    // The fresh seed, then the seeds that once found a missed pixel (kept so that the fix
    // stays tested whatever the clock draws).
    let (mut checked, mut inside_frames, mut ambiguous, mut single_late) = ((0, 0, 0), 0, 0, 0);
    for s in std::iter::once(seed).chain(REGRESSION_SEEDS) {
        let r = random_frames(&gpu, s);
        checked = (checked.0 + r.0.0, checked.1 + r.0.1, checked.2 + r.0.2);
        inside_frames += r.1;
        ambiguous += r.2;
        single_late += r.3;
    }
    // Facing is not inverted: from high above, looking down, no pixel starts INSIDE.
    let t = terrain(hc_gen::Kind::Fbm, 65, 3);
    let (_, h_max) = t.field.height_range();
    let mut m = common::module(&gpu, &t.pyramid, &t.field, 1e-3);
    let (ex, ez) = t.field.extent_xz();
    let cam = Camera::look_at(
        DVec3::new(ex / 2.0, f64::from(h_max) + ex, ez / 2.0),
        DVec3::new(ex / 2.0, 0.0, ez / 2.0 + 1.0),
        30.0,
        32,
        32,
    )
    .unwrap();
    let mut dist = DistanceBuffer::new(32, 32);
    m.fill(&cam, 2, &mut dist).unwrap();
    assert!(
        dist.t.iter().all(|&t| t > 0.0 && t.is_finite()),
        "looking down from above: {:?}",
        &dist.t[..8]
    );
    println!(
        "checked {} pixels ({} hits) over {} cameras x levels 1-4: 0 t_start violations; raster and hybrid from the device's starts equal the reference on every pixel but {ambiguous} f32-ambiguous results (the reference's for the ray moved by 1e-6, or the same as from the cpu source's starts); {inside_frames} frames with the eye inside a volume; single-pass variant: {single_late} hit pixels started past their hit",
        checked.0, checked.1, checked.2
    );
}

/// Seeds of `t_start_never_passes_the_hit_and_the_twin_matches` that once failed, run on
/// every run besides the fresh one. 1797495439069421730: Cliffs, level 3, a centre just outside
/// the silhouette of a skirt seen nearly edge-on, no neighbour seeing that face, so the
/// neighbours' planes put `t_start` 47 m past the hit (fixed: such a centre starts at 0).
const REGRESSION_SEEDS: [u64; 1] = [1797495439069421730];

/// `bound_distance.frag` (the single pass) against its twin on the same frame: the frontmost
/// fragment is the two-pass variant's, whose pass 1 captured its facing, depth and the
/// screen-space gradient of its view depth (the same varying's `dFdx`, `dFdy`); the view depth
/// itself is not captured, so it is taken back from the depth (reverse-Z: `near / depth`) and
/// the two agree within a relative 1e-4 rather than bit for bit. Uncovered pixels keep the
/// single pass's clear (`BYPASS`), back faces write `INSIDE`, clamped depths 0.
fn single_twin(
    surface: &[[f32; 4]],
    single: &DistanceBuffer,
    pc: &twin::DistancePush,
    cam: &Camera,
    seed: u64,
) {
    let near = pc.lens[2];
    for py in 0..cam.height {
        for px in 0..cam.width {
            let s = surface[(py * cam.width + px) as usize];
            let got = single.get(px, py);
            let want = if s[0] < 0.5 {
                BYPASS
            } else {
                let view_z = if s[3] > 0.0 {
                    near / s[3]
                } else {
                    f32::INFINITY
                };
                twin::bound_distance_frag(s[0] < 1.5, s[3], view_z, s[1], s[2], px, py, pc)
            };
            let close = got.to_bits() == want.to_bits()
                || (got - want).abs() <= 1e-4 * want.abs().max(got.abs()) + 1e-6;
            assert!(
                close,
                "seed {seed} single-pass twin: pixel ({px}, {py}) device {got}, twin {want} (surface {s:?})"
            );
        }
    }
}

/// Random cameras over the four terrain kinds at levels 1-4 for one seed: every check of
/// [`t_start_never_passes_the_hit_and_the_twin_matches`]; returns (pixels, hits, cameras),
/// frames with the eye inside, f32-ambiguous results and single-pass pixels past their hit.
fn random_frames(gpu: &std::sync::Arc<hc_gpu::Gpu>, seed: u64) -> ((u64, u64, u64), u64, u64, u64) {
    let mut checked = (0u64, 0u64, 0u64); // pixels, hits, cameras
    let mut inside_frames = 0u64;
    let mut ambiguous = 0u64;
    let mut single_late = 0u64;
    for (k, kind) in [
        hc_gen::Kind::Fbm,
        hc_gen::Kind::Cliffs,
        hc_gen::Kind::Spikes,
        hc_gen::Kind::Terraces,
    ]
    .into_iter()
    .enumerate()
    {
        let t = terrain(kind, 65 + 16 * k as u32, seed.wrapping_add(k as u64));
        let (h_min, _) = t.field.height_range();
        // One device for all terrains, a module for each.
        let mut m = common::module(gpu, &t.pyramid, &t.field, 1e-3);
        m.set_capture(true);
        let any = AnyField::new(&t.field, &t.mipmap);
        for cam in cameras(&t, 6, seed.wrapping_mul(31).wrapping_add(k as u64)) {
            for level in 1..=t.pyramid.len().min(4) {
                // The single-pass variant on the same frame, for comparison: its pixels past
                // their hit are counted, not asserted (it has no silhouette guard).
                let mut single = DistanceBuffer::new(cam.width, cam.height);
                m.set_variant(hc_gpu::Variant::SinglePass);
                m.fill(&cam, level, &mut single).unwrap();
                let (single_push, single_drawn) = (m.last_push, m.last.triangles > 0);
                m.set_variant(hc_gpu::Variant::TwoPass);
                // Pass 2 on the host (lavapipe's default): the twin's arithmetic bit for bit,
                // from the surface image the device wrote.
                m.set_pass2(hc_gpu::Pass2::Host);
                let mut host = DistanceBuffer::new(cam.width, cam.height);
                m.fill(&cam, level, &mut host).unwrap();
                if m.last.triangles > 0 {
                    let facing = &m.captured.1;
                    for py in 0..cam.height {
                        for px in 0..cam.width {
                            let want = twin::distance_frag(facing, cam.width, px, py, &m.last_push);
                            let got = host.get(px, py);
                            assert_eq!(
                                got.to_bits(),
                                want.to_bits(),
                                "seed {seed} host pass 2: pixel ({px}, {py}) {got}, twin {want}"
                            );
                        }
                    }
                    if single_drawn {
                        single_twin(facing, &single, &single_push, &cam, seed);
                    }
                }
                // Without capturing, pass 2 on the host reads the surface image in place where
                // it is linear in host-visible memory (lavapipe): the same distances.
                m.set_capture(false);
                let mut mapped = DistanceBuffer::new(cam.width, cam.height);
                m.fill(&cam, level, &mut mapped).unwrap();
                if m.last.triangles > 0 && gpu.kind() == hc_gpu::DeviceKind::Cpu {
                    assert!(
                        m.last.surface_mapped,
                        "lavapipe's surface image is read in place"
                    );
                }
                assert!(
                    mapped
                        .t
                        .iter()
                        .zip(&host.t)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "pass 2 on the host: the mapped surface image gives other distances than the copied one"
                );
                m.set_capture(true);
                // Pass 2 on the device: the shader itself.
                m.set_pass2(hc_gpu::Pass2::Device);
                let mut dist = DistanceBuffer::new(cam.width, cam.height);
                m.fill(&cam, level, &mut dist).unwrap();
                // The twin, from the device's own depth and facing (unless the eye was inside
                // the volume: then the module answers INSIDE without the device).
                let (depth, facing) = &m.captured;
                let on_device = m.last.triangles > 0;
                inside_frames += u64::from(!on_device);
                for py in (0..cam.height).filter(|_| on_device) {
                    for px in 0..cam.width {
                        let i = (py * cam.width + px) as usize;
                        // Pass 1's copy of the depth is the depth buffer's, bit for bit.
                        if facing[i][0] > 0.5 {
                            assert_eq!(
                                facing[i][3].to_bits(),
                                depth[i].to_bits(),
                                "seed {seed} pixel ({px}, {py}): surface depth {} against the depth buffer's {}",
                                facing[i][3],
                                depth[i]
                            );
                        }
                        let want = twin::distance_frag(facing, cam.width, px, py, &m.last_push);
                        let got = dist.t[i];
                        let same =
                            want == got || (want - got).abs() <= 4.0 * f32::EPSILON * want.abs();
                        assert!(
                            same,
                            "seed {seed} twin: pixel ({px}, {py}) device {got}, twin {want} (depth {}, surface {:?})",
                            depth[i], facing[i]
                        );
                    }
                }
                // The cpu source's buffer: raster from either start must find the same hit.
                let mut cpu_dist = DistanceBuffer::new(cam.width, cam.height);
                if let Some(b) =
                    hc_cast::BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min)
                {
                    hc_cast::fill_cpu(&mut cpu_dist, &cam, &b);
                }
                with_field!(&any, f => {
                    for py in 0..cam.height {
                        for px in 0..cam.width {
                            let ts = dist.get(px, py);
                            let hit = cast_reference(f, SurfaceKind::Bilinear, &cam.ray_f64(px, py));
                            // End to end: raster and hybrid from the device's start agree with
                            // the reference; where they do not, the difference must be the f32
                            // ambiguity `hc-cast`'s agreement test accepts, i.e. the same result
                            // as from the cpu source's start.
                            let g = hc_cast::GridRay::new(&cam.ray(px, py), f.cell);
                            let mut st = hc_cast::RayStats::default();
                            for (name, got, twin) in [
                                ("raster", hc_cast::raster::cast_raster(f, SurfaceKind::Bilinear, &g, ts, &mut st),
                                 hc_cast::raster::cast_raster(f, SurfaceKind::Bilinear, &g, cpu_dist.get(px, py), &mut st)),
                                ("hybrid", hc_cast::raster::cast_hybrid(f, SurfaceKind::Bilinear, &g, ts, &mut st),
                                 hc_cast::raster::cast_hybrid(f, SurfaceKind::Bilinear, &g, cpu_dist.get(px, py), &mut st)),
                            ] {
                                let got = got.map(|h| f64::from(h.t));
                                let twin = twin.map(|h| f64::from(h.t));
                                if !close(hit, got) {
                                    // f32 at a decision boundary: the reference gives the same
                                    // answer for the ray moved by 1e-6 relative (hc-cast's
                                    // agreement test accepts exactly this, and counts it).
                                    let ray = cam.ray_f64(px, py);
                                    let moved = moved_ray_agrees(f, &ray, got, eye_scale(f, &ray, got));
                                    assert!(moved || close(twin, got), "seed {seed} {kind:?} level {level} pixel ({px}, {py}) of {cam:?}: {name} from the device {got:?}, from the cpu source {twin:?}, reference {hit:?}");
                                    ambiguous += 1;
                                }
                            }
                            checked.0 += 1;
                            if let Some(th) = hit {
                                checked.1 += 1;
                                let h2 = host.get(px, py);
                                assert!(h2 == INSIDE || (h2 != BYPASS && f64::from(h2) <= th),
                                    "seed {seed} {kind:?} level {level} pixel ({px}, {py}) of {cam:?}: host pass 2's t_start {h2} past the hit {th}");
                                let s1 = single.get(px, py);
                                single_late += u64::from(s1 == BYPASS || (s1 != INSIDE && f64::from(s1) > th));
                                if ts == BYPASS {
                                    let b = hc_cast::BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min).unwrap();
                                    let r = cam.ray(px, py);
                                    let near: Vec<f32> = [(px.wrapping_sub(1), py), (px + 1, py), (px, py.wrapping_sub(1)), (px, py + 1)]
                                        .iter().filter(|p| p.0 < cam.width && p.1 < cam.height).map(|p| dist.get(p.0, p.1)).collect();
                                    panic!("seed {seed} {kind:?} level {level} pixel ({px}, {py}) of {cam:?}: bypassed, hit at {th}; cpu entry {:?}, neighbours {near:?}", b.entry(r.o, r.d));
                                }
                                assert!(ts == INSIDE || f64::from(ts) <= th,
                                    "seed {seed} {kind:?} level {level} pixel ({px}, {py}) of {cam:?}: t_start {ts} past the hit {th}; depth {} surface {:?}; cpu entry {:?}\n{}", m.captured.0[(py * cam.width + px) as usize], m.captured.1[(py * cam.width + px) as usize],
                                    hc_cast::BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min).unwrap().entry_dda(cam.ray(px, py).o, cam.ray(px, py).d),
                                    map_of(&dist, px, py));
                            }
                        }
                    }
                });
            }
            checked.2 += 1;
        }
        let msgs = m.gpu().validation_messages();
        assert!(msgs.is_empty(), "validation: {msgs:#?}");
    }
    (checked, inside_frames, ambiguous, single_late)
}

/// `bound.vert` and `bound.frag` against their twins on the device: where the `cpu` source's
/// exact entry point is away from silhouettes, projecting it with `twin::bound_vert` gives the
/// depth the device stored, the surface is front-facing, and the stored gradient matches the
/// depth differences to the neighbours; `fullscreen.vert`'s twin covers the viewport.
#[test]
fn pass_one_shaders_match_their_twins() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let gpu = std::sync::Arc::new(gpu);
    let t = terrain(hc_gen::Kind::Fbm, 97, 21);
    let (h_min, h_max) = t.field.height_range();
    let (ex, ez) = t.field.extent_xz();
    let level = 2;
    let mut m = common::module(&gpu, &t.pyramid, &t.field, 0.05);
    m.set_capture(true);
    let b = hc_cast::BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min).unwrap();
    let cam = Camera::look_at(
        DVec3::new(ex * 0.5, f64::from(h_max) + 0.4 * ex, ez * 1.2),
        DVec3::new(ex * 0.5, 0.0, ez * 0.4),
        45.0,
        64,
        48,
    )
    .unwrap();
    let mut dist = DistanceBuffer::new(64, 48);
    m.fill(&cam, level, &mut dist).unwrap();
    let (depth, surface) = &m.captured;
    let (clip, origin) = m.last_clip;
    let entry = |px: u32, py: u32| {
        let r = cam.ray_f64(px, py);
        let rf = cam.ray(px, py);
        b.entry_dda(rf.o, rf.d).map(|t| r.o + r.d * f64::from(t))
    };
    let (mut compared, mut grads) = (0, 0);
    for py in 1..47 {
        for px in 1..63 {
            let Some(p) = entry(px, py) else { continue };
            // Away from silhouettes: all 3x3 neighbours hit, at similar depths.
            let zs: Vec<f64> = (0..9)
                .filter_map(|k| entry(px + k % 3 - 1, py + k / 3 - 1))
                .map(|q| (q - cam.eye).dot(cam.basis().0))
                .collect();
            let z = (p - cam.eye).dot(cam.basis().0);
            if zs.len() < 9 || zs.iter().any(|&w| (w - z).abs() > 0.02 * z) {
                continue;
            }
            let (c, w) = twin::bound_vert((p - origin).as_vec3(), &clip);
            let want = c.z / c.w;
            let i = (py * 64 + px) as usize;
            assert!(
                ((depth[i] - want) / want).abs() < 2e-3,
                "pixel ({px}, {py}): device depth {}, twin {want} (view z {w})",
                depth[i]
            );
            assert_eq!(
                surface[i][0],
                twin::bound_frag(true, 0.0, 0.0, 0.5)[0],
                "pixel ({px}, {py}) faces away"
            );
            // The gradient of view z across one pixel, against the neighbours' depths.
            let z_of = |d: f32| 0.05 / f64::from(d);
            let (gx, gy) = (f64::from(surface[i][1]), f64::from(surface[i][2]));
            let fx = (z_of(depth[i + 1]) - z_of(depth[i - 1])) * 0.5;
            let fy = (z_of(depth[i + 64]) - z_of(depth[i - 64])) * 0.5;
            // Against the size of the whole gradient (one component can be near zero); loose,
            // since the device's is one triangle's and the neighbours may lie on others.
            let size = fx.hypot(fy).max(1e-6);
            if (gx - fx).hypot(gy - fy) < 0.3 * size {
                grads += 1;
            }
            compared += 1;
        }
    }
    assert!(
        compared > 200,
        "only {compared} pixels away from silhouettes"
    );
    // Gradients are per triangle; across a crease the central difference differs.
    assert!(
        grads * 10 > compared * 8,
        "gradients matched at {grads} of {compared} pixels"
    );
    for i in 0..3 {
        let v = twin::fullscreen_vert(i);
        assert!(v.x >= -1.0 && v.y >= -1.0 && v.w == 1.0);
    }
    let (a, b2, c) = (
        twin::fullscreen_vert(0),
        twin::fullscreen_vert(1),
        twin::fullscreen_vert(2),
    );
    // The triangle (-1,-1), (3,-1), (-1,3) covers [-1,1]^2: every pixel of pass 2 ran (no
    // pixel of the device's distance image is left at its undefined initial contents).
    assert_eq!(
        (a.x, a.y, b2.x, b2.y, c.x, c.y),
        (-1.0, -1.0, 3.0, -1.0, -1.0, 3.0)
    );
    assert!(
        dist.t
            .iter()
            .all(|&v| v == INSIDE || v == BYPASS || v >= 0.0)
    );
    println!("pass 1 twins: {compared} pixels compared, gradients matched at {grads}");
    assert!(gpu.validation_messages().is_empty());
}

/// The eye closer to the bounding surface than the near plane (depth clamping, starts at 0),
/// and eyes outside the footprint below the top looking at the skirts: no pixel loses its hit.
#[test]
fn near_plane_and_skirts_lose_nothing() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let gpu = std::sync::Arc::new(gpu);
    let t = terrain(hc_gen::Kind::Cliffs, 81, 5);
    let (h_min, h_max) = t.field.height_range();
    let (ex, ez) = t.field.extent_xz();
    let level = 2;
    let near = 0.5;
    let mut m = common::module(&gpu, &t.pyramid, &t.field, near);
    let b = hc_cast::BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min).unwrap();
    let any = AnyField::new(&t.field, &t.mipmap);
    let mut cams = Vec::new();
    // Just above the bounding surface, nearer to it than the near plane.
    for (fx, fz) in [(0.3, 0.4), (0.55, 0.5), (0.8, 0.7)] {
        let top = f64::from(h_max) + 100.0;
        let (x, z) = (ex * fx, ez * fz);
        let s = b.entry(DVec3::new(x, top, z), glam::Vec3::NEG_Y).unwrap();
        let y = top - f64::from(s) + 0.3 * near;
        for target in [
            DVec3::new(x + 50.0, y - 20.0, z + 10.0),
            DVec3::new(x - 30.0, y, z - 40.0),
            DVec3::new(x, y - 100.0, z + 1.0),
        ] {
            cams.push(Camera::look_at(DVec3::new(x, y, z), target, 70.0, 48, 32).unwrap());
        }
    }
    // Outside the footprint, below the top: rays through the skirts.
    for (e, tg) in [
        (
            DVec3::new(-0.3 * ex, f64::from(h_min) + 5.0, 0.5 * ez),
            DVec3::new(ex, f64::from(h_min), 0.5 * ez),
        ),
        (
            DVec3::new(0.5 * ex, f64::from(h_min + h_max) * 0.5, 1.4 * ez),
            DVec3::new(0.5 * ex, f64::from(h_min), 0.0),
        ),
    ] {
        cams.push(Camera::look_at(e, tg, 60.0, 48, 32).unwrap());
    }
    let (mut pixels, mut hits, mut zero) = (0u64, 0u64, 0u64);
    for cam in &cams {
        let mut dist = DistanceBuffer::new(cam.width, cam.height);
        m.fill(cam, level, &mut dist).unwrap();
        with_field!(&any, f => {
            for py in 0..cam.height {
                for px in 0..cam.width {
                    let ts = dist.get(px, py);
                    pixels += 1;
                    zero += u64::from(ts == 0.0);
                    if let Some(th) = cast_reference(f, SurfaceKind::Bilinear, &cam.ray_f64(px, py)) {
                        hits += 1;
                        assert!(ts != BYPASS && (ts == INSIDE || f64::from(ts) <= th),
                            "pixel ({px}, {py}) of {cam:?}: t_start {ts}, hit {th}");
                    }
                }
            }
        });
    }
    println!("near plane and skirts: {pixels} pixels, {hits} hits, {zero} started at 0, 0 lost");
    assert!(
        zero > 0,
        "no pixel had geometry nearer than the near plane: the test missed its case"
    );
    assert!(gpu.validation_messages().is_empty());
}

/// World-scale coordinates (issue 16, item 3): strips whose far end lies 1.05e7 m from the
/// corner (2^20 cells of 10 m, along x and along z), cameras near that end. Every pixel's
/// device `t_start` (pass 2 on the host and on the device) is at or before the reference hit,
/// and `raster` from it agrees with the reference as the agreement test demands.
#[test]
fn world_scale_starts_never_pass_the_hit() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let gpu = std::sync::Arc::new(gpu);
    let (mut pixels, mut hits, mut ambiguous) = (0u64, 0u64, 0u64);
    for (along_x, kind) in [(true, hc_gen::Kind::Spikes), (false, hc_gen::Kind::Cliffs)] {
        const CELLS: u32 = 1 << 20;
        const ACROSS: u32 = 17;
        let t = if along_x {
            hc_gen::generate(kind, 4096, ACROSS, 3).tiled(CELLS + 1, ACROSS)
        } else {
            hc_gen::generate(kind, ACROSS, 4096, 3).tiled(ACROSS, CELLS + 1)
        };
        let t = common::from_decimetres(&t);
        let (h_min, h_max) = t.field.height_range();
        let cell = t.field.cell();
        let end = f64::from(CELLS) * cell;
        let across = f64::from(ACROSS - 1) * cell;
        let at = |l: f64, a: f64, y: f64| {
            if along_x {
                DVec3::new(l, y, a)
            } else {
                DVec3::new(a, y, l)
            }
        };
        let mut m = VulkanDistance::new(
            gpu.clone(),
            &t.pyramid,
            cell,
            h_min,
            DepthMode::ReverseZ { near: 1e-3 },
            1.0,
        )
        .unwrap();
        let any = AnyField::new(&t.field, &t.mipmap);
        let top = f64::from(h_max);
        let cams = [
            (
                at(end - 300.0, 0.5 * across, 0.6 * top),
                at(end - 100.0, 0.5 * across, 0.0),
                40.0,
            ),
            (
                at(end + 200.0, 0.3 * across, 0.3 * top),
                at(end - 400.0, 0.6 * across, 0.1 * top),
                30.0,
            ),
            (
                at(end - 2000.0, -0.5 * across, 1.5 * top),
                at(end - 1500.0, across, 0.0),
                60.0,
            ),
            (
                at(end - 50.0, 0.8 * across, 0.2 * top),
                at(end - 3000.0, 0.2 * across, 0.2 * top),
                20.0,
            ),
        ];
        for (eye, target, fov) in cams {
            let cam = Camera::look_at(eye, target, fov, 48, 32).unwrap();
            for level in 2..=4 {
                for pass2 in [hc_gpu::Pass2::Host, hc_gpu::Pass2::Device] {
                    m.set_pass2(pass2);
                    let mut dist = DistanceBuffer::new(cam.width, cam.height);
                    m.fill(&cam, level, &mut dist).unwrap();
                    with_field!(&any, f => {
                        for py in 0..cam.height {
                            for px in 0..cam.width {
                                let ts = dist.get(px, py);
                                let ray = cam.ray_f64(px, py);
                                let hit = cast_reference(f, SurfaceKind::Bilinear, &ray);
                                pixels += 1;
                                if let Some(th) = hit {
                                    hits += 1;
                                    assert!(ts != BYPASS && (ts == INSIDE || f64::from(ts) <= th),
                                        "{kind:?} level {level} {pass2:?} pixel ({px}, {py}) of {cam:?}: t_start {ts} past the hit {th}");
                                }
                                let g = hc_cast::GridRay::new(&cam.ray(px, py), f.cell);
                                let got = hc_cast::raster::cast_raster(f, SurfaceKind::Bilinear, &g, ts, &mut hc_cast::RayStats::default()).map(|h| f64::from(h.t));
                                if !close(hit, got) {
                                    // The agreement test's f32 ambiguity: its nudge scales with
                                    // the distance, not with the eye's 1e7 m from the corner.
                                    let far = hit.unwrap_or(0.0).max(got.unwrap_or(0.0));
                                    let scale = 1e-6 * (2.0 * far + cell * 100.0);
                                    assert!(moved_ray_agrees(f, &ray, got, scale), "{kind:?} level {level} {pass2:?} pixel ({px}, {py}) of {cam:?}: raster {got:?}, reference {hit:?}");
                                    ambiguous += 1;
                                }
                            }
                        }
                    });
                }
            }
        }
    }
    println!(
        "world scale: {pixels} pixels, {hits} hits, 0 t_start past the hit, {ambiguous} f32-ambiguous raster results"
    );
    assert!(
        hits * 4 >= pixels,
        "only {hits} of {pixels} pixels hit: the views missed the strips"
    );
    assert!(gpu.validation_messages().is_empty());
}

/// Meshes uploaded through a staging buffer and a copy (the path of a discrete GPU whose
/// device-local memory is not host-visible; forced here, since lavapipe's is) give the same
/// distance buffers, bit for bit, as meshes written through a mapping.
#[test]
fn staged_mesh_uploads_give_the_same_distances() {
    let (Some(direct), Some(staged)) = (
        hc_gpu::gpu_for_tests(),
        hc_gpu::gpu_for_tests_with(|o| o.staging_uploads = true),
    ) else {
        return;
    };
    let (direct, staged) = (std::sync::Arc::new(direct), std::sync::Arc::new(staged));
    let t = terrain(hc_gen::Kind::Fbm, 97, 5);
    let (h_min, _) = t.field.height_range();
    let near = DepthMode::ReverseZ {
        near: 1e-3 * t.field.cell(),
    };
    let new = |gpu: &std::sync::Arc<hc_gpu::Gpu>| {
        VulkanDistance::new(gpu.clone(), &t.pyramid, t.field.cell(), h_min, near, 1.0).unwrap()
    };
    let (mut a, mut b) = (new(&direct), new(&staged));
    let mut compared = 0usize;
    for (i, cam) in cameras(&t, 6, 99).iter().enumerate() {
        let level = 1 + i % t.pyramid.len().min(3);
        let (mut da, mut db) = (
            DistanceBuffer::new(cam.width, cam.height),
            DistanceBuffer::new(cam.width, cam.height),
        );
        a.fill(cam, level, &mut da).unwrap();
        b.fill(cam, level, &mut db).unwrap();
        let same =
            da.t.iter()
                .zip(&db.t)
                .filter(|(x, y)| x.to_bits() == y.to_bits())
                .count();
        assert_eq!(same, da.t.len(), "camera {i}, level {level}");
        compared += same;
    }
    assert_eq!(direct.staged_uploads(), 0);
    assert!(staged.staged_uploads() >= 2, "meshes went through staging");
    assert!(direct.validation_messages().is_empty() && staged.validation_messages().is_empty());
    println!(
        "{compared} pixels equal; {} uploads staged",
        staged.staged_uploads()
    );
}

/// Paper Eq. 1 with a far plane nearer than the terrain: depth clamping puts every surface at
/// depth 1, the clear value; pass 1 compares LESS_OR_EQUAL and marks coverage, so those
/// pixels still get a start (at or before the hit) instead of being taken for sky.
#[test]
fn eq1_surfaces_beyond_the_far_plane_are_not_lost() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let gpu = std::sync::Arc::new(gpu);
    let t = terrain(hc_gen::Kind::Fbm, 65, 3);
    let (h_min, h_max) = t.field.height_range();
    let (ex, ez) = t.field.extent_xz();
    let cam = Camera::look_at(
        DVec3::new(0.5 * ex, f64::from(h_max) + ex, 2.5 * ez),
        DVec3::new(0.5 * ex, 0.0, 0.5 * ez),
        40.0,
        64,
        48,
    )
    .unwrap();
    let far = 0.5 * ex; // the nearest surface is well over one extent away
    let any = AnyField::new(&t.field, &t.mipmap);
    for (variant, pass2) in [
        (hc_gpu::Variant::TwoPass, hc_gpu::Pass2::Device),
        (hc_gpu::Variant::TwoPass, hc_gpu::Pass2::Host),
        (hc_gpu::Variant::SinglePass, hc_gpu::Pass2::Auto),
    ] {
        let mut m = VulkanDistance::new(
            gpu.clone(),
            &t.pyramid,
            t.field.cell(),
            h_min,
            DepthMode::Eq1 {
                near: far / 1e3,
                far,
            },
            1.0,
        )
        .unwrap();
        m.set_variant(variant);
        m.set_pass2(pass2);
        let mut dist = DistanceBuffer::new(cam.width, cam.height);
        m.fill(&cam, 2, &mut dist).unwrap();
        let (mut hits, mut started) = (0, 0);
        with_field!(&any, f => {
            for py in 0..cam.height {
                for px in 0..cam.width {
                    let ts = dist.get(px, py);
                    if let Some(th) = cast_reference(f, SurfaceKind::Bilinear, &cam.ray_f64(px, py)) {
                        hits += 1;
                        assert!(ts != BYPASS, "{variant:?}: pixel ({px}, {py}) hits at {th} but is BYPASS");
                        assert!(ts == INSIDE || f64::from(ts) <= th, "{variant:?}: ({px}, {py}) starts at {ts} past {th}");
                        started += 1;
                    }
                }
            }
        });
        assert!(
            hits > 500,
            "{variant:?}: the terrain fills the frame ({hits} hits)"
        );
        assert_eq!(started, hits);
        assert!(m.gpu().validation_messages().is_empty());
    }
}

/// The GPU module drawing conservative TINs and view-dependent chunks (issue 15): over random
/// cameras (some under the floor, some beside the field), terrains of the four hard kinds,
/// TINs from a handful of triangles to as many as pyramid level 1 has, and chunk thresholds
/// from the finest to coarse (so levels side by side, walls, culled chunks), every pixel's
/// `t_start` is at or before the reference hit and never BYPASS where there is a hit, with
/// pass 2 on the host and on the device; raster from the device's starts finds the
/// reference's hit (or, at an f32 decision boundary, the same as from the `cpu` source's
/// starts for the same volume, which the twin tests in hc-cast hold to the reference); no
/// validation message.
#[test]
fn tin_and_chunk_starts_never_pass_the_hit() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let seed = std::env::var("HC_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(11, |d| d.as_nanos() as u64)
        });
    println!("seed {seed} (HC_SEED replays it)");
    let gpu = std::sync::Arc::new(gpu);
    let (mut pixels, mut hits, mut ambiguous) = (0u64, 0u64, 0u64);
    for (k, kind) in [
        hc_gen::Kind::Fbm,
        hc_gen::Kind::Cliffs,
        hc_gen::Kind::Spikes,
        hc_gen::Kind::Terraces,
    ]
    .into_iter()
    .enumerate()
    {
        let side = 49 + 16 * k as u32;
        let t = terrain(kind, side, seed.wrapping_add(k as u64));
        let cells = 2 * (side as usize - 1).pow(2);
        let tins: Vec<hc_field::Tin> = [cells / 4, cells / 16, cells / 64, 6]
            .into_iter()
            .map(|n| hc_prep::build_tin(&t.field, hc_prep::TinLimit::Triangles(n)))
            .collect();
        let (h_min, _) = t.field.height_range();
        let mut m = common::module(&gpu, &t.pyramid, &t.field, 1e-3).with_tins(&tins);
        let any = AnyField::new(&t.field, &t.mipmap);
        let mut bounds = hc_cast::Bounds::new(&t.pyramid, &tins, t.field.cell() as f32, h_min);
        let sels: Vec<hc_cast::BoundSel> = (1..=tins.len())
            .map(|level| (hc_cast::BoundKind::Tin, level))
            .chain([1, 3, 6, 10].map(|step| (hc_cast::BoundKind::Chunks, step)))
            .map(|(kind, level)| hc_cast::BoundSel { kind, level })
            .collect();
        for cam in cameras(&t, 5, seed.wrapping_mul(37).wrapping_add(k as u64)) {
            for &sel in &sels {
                let mut cpu = DistanceBuffer::new(cam.width, cam.height);
                hc_cast::fill_cpu(&mut cpu, &cam, bounds.get(sel, &cam).unwrap());
                let volume = match sel.kind {
                    hc_cast::BoundKind::Tin => format!("{} triangles", tins[sel.level - 1].len()),
                    _ => format!(
                        "{sel}, plan {:?}",
                        bounds.chunks().map(|c| &c.plan().levels)
                    ),
                };
                for pass2 in [hc_gpu::Pass2::Host, hc_gpu::Pass2::Device] {
                    m.set_pass2(pass2);
                    let mut dist = DistanceBuffer::new(cam.width, cam.height);
                    m.fill(&cam, sel, &mut dist).unwrap();
                    let what = format!(
                        "seed {seed} {kind:?} {volume}, pass 2 {}, {cam:?}",
                        pass2.name()
                    );
                    with_field!(&any, f => {
                        for py in 0..cam.height {
                            for px in 0..cam.width {
                                pixels += 1;
                                let ts = dist.get(px, py);
                                let Some(th) = cast_reference(f, SurfaceKind::Bilinear, &cam.ray_f64(px, py)) else {
                                    continue;
                                };
                                hits += 1;
                                assert!(
                                    ts == INSIDE || (ts != BYPASS && f64::from(ts) <= th),
                                    "{what}: pixel ({px}, {py}) t_start {ts} past the hit {th}; the cpu source's {}\n{}",
                                    cpu.get(px, py),
                                    map_of(&dist, px, py)
                                );
                                let g = hc_cast::GridRay::new(&cam.ray(px, py), f.cell);
                                let mut st = hc_cast::RayStats::default();
                                let got = hc_cast::raster::cast_raster(f, SurfaceKind::Bilinear, &g, ts, &mut st).map(|h| f64::from(h.t));
                                let twin = hc_cast::raster::cast_raster(f, SurfaceKind::Bilinear, &g, cpu.get(px, py), &mut st).map(|h| f64::from(h.t));
                                if !close(Some(th), got) {
                                    let ray = cam.ray_f64(px, py);
                                    let moved = moved_ray_agrees(f, &ray, got, eye_scale(f, &ray, got));
                                    assert!(moved || close(twin, got), "{what}: pixel ({px}, {py}) raster from the device {got:?}, from the cpu source {twin:?}, reference {th}");
                                    ambiguous += 1;
                                }
                            }
                        }
                    });
                }
            }
        }
        let msgs = m.gpu().validation_messages();
        assert!(msgs.is_empty(), "validation: {msgs:#?}");
    }
    assert!(
        hits * 4 > pixels,
        "{hits} hits of {pixels} pixels: the cameras saw too little"
    );
    println!(
        "TINs and chunks: {pixels} pixels, {hits} hits: 0 starts past the hit, raster from the device's starts equal to the reference but {ambiguous} f32-ambiguous results"
    );
}
