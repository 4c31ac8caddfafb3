//! Reverse-Z against paper Eq. 1 at far/near ratios of 1e3, 1e5 and 1e7: both stay
//! conservative (`t_start <= t_hit` on every pixel, with their derived margins), and the table
//! printed says how far before the exact entry into the bounding volume each starts (the
//! precision each loses); the single-pass variant of section 6.3.3 beside them, its pixels
//! past their hit counted. Skips outside CI without Vulkan, saying so; fails in CI.
#![allow(clippy::unwrap_used)]

mod common;

use hc_cast::{AnyField, BoundLevel};

/// The comparison on one terrain: no violations anywhere, and Eq. 1 visibly worse than
/// reverse-Z at 1e7.
fn compare(name: &str, t: &common::Terrain, level: usize) {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let gpu = std::sync::Arc::new(gpu);
    let (h_min, _) = t.field.height_range();
    let bound = BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min).unwrap();
    let any = AnyField::new(&t.field, &t.mipmap);
    let cams = hc_gpu::precision_cameras(&t.field, 96, 64);
    assert_eq!(cams.len(), 3);
    let far = hc_gpu::precision_far(&t.field);
    let mut m = common::module(&gpu, &t.pyramid, &t.field, far / 1e3);
    let rows =
        hc_gpu::measure_start_error(&mut m, &any, &bound, level, &cams, far, &[1e3, 1e5, 1e7])
            .unwrap();
    println!(
        "{name}: far/near | mode | max start before the exact entry (m) | median (m) | pixels | violations"
    );
    for r in &rows {
        println!(
            "{:>8.0e} | {} | {:.4} | {:.4} | {} | {}",
            r.ratio, r.mode, r.max, r.median, r.pixels, r.violations
        );
    }
    assert_eq!(rows.len(), 9);
    for r in &rows {
        assert!(
            r.pixels > 1000,
            "{name}: {} at {:e}: too few pixels measured",
            r.mode,
            r.ratio
        );
        assert_eq!(
            r.violations, 0,
            "{name}: {} at far/near {:e}: pixels past their hit",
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
    assert!(med("Eq. 1", 1e7) > 4.0 * med("reverse-Z", 1e7), "{name}");
    assert!(m.gpu().validation_messages().is_empty());
}

#[test]
fn eq1_and_reverse_z_at_far_near_up_to_1e7() {
    compare("fbm 129", &common::terrain(hc_gen::Kind::Fbm, 129, 11), 2);
}

/// The bundled Puget Sound DEM: 164 km across, 4.4 km of relief, so the camera just above
/// its top sees surfaces at a grazing angle 11 km away — where a 4-`u` Eq. 1 margin was found
/// short (by `bench`).
#[test]
fn eq1_and_reverse_z_on_the_puget_sound_dem() {
    let png = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/ps_height_1k.png");
    let (field, _) = hc_dem::import_heights(
        &png,
        &hc_dem::ImportOptions {
            cell: Some(160.0),
            z_scale: 0.1,
            ..hc_dem::ImportOptions::default()
        },
    )
    .unwrap();
    let bar = indicatif::ProgressBar::hidden();
    let t = common::Terrain {
        mipmap: hc_prep::build_cell_mipmap(&field, &bar),
        pyramid: hc_prep::build_max_pyramid(&field, &bar),
        field,
    };
    compare("Puget Sound", &t, 3);
}
