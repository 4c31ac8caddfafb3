//! Per-frame resources: two slots alternate, each with its attachments, host-visible
//! readback buffers, command buffer, fence and pass 2's descriptor set, so that a submission
//! never waits for the previous frame's buffers to be read.

use ash::vk;

use crate::device::{Gpu, GpuError, command_buffer_and_fence, vk_err};
use crate::distance::pipelines::Pipelines;

pub(super) struct Img {
    pub(super) image: vk::Image,
    pub(super) mem: vk::DeviceMemory,
    pub(super) view: vk::ImageView,
}

pub(super) struct Readback {
    pub(super) buf: vk::Buffer,
    pub(super) mem: vk::DeviceMemory,
    pub(super) ptr: *const u8,
    pub(super) coherent: bool,
    pub(super) bytes: u64,
}

/// The surface image's own mapping, where it is linear in host-visible memory (CPU
/// implementations): the host reads pass 1's texels there, without a copy.
pub(super) struct HostImage {
    pub(super) ptr: *const u8,
    pub(super) coherent: bool,
}

/// One frame's resources: attachments, readback buffers, command buffer, fence, descriptors.
pub(super) struct Slot {
    pub(super) depth: Img,
    pub(super) facing: Img,
    /// Set when `facing` is linear and mapped (rows packed: `16 * width` bytes a row).
    pub(super) facing_host: Option<HostImage>,
    pub(super) dist: Img,
    pub(super) read_dist: Readback,
    pub(super) read_depth: Readback,
    pub(super) read_facing: Readback,
    pub(super) cb: vk::CommandBuffer,
    pub(super) fence: vk::Fence,
    pub(super) set: vk::DescriptorSet,
}

/// A submitted frame: on the device in a slot, or answered on the CPU (eye inside).
pub(super) enum Pending {
    Inside,
    Device {
        slot: usize,
        n: usize,
        triangles: usize,
        single: bool,
        /// Pass 2 runs on the host in `collect`.
        host_pass2: bool,
        /// ... reading the surface image through its own mapping (no copy).
        surface_mapped: bool,
        t0: std::time::Instant,
    },
}

impl Readback {
    /// The first `n` floats of the buffer (written by a copy whose fence the caller waited
    /// for), made visible to the host.
    pub(super) fn floats(&self, d: &ash::Device, n: usize) -> Result<&[f32], GpuError> {
        assert!(
            4 * n as u64 <= self.bytes,
            "readback larger than its buffer"
        );
        if !self.coherent {
            let range = vk::MappedMemoryRange::default()
                .memory(self.mem)
                .size(vk::WHOLE_SIZE);
            // SAFETY: mapped memory of this module.
            unsafe { d.invalidate_mapped_memory_ranges(&[range]) }
                .map_err(vk_err("vkInvalidateMappedMemoryRanges"))?;
        }
        // SAFETY: the buffer holds `n` f32 written by the copy the fence waited for, mapped
        // for the buffer's life (which the borrow of `self` bounds); the mapping is aligned
        // for f32 (Vulkan maps at least 64-byte aligned).
        Ok(unsafe { std::slice::from_raw_parts(self.ptr.cast::<f32>(), n) })
    }

    /// Copies the first `dst.len()` floats of the buffer into `dst` (as [`Readback::floats`]).
    pub(super) fn read_into(&self, d: &ash::Device, dst: &mut [f32]) -> Result<(), GpuError> {
        dst.copy_from_slice(self.floats(d, dst.len())?);
        Ok(())
    }
}

