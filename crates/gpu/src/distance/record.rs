//! Recording one frame of the GPU module into its slot's command buffer: pass 1 (the bounding
//! mesh), pass 2 (depth to distance; not for the single-pass variant, nor where pass 2 runs on
//! the host), the copies into the host-visible readback buffers, and the barriers between them
//! (paper section 6.3).

use ash::vk;

use crate::device::{GpuError, begin_one_time, vk_err};
use crate::distance::frames::Slot;
use crate::distance::pipelines::Pipelines;
use crate::sync::{ImageUse, transition};

/// What a frame draws, decided by the caller.
pub(super) struct FrameDraw {
    /// Pass 1's pipeline (two-pass or single-pass, reverse-Z or Eq. 1).
    pub pipe: vk::Pipeline,
    /// The depth clear value (0 for reverse-Z, 1 for Eq. 1).
    pub clear_depth: f32,
    /// The single-pass variant: no pass 2, the distance written by pass 1.
    pub single: bool,
    /// Also copy depth and surface out (two-pass only).
    pub capture: bool,
    /// Pass 2 runs on the host (two-pass only): no pass 2 here, the surface image is copied
    /// out instead of the distance image.
    pub host_pass2: bool,
    /// ... and the host reads the surface image through its own mapping (linear,
    /// host-visible): no copy, the image left in the host-read use.
    pub surface_mapped: bool,
    /// Pass 1's push constants: `clip_from_mesh` then pass 2's constants.
    pub push1: [u8; 128],
    /// Pass 2's push constants.
    pub push2: [u8; 64],
    /// The mesh: vertex buffer, index buffer, index count.
    pub mesh: (vk::Buffer, vk::Buffer, u32),
    /// Viewport size.
    pub size: (u32, u32),
}

/// Records `f` into `slot`'s command buffer (reset, begun and ended here): pass 1, pass 2 on
/// the device when it runs there, then the copies the host reads.
///
/// # Safety
/// `slot`'s fence has signalled (its command buffer is not in use), and every handle in `f`
/// and `pipes` is alive on `d`.
pub(super) unsafe fn record_frame(
    d: &ash::Device,
    slot: &Slot,
    pipes: &Pipelines,
    f: &FrameDraw,
) -> Result<(), GpuError> {
    let (w, h) = f.size;
    let cb = slot.cb;
    let area = vk::Rect2D {
        offset: vk::Offset2D::default(),
        extent: vk::Extent2D {
            width: w,
            height: h,
        },
    };
    let viewport = vk::Viewport {
        x: 0.0,
        y: 0.0,
        width: w as f32,
        height: h as f32,
        min_depth: 0.0,
        max_depth: 1.0,
    };
    let device_pass2 = !f.single && !f.host_pass2;
    // SAFETY: as the caller promises; barriers order the passes, the copies and the host read.
    unsafe {
        begin_one_time(d, cb)?;
        pass1(d, cb, slot, pipes, f, area, viewport);
        if device_pass2 {
            pass2(d, cb, slot, pipes, f, area, viewport);
        }
        readback(d, cb, slot, f, device_pass2);
        d.end_command_buffer(cb)
            .map_err(vk_err("vkEndCommandBuffer"))?;
    }
    Ok(())
}

