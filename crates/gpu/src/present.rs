//! The display module's device side (paper section 6.5): a window surface and its swapchain on
//! the same [`Gpu`] as the distance stage. Each shown frame's colour buffer is written into a
//! host-visible staging buffer (the paper's Table 2 "download") and copied into a swapchain
//! image, which is then presented. Runs on the GPU/display thread, like the distance stage,
//! so the two never use the queue at once.

use std::sync::Arc;

use ash::vk;
use raw_window_handle::{RawDisplayHandle, RawWindowHandle};

use crate::device::{Gpu, GpuError, begin_one_time, command_buffer_and_fence, vk_err};
use crate::sync::{ImageUse, transition};

/// A window's Vulkan surface. Made on the thread that owns the window (its handles are only
/// valid there), then handed to the presenting thread.
pub struct Surface {
    raw: vk::SurfaceKHR,
    gpu: Arc<Gpu>,
}

impl Surface {
    /// The surface of the window `window` on display `display`.
    ///
    /// # Safety
    /// `display` and `window` are live handles of one window, which outlives the surface, on
    /// the display `gpu` was opened for ([`crate::GpuOptions::display`]).
    pub unsafe fn new(
        gpu: &Arc<Gpu>,
        display: RawDisplayHandle,
        window: RawWindowHandle,
    ) -> Result<Surface, GpuError> {
        let Some(p) = &gpu.present else {
            return Err(GpuError::Missing {
                device: gpu.name().to_string(),
                what: "presentation (the instance has no surface extensions for this display or the device no VK_KHR_swapchain)",
            });
        };
        // SAFETY: as the caller promises; the instance has the display's extensions.
        let raw =
            unsafe { ash_window::create_surface(&gpu.entry, &gpu.instance, display, window, None) }
                .map_err(vk_err("vkCreate*SurfaceKHR"))?;
        let s = Surface {
            raw,
            gpu: gpu.clone(),
        };
        // SAFETY: valid physical device, family and surface.
        let ok = unsafe {
            p.surface
                .get_physical_device_surface_support(gpu.physical, gpu.family, raw)
        }
        .map_err(vk_err("vkGetPhysicalDeviceSurfaceSupportKHR"))?;
        if !ok {
            return Err(GpuError::Missing {
                device: gpu.name().to_string(),
                what: "a queue that can present to this window",
            });
        }
        Ok(s)
    }
}

impl Drop for Surface {
    fn drop(&mut self) {
        if let Some(p) = &self.gpu.present {
            // SAFETY: the swapchain made from it is gone (it holds the surface and drops first).
            unsafe { p.surface.destroy_surface(self.raw, None) };
        }
    }
}

/// How the swapchain hands images to the screen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PresentMode {
    /// At once (may tear): never throttles the pipeline.
    Immediate,
    /// The newest image at the next vertical blank, none waiting: never throttles.
    Mailbox,
    /// In order at vertical blanks: the pipeline runs at most at the display's rate.
    Fifo,
}

impl PresentMode {
    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            PresentMode::Immediate => "immediate",
            PresentMode::Mailbox => "mailbox",
            PresentMode::Fifo => "fifo",
        }
    }
    fn vk(self) -> vk::PresentModeKHR {
        match self {
            PresentMode::Immediate => vk::PresentModeKHR::IMMEDIATE,
            PresentMode::Mailbox => vk::PresentModeKHR::MAILBOX,
            PresentMode::Fifo => vk::PresentModeKHR::FIFO,
        }
    }
}

/// The mode that never throttles the pipeline below its own rate where one is offered
/// (IMMEDIATE, then MAILBOX), else FIFO (always there); FIFO when `vsync` asks for it.
pub fn choose_present_mode(offered: &[vk::PresentModeKHR], vsync: bool) -> PresentMode {
    if vsync {
        return PresentMode::Fifo;
    }
    [PresentMode::Immediate, PresentMode::Mailbox]
        .into_iter()
        .find(|m| offered.contains(&m.vk()))
        .unwrap_or(PresentMode::Fifo)
}