impl Slot {
    /// A slot for a `w x h` viewport; with `linear_surface`, its surface image is linear in
    /// host-visible memory and mapped where the device allows it (else as usual).
    pub(super) fn new(
        gpu: &Gpu,
        pipes: &Pipelines,
        w: u32,
        h: u32,
        linear_surface: bool,
    ) -> Result<Slot, GpuError> {
        use vk::ImageUsageFlags as U;
        let depth = image(
            gpu,
            w,
            h,
            vk::Format::D32_SFLOAT,
            U::DEPTH_STENCIL_ATTACHMENT | U::TRANSFER_SRC,
            vk::ImageAspectFlags::DEPTH,
        )?;
        let surface_usage = U::COLOR_ATTACHMENT | U::SAMPLED | U::TRANSFER_SRC;
        let linear = if linear_surface {
            linear_host_image(gpu, w, h, vk::Format::R32G32B32A32_SFLOAT, surface_usage)?
        } else {
            None
        };
        let (facing, facing_host) = match linear {
            Some((img, host)) => (img, Some(host)),
            None => (
                image(
                    gpu,
                    w,
                    h,
                    vk::Format::R32G32B32A32_SFLOAT,
                    surface_usage,
                    vk::ImageAspectFlags::COLOR,
                )?,
                None,
            ),
        };
        let dist = image(
            gpu,
            w,
            h,
            vk::Format::R32_SFLOAT,
            U::COLOR_ATTACHMENT | U::TRANSFER_SRC,
            vk::ImageAspectFlags::COLOR,
        )?;
        let bytes = 4 * u64::from(w) * u64::from(h);
        // The surface image is RGBA32F: four times the bytes.
        let (read_dist, read_depth, read_facing) = (
            readback(gpu, bytes)?,
            readback(gpu, bytes)?,
            readback(gpu, 4 * bytes)?,
        );
        let d = &gpu.device;
        let (cb, fence) = command_buffer_and_fence(gpu)?;
        // SAFETY: valid pool and layouts; freed with the slot.
        let set = unsafe {
            let layouts = [pipes.dist_set_layout];
            let set = d
                .allocate_descriptor_sets(
                    &vk::DescriptorSetAllocateInfo::default()
                        .descriptor_pool(pipes.desc_pool)
                        .set_layouts(&layouts),
                )
                .map_err(vk_err("vkAllocateDescriptorSets"))?[0];
            let facing_info = [vk::DescriptorImageInfo::default()
                .image_view(facing.view)
                .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)];
            let sampler_info = [vk::DescriptorImageInfo::default().sampler(pipes.sampler)];
            let writes = [
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(1)
                    .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                    .image_info(&facing_info),
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(2)
                    .descriptor_type(vk::DescriptorType::SAMPLER)
                    .image_info(&sampler_info),
            ];
            d.update_descriptor_sets(&writes, &[]);
            set
        };
        Ok(Slot {
            depth,
            facing,
            facing_host,
            dist,
            read_dist,
            read_depth,
            read_facing,
            cb,
            fence,
            set,
        })
    }

    /// The first `4 * n` floats of pass 1's surface image through its own mapping, when it has
    /// one (`facing_host`), made visible to the host; the caller waited for the fence of a
    /// frame that left the image in the host-read use.
    pub(super) fn mapped_surface(
        &self,
        d: &ash::Device,
        n: usize,
    ) -> Result<Option<&[f32]>, GpuError> {
        let Some(host) = &self.facing_host else {
            return Ok(None);
        };
        if !host.coherent {
            let range = vk::MappedMemoryRange::default()
                .memory(self.facing.mem)
                .size(vk::WHOLE_SIZE);
            // SAFETY: mapped memory of this slot.
            unsafe { d.invalidate_mapped_memory_ranges(&[range]) }
                .map_err(vk_err("vkInvalidateMappedMemoryRanges"))?;
        }
        // SAFETY: the image is `n` texels of 16 bytes, rows packed from offset 0 (checked when
        // it was made), mapped for the slot's life, which the borrow of `self` bounds.
        Ok(Some(unsafe {
            std::slice::from_raw_parts(host.ptr.cast::<f32>(), 4 * n)
        }))
    }

    /// Destroys the slot's objects.
    ///
    /// # Safety
    /// The device is idle; `pipes` is the set the slot's descriptor set came from.
    pub(super) unsafe fn destroy(self, gpu: &Gpu, pipes: &Pipelines) {
        let d = &gpu.device;
        // SAFETY: as the caller promises; every handle belongs to this slot.
        unsafe {
            for img in [self.depth, self.facing, self.dist] {
                d.destroy_image_view(img.view, None);
                d.destroy_image(img.image, None);
                d.free_memory(img.mem, None);
            }
            for r in [self.read_dist, self.read_depth, self.read_facing] {
                d.unmap_memory(r.mem);
                d.destroy_buffer(r.buf, None);
                d.free_memory(r.mem, None);
            }
            d.free_command_buffers(gpu.pool, &[self.cb]);
            d.destroy_fence(self.fence, None);
            let _ = d.free_descriptor_sets(pipes.desc_pool, &[self.set]);
        }
    }
}