/// Pass 1: the bounding mesh into depth and facing (the single pass: depth and distance, the
/// distance image cleared to BYPASS).
///
/// # Safety
/// As [`record_frame`]'s, with `cb` begun.
#[allow(clippy::too_many_arguments)]
unsafe fn pass1(
    d: &ash::Device,
    cb: vk::CommandBuffer,
    slot: &Slot,
    pipes: &Pipelines,
    f: &FrameDraw,
    area: vk::Rect2D,
    viewport: vk::Viewport,
) {
    let (colour, depth) = (vk::ImageAspectFlags::COLOR, vk::ImageAspectFlags::DEPTH);
    // SAFETY: as the caller promises.
    unsafe {
        let before = [
            transition(
                slot.depth.image,
                depth,
                ImageUse::DISCARD,
                ImageUse::DEPTH_TARGET,
            ),
            transition(
                slot.facing.image,
                colour,
                ImageUse::DISCARD,
                ImageUse::COLOUR_TARGET,
            ),
            transition(
                slot.dist.image,
                colour,
                ImageUse::DISCARD,
                ImageUse::COLOUR_TARGET,
            ),
        ];
        d.cmd_pipeline_barrier2(
            cb,
            &vk::DependencyInfo::default().image_memory_barriers(&before),
        );
        // Pass 1: the bounding mesh, depth and facing (single pass: depth and distance, the
        // distance image cleared to BYPASS).
        let (target, clear_colour) = if f.single {
            (slot.dist.view, [f32::INFINITY; 4])
        } else {
            (slot.facing.view, [0.0; 4])
        };
        let target_att = [vk::RenderingAttachmentInfo::default()
            .image_view(target)
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue {
                color: vk::ClearColorValue {
                    float32: clear_colour,
                },
            })];
        let depth_att = vk::RenderingAttachmentInfo::default()
            .image_view(slot.depth.view)
            .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: f.clear_depth,
                    stencil: 0,
                },
            });
        d.cmd_begin_rendering(
            cb,
            &vk::RenderingInfo::default()
                .render_area(area)
                .layer_count(1)
                .color_attachments(&target_att)
                .depth_attachment(&depth_att),
        );
        d.cmd_set_viewport(cb, 0, &[viewport]);
        d.cmd_set_scissor(cb, 0, &[area]);
        d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, f.pipe);
        d.cmd_push_constants(
            cb,
            pipes.depth_layout,
            vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
            0,
            &f.push1,
        );
        let (vbuf, ibuf, count) = f.mesh;
        d.cmd_bind_vertex_buffers(cb, 0, &[vbuf], &[0]);
        d.cmd_bind_index_buffer(cb, ibuf, 0, vk::IndexType::UINT32);
        d.cmd_draw_indexed(cb, count, 1, 0, 0, 0);
        d.cmd_end_rendering(cb);
    }
}

/// Pass 2 on the device: depth to distance, full screen (pass 1's facing image sampled).
///
/// # Safety
/// As [`record_frame`]'s, after [`pass1`].
#[allow(clippy::too_many_arguments)]
unsafe fn pass2(
    d: &ash::Device,
    cb: vk::CommandBuffer,
    slot: &Slot,
    pipes: &Pipelines,
    f: &FrameDraw,
    area: vk::Rect2D,
    viewport: vk::Viewport,
) {
    let colour = vk::ImageAspectFlags::COLOR;
    // SAFETY: as the caller promises.
    unsafe {
        // The depth buffer stays a depth target: pass 2 reads pass 1's copy of it.
        let mid = [transition(
            slot.facing.image,
            colour,
            ImageUse::COLOUR_TARGET,
            ImageUse::SAMPLED,
        )];
        d.cmd_pipeline_barrier2(
            cb,
            &vk::DependencyInfo::default().image_memory_barriers(&mid),
        );
        // Pass 2: depth to distance, full screen.
        let dist_att = [vk::RenderingAttachmentInfo::default()
            .image_view(slot.dist.view)
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::DONT_CARE)
            .store_op(vk::AttachmentStoreOp::STORE)];
        d.cmd_begin_rendering(
            cb,
            &vk::RenderingInfo::default()
                .render_area(area)
                .layer_count(1)
                .color_attachments(&dist_att),
        );
        d.cmd_set_viewport(cb, 0, &[viewport]);
        d.cmd_set_scissor(cb, 0, &[area]);
        d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, pipes.dist_pipe);
        d.cmd_bind_descriptor_sets(
            cb,
            vk::PipelineBindPoint::GRAPHICS,
            pipes.dist_layout,
            0,
            &[slot.set],
            &[],
        );
        d.cmd_push_constants(
            cb,
            pipes.dist_layout,
            vk::ShaderStageFlags::FRAGMENT,
            0,
            &f.push2,
        );
        d.cmd_draw(cb, 3, 1, 0, 0);
        d.cmd_end_rendering(cb);
    }
}

