//! The packet kernel, written once for every instruction set: a macro that each backend
//! ([`super::avx512`], [`super::avx2`]) expands after defining its vector types (`F`: f32
//! lanes, `I`: i32 lanes, `M`: a bit mask, one bit a lane), `LANES`, and the operations
//! below by name (`fadd`, `gather_f`, `icompress`, ...), each an exact IEEE operation with the
//! same result in every lane as the scalar code's (no fused multiply-add anywhere). So both
//! backends are the same kernel, lane for lane, and both are the scalar walk bit for bit.
//! `$feat` is the backend's `target_feature` list: every function is compiled for it, so the
//! operations inline into one another.
//!
//! The macro is written in parts, one a file by stage: `lanes` (state), `walk` (the max-mipmap
//! walk), `surface` (the surface tests), `shade` (normals, light, fog, sky) and `cast` (the
//! queues, the DDA, `cast_tile`); every part expands into the same backend module.

pub(super) mod cast;
pub(super) mod lanes;
pub(super) mod shade;
pub(super) mod surface;
pub(super) mod walk;

macro_rules! packet_kernel {
    ($feat:literal) => {
        $crate::packet::kernel::lanes::packet_kernel_lanes!($feat);
        $crate::packet::kernel::walk::packet_kernel_walk!($feat);
        $crate::packet::kernel::surface::packet_kernel_surface!($feat);
        $crate::packet::kernel::shade::packet_kernel_shade!($feat);
        $crate::packet::kernel::cast::packet_kernel_cast!($feat);
    };
}

pub(super) use packet_kernel;