/// A one-level, one-layer 2D image of `w x h` `format` texels for `usage`, laid out by
/// `tiling`, its contents undefined at first.
fn image_info(
    w: u32,
    h: u32,
    format: vk::Format,
    usage: vk::ImageUsageFlags,
    tiling: vk::ImageTiling,
) -> vk::ImageCreateInfo<'static> {
    vk::ImageCreateInfo::default()
        .image_type(vk::ImageType::TYPE_2D)
        .format(format)
        .extent(vk::Extent3D {
            width: w,
            height: h,
            depth: 1,
        })
        .mip_levels(1)
        .array_layers(1)
        .samples(vk::SampleCountFlags::TYPE_1)
        .tiling(tiling)
        .usage(usage)
        .initial_layout(vk::ImageLayout::UNDEFINED)
}

/// The view of all of `image` (one level, one layer) as `format`, `aspect`.
fn view_info(
    image: vk::Image,
    format: vk::Format,
    aspect: vk::ImageAspectFlags,
) -> vk::ImageViewCreateInfo<'static> {
    vk::ImageViewCreateInfo::default()
        .image(image)
        .view_type(vk::ImageViewType::TYPE_2D)
        .format(format)
        .subresource_range(
            vk::ImageSubresourceRange::default()
                .aspect_mask(aspect)
                .level_count(1)
                .layer_count(1),
        )
}

pub(super) fn image(
    gpu: &Gpu,
    w: u32,
    h: u32,
    format: vk::Format,
    usage: vk::ImageUsageFlags,
    aspect: vk::ImageAspectFlags,
) -> Result<Img, GpuError> {
    let d = &gpu.device;
    let info = image_info(w, h, format, usage, vk::ImageTiling::OPTIMAL);
    // SAFETY: valid device and create infos; the caller destroys the result.
    unsafe {
        let image = d
            .create_image(&info, None)
            .map_err(vk_err("vkCreateImage"))?;
        let req = d.get_image_memory_requirements(image);
        let ty = gpu
            .memory_type(req.memory_type_bits, vk::MemoryPropertyFlags::DEVICE_LOCAL)
            .or_else(|| gpu.memory_type(req.memory_type_bits, vk::MemoryPropertyFlags::empty()))
            .ok_or(GpuError::Missing {
                device: gpu.name().to_string(),
                what: "memory for an image",
            })?;
        let mem = d
            .allocate_memory(
                &vk::MemoryAllocateInfo::default()
                    .allocation_size(req.size)
                    .memory_type_index(ty),
                None,
            )
            .map_err(vk_err("vkAllocateMemory"))?;
        d.bind_image_memory(image, mem, 0)
            .map_err(vk_err("vkBindImageMemory"))?;
        let view = d
            .create_image_view(&view_info(image, format, aspect), None)
            .map_err(vk_err("vkCreateImageView"))?;
        Ok(Img { image, mem, view })
    }
}

