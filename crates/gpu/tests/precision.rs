//! Reverse-Z against paper Eq. 1 at far/near ratios of 1e3, 1e5 and 1e7: both stay
//! conservative (`t_start <= t_hit` on every pixel, with their derived margins), and the table
//! printed says how far before the exact entry into the bounding volume each starts (the
//! precision each loses); the single-pass variant of section 6.3.3 beside them, its pixels
//! past their hit counted. Skips outside CI without Vulkan, saying so; fails in CI.
#![allow(clippy::unwrap_used)]

mod common;

use glam::DVec3;
use hc_cast::{AnyField, BoundLevel, Camera};
use hc_gpu::{DepthMode, VulkanDistance};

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
    let mut m = VulkanDistance::new(
        gpu.clone(),
        &pyramid,
        field.cell(),
        h_min,
        DepthMode::ReverseZ { near: far / 1e3 },
        1.0,
    )
    .unwrap();
    let rows =
        hc_gpu::measure_start_error(&mut m, &any, &bound, level, &cams, far, &[1e3, 1e5, 1e7])
            .unwrap();
    println!("far/near | mode | max start before the exact entry (m) | median (m) | pixels | violations");
    for r in &rows {
        println!(
            "{:>8.0e} | {} | {:.4} | {:.4} | {} | {}",
            r.ratio, r.mode, r.max, r.median, r.pixels, r.violations
        );
    }
    assert_eq!(rows.len(), 9);
    for r in &rows {
        assert!(r.pixels > 1000, "{} at {:e}: too few pixels measured", r.mode, r.ratio);
        assert_eq!(
            r.violations, 0,
            "{} at far/near {:e}: pixels past their hit",
            r.mode, r.ratio
        );
    }
    // Reverse-Z keeps its precision at every ratio; Eq. 1 loses it as far/near grows.
    let med = |mode: &str, ratio: f64| {
        rows.iter()
            .find(|r| r.mode == mode && r.ratio == ratio)
            .unwrap()
            .median
    };
    assert!(med("Eq. 1", 1e7) > 4.0 * med("reverse-Z", 1e7));
    assert!(m.gpu().validation_messages().is_empty());
}