/// What [`Presenter::present`] did with a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Presented {
    /// On screen (or queued for it).
    Shown,
    /// The window is minimised (zero size): nothing to show.
    Minimised,
    /// The frame's size is not the window's (a resize is on its way through the pipeline), or
    /// the swapchain was out of date and is being made again: the frame is dropped.
    Skipped,
}

/// How a frame's pixels go into the staging buffer: the swapchain's byte order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ByteOrder {
    /// R, G, B, A.
    Rgba,
    /// B, G, R, A (what X11 surfaces usually offer).
    Bgra,
}

fn fns(gpu: &Gpu) -> Result<&crate::device::Present, GpuError> {
    gpu.present.as_ref().ok_or(GpuError::Missing {
        device: gpu.name().to_string(),
        what: "presentation",
    })
}

/// A swapchain for one window and what a present needs.
pub struct Presenter {
    gpu: Arc<Gpu>,
    surface: Surface,
    vsync: bool,
    swapchain: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    /// Signalled by each image's copy, waited by its present.
    done: Vec<vk::Semaphore>,
    format: vk::Format,
    extent: (u32, u32),
    mode: PresentMode,
    /// Window size to make the swapchain for (the latest resize).
    wanted: (u32, u32),
    stale: bool,
    acquired: vk::Semaphore,
    fence: vk::Fence,
    cb: vk::CommandBuffer,
    staging: Option<(vk::Buffer, vk::DeviceMemory, *mut u8, u64)>,
}

// SAFETY: the raw pointer is a mapping of the staging memory this value owns; Vulkan handles
// may move between threads (the presenting thread is the only one that uses them).
unsafe impl Send for Presenter {}

