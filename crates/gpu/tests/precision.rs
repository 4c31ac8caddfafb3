//! Reverse-Z against paper Eq. 1 at far/near ratios of 1e3, 1e5 and 1e7: both stay
//! conservative (`t_start <= t_hit` on every pixel, with their derived margins), and the table
//! printed says how far before the exact entry into the bounding volume each starts (the
//! precision each loses); the single-pass variant of section 6.3.3 beside them, its pixels
//! past their hit counted. Skips outside CI without Vulkan, saying so; fails in CI.
#![allow(clippy::unwrap_used)]

mod common;

use glam::DVec3;
use hc_cast::{
    AnyField, BYPASS, BoundLevel, Camera, DistanceBuffer, INSIDE, SurfaceKind, cast_reference,
    with_field,
};
use hc_gpu::{DepthMode, Variant, VulkanDistance};

#[test]
fn eq1_and_reverse_z_at_far_near_up_to_1e7() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let gpu = std::sync::Arc::new(gpu);
    let common::Terrain {
        field,
        mipmap,
        pyramid,
    } = common::terrain(hc_gen::Kind::Fbm, 129, 11);
    let (h_min, h_max) = field.height_range();
    let (ex, ez) = field.extent_xz();
    let level = 2;
    let bound = BoundLevel::new(&pyramid, level, field.cell() as f32, h_min).unwrap();
    let any = AnyField::new(&field, &mipmap);
    let cams: Vec<Camera> = [
        (
            DVec3::new(ex * 0.5, f64::from(h_max) + ex * 0.4, ez * 1.3),
            DVec3::new(ex * 0.5, 0.0, ez * 0.4),
        ),
        (
            DVec3::new(-0.2 * ex, f64::from(h_max) * 1.2, -0.2 * ez),
            DVec3::new(ex, 0.0, ez),
        ),
        (
            DVec3::new(ex * 0.3, f64::from(h_max) * 1.05, ez * 0.6),
            DVec3::new(ex * 0.9, 0.0, ez * 0.2),
        ),
    ]
    .into_iter()
    .map(|(e, tg)| Camera::look_at(e, tg, 50.0, 96, 64).unwrap())
    .collect();
    let far = 4.0 * ex.max(ez) + f64::from(h_max);
    println!("far/near | mode | max start before the exact entry (m) | median (m) | violations");
    for ratio in [1e3, 1e5, 1e7] {
        let near = far / ratio;
        for (mode, variant) in [
            (DepthMode::ReverseZ { near }, Variant::TwoPass),
            (DepthMode::Eq1 { near, far }, Variant::TwoPass),
            (DepthMode::ReverseZ { near }, Variant::SinglePass),
        ] {
            let mut m =
                VulkanDistance::new(gpu.clone(), &pyramid, field.cell(), h_min, mode, 1.0).unwrap();
            m.set_variant(variant);
            let mut early = Vec::new();
            let mut violations = 0u64;
            for cam in &cams {
                let mut dist = DistanceBuffer::new(cam.width, cam.height);
                m.fill(cam, level, &mut dist).unwrap();
                with_field!(&any, f => {
                    for py in 0..cam.height {
                        for px in 0..cam.width {
                            let ts = dist.get(px, py);
                            let r = cam.ray(px, py);
                            let hit = cast_reference(f, SurfaceKind::Bilinear, &cam.ray_f64(px, py));
                            if hit.is_some_and(|th| ts == BYPASS || (ts != INSIDE && f64::from(ts) > th)) {
                                violations += 1;
                            }
                            if let (Some(e), true) = (bound.entry_dda(r.o, r.d), ts.is_finite() && ts >= 0.0) {
                                early.push(f64::from(e - ts));
                            }
                        }
                    }
                });
            }
            early.sort_by(f64::total_cmp);
            let name = match (mode, variant) {
                (DepthMode::ReverseZ { .. }, Variant::TwoPass) => "reverse-Z",
                (DepthMode::Eq1 { .. }, _) => "Eq. 1",
                (_, Variant::SinglePass) => "reverse-Z, single pass",
            };
            println!(
                "{ratio:>8.0e} | {name} | {:.4} | {:.4} | {violations}",
                early.last().copied().unwrap_or(0.0),
                early.get(early.len() / 2).copied().unwrap_or(0.0)
            );
            assert_eq!(
                violations, 0,
                "{name} at far/near {ratio:e}: pixels past their hit"
            );
            assert!(m.gpu().validation_messages().is_empty());
        }
    }
}
