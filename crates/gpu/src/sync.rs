//! Image layout transitions as named uses: a barrier is "this image goes from use A to use
//! B", the stages and accesses of each use written once (synchronization2).

use ash::vk;
use vk::AccessFlags2 as A;
use vk::ImageLayout as L;
use vk::PipelineStageFlags2 as S;

/// What an image is used for at a point of a command buffer: its layout, and the stages and
/// accesses of that use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ImageUse {
    pub layout: vk::ImageLayout,
    pub stage: vk::PipelineStageFlags2,
    pub access: vk::AccessFlags2,
}

impl ImageUse {
    /// Contents not needed (first use in a command buffer).
    pub const DISCARD: ImageUse = ImageUse {
        layout: L::UNDEFINED,
        stage: S::TOP_OF_PIPE,
        access: A::NONE,
    };
    /// Depth attachment, tested and written.
    pub const DEPTH_TARGET: ImageUse = ImageUse {
        layout: L::DEPTH_ATTACHMENT_OPTIMAL,
        stage: S::from_raw(S::EARLY_FRAGMENT_TESTS.as_raw() | S::LATE_FRAGMENT_TESTS.as_raw()),
        access: A::from_raw(
            A::DEPTH_STENCIL_ATTACHMENT_WRITE.as_raw() | A::DEPTH_STENCIL_ATTACHMENT_READ.as_raw(),
        ),
    };
    /// Colour attachment, written.
    pub const COLOUR_TARGET: ImageUse = ImageUse {
        layout: L::COLOR_ATTACHMENT_OPTIMAL,
        stage: S::COLOR_ATTACHMENT_OUTPUT,
        access: A::COLOR_ATTACHMENT_WRITE,
    };
    /// Sampled by a fragment shader.
    pub const SAMPLED: ImageUse = ImageUse {
        layout: L::SHADER_READ_ONLY_OPTIMAL,
        stage: S::FRAGMENT_SHADER,
        access: A::SHADER_SAMPLED_READ,
    };
    /// Source of a copy.
    pub const COPY_SRC: ImageUse = ImageUse {
        layout: L::TRANSFER_SRC_OPTIMAL,
        stage: S::COPY,
        access: A::TRANSFER_READ,
    };
    /// A swapchain image just acquired, its contents not needed: the stage is the one its
    /// acquire semaphore is waited at, so the layout change comes after the acquire.
    pub const DISCARD_ACQUIRED: ImageUse = ImageUse {
        layout: L::UNDEFINED,
        stage: S::COPY,
        access: A::NONE,
    };
    /// Destination of a copy.
    pub const COPY_DST: ImageUse = ImageUse {
        layout: L::TRANSFER_DST_OPTIMAL,
        stage: S::COPY,
        access: A::TRANSFER_WRITE,
    };
    /// Read by the host through a mapping (a linear image in host-visible memory).
    pub const HOST_READ: ImageUse = ImageUse {
        layout: L::GENERAL,
        stage: S::HOST,
        access: A::HOST_READ,
    };
    /// Handed to the presentation engine (the present's semaphore orders it).
    pub const PRESENT: ImageUse = ImageUse {
        layout: L::PRESENT_SRC_KHR,
        stage: S::NONE,
        access: A::NONE,
    };
}

/// The barrier that takes `image` (one mip level, one layer, `aspect`) from use `from` to use
/// `to`: the writes of `from` made visible to `to`, the layout changed.
pub(crate) fn transition(
    image: vk::Image,
    aspect: vk::ImageAspectFlags,
    from: ImageUse,
    to: ImageUse,
) -> vk::ImageMemoryBarrier2<'static> {
    // Only writes need making available; reads in a source mask mean nothing.
    let writes = A::COLOR_ATTACHMENT_WRITE
        | A::DEPTH_STENCIL_ATTACHMENT_WRITE
        | A::TRANSFER_WRITE
        | A::SHADER_WRITE;
    vk::ImageMemoryBarrier2::default()
        .image(image)
        .old_layout(from.layout)
        .new_layout(to.layout)
        .src_stage_mask(from.stage)
        .src_access_mask(from.access & writes)
        .dst_stage_mask(to.stage)
        .dst_access_mask(to.access)
        .subresource_range(
            vk::ImageSubresourceRange::default()
                .aspect_mask(aspect)
                .level_count(1)
                .layer_count(1),
        )
}