impl Presenter {
    /// A swapchain for `surface` at `size` (the window's inner size), FIFO if `vsync`.
    pub fn new(surface: Surface, size: (u32, u32), vsync: bool) -> Result<Presenter, GpuError> {
        let gpu = surface.gpu.clone();
        let d = &gpu.device;
        let (cb, fence) = command_buffer_and_fence(&gpu)?;
        // SAFETY: valid device; destroyed in Drop.
        let acquired =
            match unsafe { d.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) } {
                Ok(s) => s,
                Err(code) => {
                    // SAFETY: unused yet.
                    unsafe {
                        d.destroy_fence(fence, None);
                        d.free_command_buffers(gpu.pool, &[cb]);
                    }
                    return Err(GpuError::Vk {
                        what: "vkCreateSemaphore",
                        code,
                    });
                }
            };
        let mut p = Presenter {
            gpu,
            surface,
            vsync,
            swapchain: vk::SwapchainKHR::null(),
            images: Vec::new(),
            done: Vec::new(),
            format: vk::Format::B8G8R8A8_UNORM,
            extent: (0, 0),
            mode: PresentMode::Fifo,
            wanted: size,
            stale: true,
            acquired,
            fence,
            cb,
            staging: None,
        };
        p.rebuild()?;
        Ok(p)
    }

    /// The window now has this inner size: the swapchain is made again before the next
    /// present.
    pub fn resize(&mut self, size: (u32, u32)) {
        if size != self.wanted {
            self.wanted = size;
            self.stale = true;
        }
    }

    /// The present mode in use.
    pub fn mode(&self) -> PresentMode {
        self.mode
    }

    /// The swapchain's size (0 x 0 while minimised).
    pub fn extent(&self) -> (u32, u32) {
        self.extent
    }

    /// The byte order [`Presenter::present`]'s `fill` writes.
    pub fn byte_order(&self) -> ByteOrder {
        match self.format {
            vk::Format::R8G8B8A8_UNORM | vk::Format::R8G8B8A8_SRGB => ByteOrder::Rgba,
            _ => ByteOrder::Bgra,
        }
    }

    /// (Re)makes the swapchain for `wanted`; none while the window has no area.
    fn rebuild(&mut self) -> Result<(), GpuError> {
        let gpu = self.gpu.clone();
        let d = &gpu.device;
        let fns = fns(&gpu)?;
        let (pd, s) = (gpu.physical, self.surface.raw);
        // SAFETY: valid handles; the old swapchain's images are not in use (fence waited).
        unsafe {
            d.wait_for_fences(&[self.fence], true, u64::MAX)
                .map_err(vk_err("vkWaitForFences"))?;
            let caps = fns
                .surface
                .get_physical_device_surface_capabilities(pd, s)
                .map_err(vk_err("vkGetPhysicalDeviceSurfaceCapabilitiesKHR"))?;
            let formats = fns
                .surface
                .get_physical_device_surface_formats(pd, s)
                .map_err(vk_err("vkGetPhysicalDeviceSurfaceFormatsKHR"))?;
            let modes = fns
                .surface
                .get_physical_device_surface_present_modes(pd, s)
                .map_err(vk_err("vkGetPhysicalDeviceSurfacePresentModesKHR"))?;
            if !caps
                .supported_usage_flags
                .contains(vk::ImageUsageFlags::TRANSFER_DST)
            {
                return Err(GpuError::Missing {
                    device: gpu.name().to_string(),
                    what: "swapchain images that can be copied into (TRANSFER_DST)",
                });
            }
            // The colour buffer holds sRGB-encoded bytes and a copy moves bytes as they are,
            // so UNORM and SRGB formats show the same picture; only the byte order matters.
            let wanted_formats = [
                vk::Format::B8G8R8A8_UNORM,
                vk::Format::R8G8B8A8_UNORM,
                vk::Format::B8G8R8A8_SRGB,
                vk::Format::R8G8B8A8_SRGB,
            ];
            let Some(format) = wanted_formats.into_iter().find_map(|f| {
                formats
                    .iter()
                    .find(|sf| {
                        sf.format == f && sf.color_space == vk::ColorSpaceKHR::SRGB_NONLINEAR
                    })
                    .copied()
            }) else {
                return Err(GpuError::Missing {
                    device: gpu.name().to_string(),
                    what: "an 8-bit RGBA or BGRA swapchain format",
                });
            };
            let extent = if caps.current_extent.width != u32::MAX {
                (caps.current_extent.width, caps.current_extent.height)
            } else {
                (
                    self.wanted
                        .0
                        .clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                    self.wanted
                        .1
                        .clamp(caps.min_image_extent.height, caps.max_image_extent.height),
                )
            };
            self.destroy_swapchain();
            self.stale = false;
            if extent.0 == 0 || extent.1 == 0 {
                self.extent = (0, 0);
                return Ok(());
            }
            let mode = choose_present_mode(&modes, self.vsync);
            let count = if caps.max_image_count == 0 {
                caps.min_image_count + 1
            } else {
                (caps.min_image_count + 1).min(caps.max_image_count)
            };
            let info = vk::SwapchainCreateInfoKHR::default()
                .surface(s)
                .min_image_count(count)
                .image_format(format.format)
                .image_color_space(format.color_space)
                .image_extent(vk::Extent2D {
                    width: extent.0,
                    height: extent.1,
                })
                .image_array_layers(1)
                .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
                .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
                .pre_transform(caps.current_transform)
                .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
                .present_mode(mode.vk())
                .clipped(true);
            self.swapchain = fns
                .swapchain
                .create_swapchain(&info, None)
                .map_err(vk_err("vkCreateSwapchainKHR"))?;
            self.images = fns
                .swapchain
                .get_swapchain_images(self.swapchain)
                .map_err(vk_err("vkGetSwapchainImagesKHR"))?;
            for _ in 0..self.images.len() {
                self.done.push(
                    d.create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
                        .map_err(vk_err("vkCreateSemaphore"))?,
                );
            }
            self.format = format.format;
            self.extent = extent;
            self.mode = mode;
        }
        Ok(())
    }

    fn destroy_swapchain(&mut self) {
        let d = &self.gpu.device;
        // SAFETY: idle for these objects (the fence was waited, presents completed or
        // abandoned with the swapchain).
        unsafe {
            let _ = d.queue_wait_idle(self.gpu.queue);
            for s in self.done.drain(..) {
                d.destroy_semaphore(s, None);
            }
            if self.swapchain != vk::SwapchainKHR::null()
                && let Some(p) = &self.gpu.present
            {
                p.swapchain.destroy_swapchain(self.swapchain, None);
            }
        }
        self.swapchain = vk::SwapchainKHR::null();
        self.images.clear();
    }

    /// A mapped staging buffer of at least `bytes`.
    fn staging(&mut self, bytes: u64) -> Result<*mut u8, GpuError> {
        if let Some((_, _, ptr, have)) = self.staging
            && have >= bytes
        {
            return Ok(ptr);
        }
        self.free_staging();
        use vk::MemoryPropertyFlags as M;
        let (buf, mem, _) = self.gpu.buffer(
            bytes,
            vk::BufferUsageFlags::TRANSFER_SRC,
            &[M::HOST_VISIBLE | M::HOST_COHERENT],
        )?;
        // SAFETY: host-visible, coherent memory of this buffer, mapped for its life.
        let ptr = unsafe {
            self.gpu
                .device
                .map_memory(mem, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())
                .map_err(vk_err("vkMapMemory"))?
        }
        .cast::<u8>();
        self.staging = Some((buf, mem, ptr, bytes));
        Ok(ptr)
    }

    fn free_staging(&mut self) {
        if let Some((buf, mem, _, _)) = self.staging.take() {
            let d = &self.gpu.device;
            // SAFETY: the fence was waited before any reuse; this module's objects.
            unsafe {
                let _ = d.wait_for_fences(&[self.fence], true, u64::MAX);
                d.unmap_memory(mem);
                d.destroy_buffer(buf, None);
                d.free_memory(mem, None);
            }
        }
    }

    /// Shows a `w x h` frame whose pixels `fill` writes (4 bytes a pixel, row 0 at the top, in
    /// [`Presenter::byte_order`]) into the staging buffer.
    pub fn present(
        &mut self,
        w: u32,
        h: u32,
        fill: impl FnOnce(&mut [u8]),
    ) -> Result<Presented, GpuError> {
        if self.stale {
            self.rebuild()?;
        }
        if self.extent == (0, 0) {
            return Ok(Presented::Minimised);
        }
        if self.extent != (w, h) {
            return Ok(Presented::Skipped);
        }
        let bytes = 4 * u64::from(w) * u64::from(h);
        let ptr = self.staging(bytes)?;
        let gpu = self.gpu.clone();
        let d = &gpu.device;
        // SAFETY: the fence orders reuse of the staging buffer and command buffer.
        unsafe {
            d.wait_for_fences(&[self.fence], true, u64::MAX)
                .map_err(vk_err("vkWaitForFences"))?;
        }
        // SAFETY: `bytes` of mapped memory, not in use by the device (fence waited).
        fill(unsafe { std::slice::from_raw_parts_mut(ptr, bytes as usize) });
        let fns = fns(&gpu)?;
        // SAFETY: valid swapchain and semaphore; nothing waits on `acquired` (its last wait,
        // in the previous submission, finished with the fence).
        let index = match unsafe {
            fns.swapchain.acquire_next_image(
                self.swapchain,
                u64::MAX,
                self.acquired,
                vk::Fence::null(),
            )
        } {
            Ok((i, suboptimal)) => {
                self.stale |= suboptimal;
                i
            }
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                self.stale = true;
                return Ok(Presented::Skipped);
            }
            Err(code) => {
                return Err(GpuError::Vk {
                    what: "vkAcquireNextImageKHR",
                    code,
                });
            }
        };
        let (image, done) = (self.images[index as usize], self.done[index as usize]);
        let cb = self.cb;
        let Some((staging, _, _, _)) = self.staging else {
            return Err(GpuError::NoDevice);
        };
        let colour = vk::ImageAspectFlags::COLOR;
        // SAFETY: the command buffer is free (fence waited); the barriers order the copy
        // after the acquire and the present after the copy.
        unsafe {
            d.reset_fences(&[self.fence])
                .map_err(vk_err("vkResetFences"))?;
            begin_one_time(d, cb)?;
            let to_dst = [transition(
                image,
                colour,
                ImageUse::DISCARD_ACQUIRED,
                ImageUse::COPY_DST,
            )];
            d.cmd_pipeline_barrier2(
                cb,
                &vk::DependencyInfo::default().image_memory_barriers(&to_dst),
            );
            let region = vk::BufferImageCopy::default()
                .image_subresource(
                    vk::ImageSubresourceLayers::default()
                        .aspect_mask(colour)
                        .layer_count(1),
                )
                .image_extent(vk::Extent3D {
                    width: w,
                    height: h,
                    depth: 1,
                });
            d.cmd_copy_buffer_to_image(
                cb,
                staging,
                image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[region],
            );
            let to_present = [transition(
                image,
                colour,
                ImageUse::COPY_DST,
                ImageUse::PRESENT,
            )];
            d.cmd_pipeline_barrier2(
                cb,
                &vk::DependencyInfo::default().image_memory_barriers(&to_present),
            );
            d.end_command_buffer(cb)
                .map_err(vk_err("vkEndCommandBuffer"))?;
            let waits = [vk::SemaphoreSubmitInfo::default()
                .semaphore(self.acquired)
                .stage_mask(vk::PipelineStageFlags2::COPY)];
            // Signalled after everything, the layout change to PRESENT_SRC included.
            let signals = [vk::SemaphoreSubmitInfo::default()
                .semaphore(done)
                .stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)];
            let cbs = [vk::CommandBufferSubmitInfo::default().command_buffer(cb)];
            let submit = vk::SubmitInfo2::default()
                .wait_semaphore_infos(&waits)
                .command_buffer_infos(&cbs)
                .signal_semaphore_infos(&signals);
            d.queue_submit2(self.gpu.queue, &[submit], self.fence)
                .map_err(vk_err("vkQueueSubmit2"))?;
            let swapchains = [self.swapchain];
            let indices = [index];
            let wait = [done];
            let info = vk::PresentInfoKHR::default()
                .wait_semaphores(&wait)
                .swapchains(&swapchains)
                .image_indices(&indices);
            match fns.swapchain.queue_present(self.gpu.queue, &info) {
                Ok(suboptimal) => self.stale |= suboptimal,
                Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => self.stale = true,
                Err(code) => {
                    return Err(GpuError::Vk {
                        what: "vkQueuePresentKHR",
                        code,
                    });
                }
            }
        }
        Ok(Presented::Shown)
    }
}

impl Drop for Presenter {
    fn drop(&mut self) {
        self.free_staging();
        self.destroy_swapchain();
        let d = &self.gpu.device;
        // SAFETY: idle (destroy_swapchain waited for the queue); this module's objects.
        unsafe {
            d.destroy_semaphore(self.acquired, None);
            d.destroy_fence(self.fence, None);
            d.free_command_buffers(self.gpu.pool, &[self.cb]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pipeline_is_never_throttled_unless_vsync_asks() {
        use vk::PresentModeKHR as P;
        assert_eq!(
            choose_present_mode(&[P::FIFO, P::MAILBOX, P::IMMEDIATE], false),
            PresentMode::Immediate
        );
        assert_eq!(
            choose_present_mode(&[P::FIFO, P::MAILBOX], false),
            PresentMode::Mailbox
        );
        assert_eq!(choose_present_mode(&[P::FIFO], false), PresentMode::Fifo);
        assert_eq!(
            choose_present_mode(&[P::FIFO, P::IMMEDIATE], true),
            PresentMode::Fifo
        );
    }
}