/// A `w x h` colour image of `format` (16 bytes a texel), linear in host-visible memory,
/// mapped, whose rows are packed (`16 * w` bytes apart from offset 0): `None` where the
/// device's linear tiling lacks `usage`'s features or lays the rows out otherwise.
fn linear_host_image(
    gpu: &Gpu,
    w: u32,
    h: u32,
    format: vk::Format,
    usage: vk::ImageUsageFlags,
) -> Result<Option<(Img, HostImage)>, GpuError> {
    use vk::FormatFeatureFlags as F;
    use vk::MemoryPropertyFlags as M;
    let d = &gpu.device;
    // SAFETY: valid instance and physical device.
    let features = unsafe {
        gpu.instance
            .get_physical_device_format_properties(gpu.physical, format)
            .linear_tiling_features
    };
    if !features.contains(F::COLOR_ATTACHMENT | F::SAMPLED_IMAGE | F::TRANSFER_SRC) {
        return Ok(None);
    }
    let info = image_info(w, h, format, usage, vk::ImageTiling::LINEAR);
    // SAFETY: valid device and create infos; every object is destroyed on the way out unless
    // returned.
    unsafe {
        let image = d
            .create_image(&info, None)
            .map_err(vk_err("vkCreateImage"))?;
        let layout = d.get_image_subresource_layout(
            image,
            vk::ImageSubresource {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                array_layer: 0,
            },
        );
        let req = d.get_image_memory_requirements(image);
        let ty = gpu
            .memory_type(req.memory_type_bits, M::HOST_VISIBLE | M::HOST_COHERENT)
            .map(|t| (t, true))
            .or_else(|| {
                gpu.memory_type(req.memory_type_bits, M::HOST_VISIBLE)
                    .map(|t| (t, false))
            });
        let (Some((ty, coherent)), true, 0) =
            (ty, layout.row_pitch == 16 * u64::from(w), layout.offset)
        else {
            d.destroy_image(image, None);
            return Ok(None);
        };
        let mem = match d.allocate_memory(
            &vk::MemoryAllocateInfo::default()
                .allocation_size(req.size)
                .memory_type_index(ty),
            None,
        ) {
            Ok(m) => m,
            Err(e) => {
                d.destroy_image(image, None);
                return Err(vk_err("vkAllocateMemory")(e));
            }
        };
        let mapped = d
            .bind_image_memory(image, mem, 0)
            .and_then(|()| d.map_memory(mem, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty()));
        let ptr = match mapped {
            Ok(p) => p,
            Err(e) => {
                d.destroy_image(image, None);
                d.free_memory(mem, None);
                return Err(vk_err("vkMapMemory")(e));
            }
        };
        let view = match d
            .create_image_view(&view_info(image, format, vk::ImageAspectFlags::COLOR), None)
        {
            Ok(v) => v,
            Err(e) => {
                d.destroy_image(image, None);
                d.free_memory(mem, None);
                return Err(vk_err("vkCreateImageView")(e));
            }
        };
        Ok(Some((
            Img { image, mem, view },
            HostImage {
                ptr: ptr.cast::<u8>(),
                coherent,
            },
        )))
    }
}

pub(super) fn readback(gpu: &Gpu, bytes: u64) -> Result<Readback, GpuError> {
    use vk::MemoryPropertyFlags as M;
    let (buf, mem, flags) = gpu.buffer(
        bytes,
        vk::BufferUsageFlags::TRANSFER_DST,
        &[
            M::HOST_VISIBLE | M::HOST_COHERENT | M::HOST_CACHED,
            M::HOST_VISIBLE | M::HOST_CACHED,
            M::HOST_VISIBLE | M::HOST_COHERENT,
        ],
    )?;
    // SAFETY: host-visible memory, mapped for the buffer's life.
    let ptr = unsafe {
        gpu.device
            .map_memory(mem, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())
            .map_err(vk_err("vkMapMemory"))?
    };
    Ok(Readback {
        buf,
        mem,
        ptr: ptr.cast::<u8>(),
        coherent: flags.contains(M::HOST_COHERENT),
        bytes,
    })
}
