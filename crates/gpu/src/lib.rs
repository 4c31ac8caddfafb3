//! The GPU module (paper section 6.3) on Vulkan through `ash`, the only crate that names it:
//! the bounding meshes of the pyramid uploaded once, a depth pass that rasterizes one of them
//! from a frame's camera, a full-screen pass that turns depth into the distance along each
//! pixel's ray less a safety margin, and the readback into the frame's distance buffer. It
//! knows cameras and distance buffers, not tiles.

mod chunks;
mod device;
mod distance;
mod mesh;
mod precision;
mod present;
mod sync;
#[cfg(feature = "testing")]
mod testing;
pub mod twin;

pub use chunks::ChunkMesh;
pub use device::{DeviceKind, Gpu, GpuError, GpuOptions};
pub use distance::{FrameTiming, Margin, Pass2, Variant, VulkanDistance};
pub use mesh::BoundMesh;
pub use precision::{
    StartError, measure_start_error, precision_cameras, precision_configs, precision_far,
};
pub use present::{ByteOrder, PresentMode, Presented, Presenter, Surface, choose_present_mode};
/// The raw window and display handles [`Surface::new`] takes.
pub use raw_window_handle;
#[cfg(feature = "testing")]
pub use testing::{gpu_for_tests, gpu_for_tests_with};
pub use twin::DepthMode;
