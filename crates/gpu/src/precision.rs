//! What each depth mode costs in start distance (issue 5, item 6; paper section 6.3.1 and
//! Eq. 1): for far/near ratios, how far before the exact entry into the level's bounding
//! volume the module starts each pixel's ray, and how many pixels start past their true hit
//! (always zero: a violation is a bug). Shared by the precision test, which asserts, and
//! `heightcast bench`, which reports.

use hc_cast::{
    AnyField, BYPASS, BoundLevel, Camera, DistanceBuffer, INSIDE, SurfaceKind, cast_reference,
    with_field,
};

use crate::{DepthMode, GpuError, Variant, VulkanDistance};

/// One row of the precision table.
#[derive(Clone, Debug, PartialEq)]
pub struct StartError {
    /// far / near.
    pub ratio: f64,
    /// `reverse-Z`, `Eq. 1` or `reverse-Z, single pass`.
    pub mode: &'static str,
    /// Pixels with a start and an exact entry (those measured).
    pub pixels: u64,
    /// Largest start before the exact entry, world units.
    pub max: f64,
    /// Median start before the exact entry, world units.
    pub median: f64,
    /// Pixels whose start is past their true hit, or bypassed while the ray hits.
    pub violations: u64,
}

/// The far plane of the comparison for a field: four times its larger extent above its top.
pub fn precision_far(field: &hc_field::HeightField) -> f64 {
    let (ex, ez) = field.extent_xz();
    4.0 * ex.max(ez) + f64::from(field.height_range().1)
}

/// Three cameras of `w x h` over `field`: from above beyond its south edge, a grazing view
/// along the diagonal from outside a corner, and one just above its top looking across it
/// (grazing surfaces near the camera: where Eq. 1's precision loss shows first).
pub fn precision_cameras(field: &hc_field::HeightField, w: u32, h: u32) -> Vec<Camera> {
    let (ex, ez) = field.extent_xz();
    let top = f64::from(field.height_range().1);
    [
        (
            [0.5 * ex, top + ex * 0.4, ez * 1.3],
            [0.5 * ex, 0.0, ez * 0.4],
        ),
        ([-0.2 * ex, top * 1.2, -0.2 * ez], [ex, 0.0, ez]),
        ([0.3 * ex, top * 1.05, 0.6 * ez], [0.9 * ex, 0.0, 0.2 * ez]),
    ]
    .into_iter()
    .filter_map(|(e, t)| Camera::look_at(e.into(), t.into(), 50.0, w, h))
    .collect()
}

/// The three configurations compared at each ratio.
pub fn precision_configs(near: f64, far: f64) -> [(&'static str, DepthMode, Variant); 3] {
    [
        ("reverse-Z", DepthMode::ReverseZ { near }, Variant::TwoPass),
        ("Eq. 1", DepthMode::Eq1 { near, far }, Variant::TwoPass),
        (
            "reverse-Z, single pass",
            DepthMode::ReverseZ { near },
            Variant::SinglePass,
        ),
    ]
}

/// Measures [`StartError`] for every ratio in `ratios` and every configuration of
/// [`precision_configs`], with `far` fixed and `near = far / ratio`, over `cams`, at bounding
/// `level`. The exact hits (f64 reference) and exact entries (the level's DDA) are computed once
/// per camera; `module` is switched between modes and variants (and left in the last one).
pub fn measure_start_error(
    module: &mut VulkanDistance<'_>,
    field: &AnyField<'_>,
    bound: &BoundLevel<'_>,
    level: usize,
    cams: &[Camera],
    far: f64,
    ratios: &[f64],
) -> Result<Vec<StartError>, GpuError> {
    // Per camera, per pixel: the exact hit (if any) and the exact entry (if any).
    let exact: Vec<Vec<(Option<f64>, Option<f32>)>> = cams
        .iter()
        .map(|cam| {
            let mut v = Vec::with_capacity(cam.width as usize * cam.height as usize);
            with_field!(field, f => {
                for py in 0..cam.height {
                    for px in 0..cam.width {
                        let r = cam.ray(px, py);
                        let hit = cast_reference(f, SurfaceKind::Bilinear, &cam.ray_f64(px, py));
                        v.push((hit, bound.entry_dda(r.o, r.d)));
                    }
                }
            });
            v
        })
        .collect();
    let mut rows = Vec::new();
    for &ratio in ratios {
        let near = far / ratio;
        for (name, mode, variant) in precision_configs(near, far) {
            module.set_mode(mode);
            module.set_variant(variant);
            let mut early = Vec::new();
            let mut violations = 0u64;
            for (cam, exact) in cams.iter().zip(&exact) {
                let mut dist = DistanceBuffer::new(cam.width, cam.height);
                module.fill(cam, level, &mut dist)?;
                for (&ts, &(hit, entry)) in dist.t.iter().zip(exact) {
                    if hit.is_some_and(|th| ts == BYPASS || (ts != INSIDE && f64::from(ts) > th)) {
                        violations += 1;
                    }
                    if let (Some(e), true) = (entry, ts.is_finite() && ts >= 0.0) {
                        early.push(f64::from(e - ts));
                    }
                }
            }
            early.sort_by(f64::total_cmp);
            rows.push(StartError {
                ratio,
                mode: name,
                pixels: early.len() as u64,
                max: early.last().copied().unwrap_or(0.0),
                median: early.get(early.len() / 2).copied().unwrap_or(0.0),
                violations,
            });
        }
    }
    Ok(rows)
}