/// The copies into the host-visible buffers and the barrier before the host reads them.
///
/// # Safety
/// As [`record_frame`]'s, after the passes.
unsafe fn readback(
    d: &ash::Device,
    cb: vk::CommandBuffer,
    slot: &Slot,
    f: &FrameDraw,
    device_pass2: bool,
) {
    let (w, h) = f.size;
    let (colour, depth) = (vk::ImageAspectFlags::COLOR, vk::ImageAspectFlags::DEPTH);
    // SAFETY: as the caller promises.
    unsafe {
        // Copies into the host-visible buffers; barriers in a fixed array (no allocation per
        // frame): the distance image unless pass 2 runs on the host, the surface image when
        // it does or when capturing, the depth buffer when capturing (the single pass has no
        // surface image, so it captures only the distance).
        let capture = f.capture && !f.single;
        let copy_dist = !f.host_pass2 || f.single;
        let copy_surface = !f.single && ((f.host_pass2 && !f.surface_mapped) || capture);
        let surface_was = if device_pass2 {
            ImageUse::SAMPLED
        } else {
            ImageUse::COLOUR_TARGET
        };
        let candidates = [
            (
                copy_dist,
                transition(
                    slot.dist.image,
                    colour,
                    ImageUse::COLOUR_TARGET,
                    ImageUse::COPY_SRC,
                ),
            ),
            (
                capture,
                transition(
                    slot.depth.image,
                    depth,
                    ImageUse::DEPTH_TARGET,
                    ImageUse::COPY_SRC,
                ),
            ),
            (
                copy_surface,
                transition(slot.facing.image, colour, surface_was, ImageUse::COPY_SRC),
            ),
        ];
        let mut to_copy = [candidates[0].1; 3];
        let mut n_barriers = 0;
        for (wanted, b) in candidates {
            if wanted {
                to_copy[n_barriers] = b;
                n_barriers += 1;
            }
        }
        d.cmd_pipeline_barrier2(
            cb,
            &vk::DependencyInfo::default().image_memory_barriers(&to_copy[..n_barriers]),
        );
        let region = |aspect| {
            vk::BufferImageCopy::default()
                .image_subresource(
                    vk::ImageSubresourceLayers::default()
                        .aspect_mask(aspect)
                        .layer_count(1),
                )
                .image_extent(vk::Extent3D {
                    width: w,
                    height: h,
                    depth: 1,
                })
        };
        let src = vk::ImageLayout::TRANSFER_SRC_OPTIMAL;
        if copy_dist {
            d.cmd_copy_image_to_buffer(
                cb,
                slot.dist.image,
                src,
                slot.read_dist.buf,
                &[region(colour)],
            );
        }
        if capture {
            d.cmd_copy_image_to_buffer(
                cb,
                slot.depth.image,
                src,
                slot.read_depth.buf,
                &[region(depth)],
            );
        }
        if copy_surface {
            d.cmd_copy_image_to_buffer(
                cb,
                slot.facing.image,
                src,
                slot.read_facing.buf,
                &[region(colour)],
            );
        }
        if f.surface_mapped {
            let to_host = [transition(
                slot.facing.image,
                colour,
                ImageUse::COLOUR_TARGET,
                ImageUse::HOST_READ,
            )];
            d.cmd_pipeline_barrier2(
                cb,
                &vk::DependencyInfo::default().image_memory_barriers(&to_host),
            );
        }
        let host = [vk::MemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::COPY)
            .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
            .dst_stage_mask(vk::PipelineStageFlags2::HOST)
            .dst_access_mask(vk::AccessFlags2::HOST_READ)];
        d.cmd_pipeline_barrier2(cb, &vk::DependencyInfo::default().memory_barriers(&host));
    }
}
