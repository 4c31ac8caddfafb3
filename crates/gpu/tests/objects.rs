//! The objects' proxies drawn by the GPU module (issue 14) on a real Vulkan device (lavapipe
//! in CI), with the validation layer on: over random cameras and the hard cases of hc-cast's
//! objects test (whose scene, cameras, f64 reference and whole-frame check this file shares:
//! `../../cast/tests/common`), the objects plane the device makes starts every object ray at
//! or before its nearest triangle, it covers every pixel where the `cpu` source's exact twin
//! (`fold_proxies`) sees a proxy and never starts later than that twin's exact entry, and
//! every method and kernel cast from the device's buffer agrees with the reference on every
//! pixel. Pass 2 of the proxies runs on the host and on the device. Outside CI a machine
//! without Vulkan skips, saying why; in CI that is a failure.
#![allow(clippy::unwrap_used)]

#[path = "../../cast/tests/common/mod.rs"]
mod cast_common;

use cast_common::objects::{Bounding, Rng, Seen, cameras, check_frame, terrains};
use hc_cast::objects::fold_proxies;
use hc_cast::{AnyField, BYPASS, DistanceBuffer, INSIDE, with_field};
use hc_gpu::{DepthMode, Pass2, VulkanDistance};

#[test]
fn proxies_on_the_device_start_objects_in_time_and_every_method_agrees() {
    let Some(gpu) = hc_gpu::gpu_for_tests() else {
        return;
    };
    let gpu = std::sync::Arc::new(gpu);
    println!("device {}", gpu.name());
    let seed = cast_common::seed(11);
    let mut rng = Rng(seed | 1);
    let (mut seen, mut cams, mut covered, mut inside_frames) = (Seen::default(), 0u64, 0u64, 0u64);
    let mut slack = Vec::new();
    for (t, scene, inside) in terrains(seed) {
        let any = AnyField::new(&t.field, &t.mipmap);
        let (h_min, h_max) = t.field.height_range();
        let cell = t.field.cell() as f32;
        let mut m = VulkanDistance::new(
            gpu.clone(),
            &t.pyramid,
            t.field.cell(),
            h_min,
            DepthMode::ReverseZ { near: 1e-3 },
            1.0,
        )
        .unwrap();
        for cam in cameras(&t, &scene, inside, &mut rng) {
            cams += 1;
            let b = Bounding::draw(&mut rng, &scene, t.pyramid.len().min(3));
            let (level, proxies) = (b.level, &b.proxies);
            m.set_proxies(proxies).unwrap();
            // The exact twin: each pixel's entry into the proxies in f64, less the cpu margin
            // (and without it, for the tightness figure).
            let mut twin = DistanceBuffer::new(cam.width, cam.height);
            fold_proxies(&mut twin, &cam, proxies, cell, 1.0);
            for pass2 in [Pass2::Host, Pass2::Device] {
                m.set_pass2(pass2);
                let mut dist = DistanceBuffer::new(cam.width, cam.height);
                m.fill(&cam, level, &mut dist).unwrap();
                let on_device = m.last_objects.triangles > 0;
                inside_frames += u64::from(!on_device);
                assert_eq!(dist.objects.len(), dist.t.len());
                for (i, (&g, &c)) in dist.objects.iter().zip(&twin.objects).enumerate() {
                    let (px, py) = (i as u32 % cam.width, i as u32 / cam.width);
                    // Wherever the twin sees a proxy, so does the device, no later than the
                    // twin's exact entry (the twin's start is that entry less a margin that
                    // is smaller than the device's).
                    if c != BYPASS {
                        covered += 1;
                        let exact = if c == INSIDE {
                            0.0
                        } else {
                            c + 1e-5 * c + 0.01 * cell
                        };
                        assert!(
                            g == INSIDE || g <= exact,
                            "seed {seed} {pass2:?}: pixel ({px}, {py}) of {cam:?} ({b}): the device's objects start {g} after the proxies' exact entry {exact}"
                        );
                        if g > 0.0 && c > 0.0 {
                            slack.push(f64::from((exact - g) / exact));
                        }
                    }
                }
                with_field!(&any, f => {
                    seen += check_frame(f, (h_min, h_max), &scene, &cam, &dist,
                        &format!("seed {seed}, vulkan source ({pass2:?} pass 2), {b}"));
                });
            }
        }
        let msgs = m.gpu().validation_messages();
        assert!(msgs.is_empty(), "validation: {msgs:#?}");
    }
    seen.report(cams);
    slack.sort_by(f64::total_cmp);
    let median = slack.get(slack.len() / 2).copied().unwrap_or(0.0);
    println!(
        "{covered} pixel frames where the exact twin sees a proxy, every one covered by the device no later than the exact entry (median gap {:.3}% of the entry); {inside_frames} frames with the eye in or at a proxy",
        100.0 * median
    );
    assert!(
        covered > 0,
        "no proxy in view: the test would not see a lost one"
    );
}
