//! The Vulkan fixture of the tests (feature `testing`): one place that opens a device with the
//! validation layer and decides whether a test without one skips or fails.

use crate::device::{Gpu, GpuOptions};

/// A device for a test, with the validation layer on. Outside CI a machine without a usable
/// Vulkan device gets `None` and the reason printed (the test then skips, saying so); in CI
/// (`CI` set) that is a panic, since a skipped GPU test in CI is a failure.
pub fn gpu_for_tests() -> Option<Gpu> {
    gpu_for_tests_with(|_| {})
}

/// [`gpu_for_tests`] with the options changed by `change` (e.g. staged uploads).
pub fn gpu_for_tests_with(change: impl FnOnce(&mut GpuOptions)) -> Option<Gpu> {
    let mut opts = GpuOptions {
        device: None,
        // HC_NO_VALIDATION=1 turns the layer off (to tell a driver problem from a layer one).
        validation: std::env::var_os("HC_NO_VALIDATION").is_none(),
        staging_uploads: false,
        display: None,
    };
    change(&mut opts);
    match Gpu::new(&opts) {
        Ok(g) => Some(g),
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("SKIPPED: no usable Vulkan device here ({e}); CI runs this on lavapipe");
            None
        }
        Err(e) => panic!("CI needs Vulkan (lavapipe) for this test: {e}"),
    }
}
