//! The two-pass distance buffer (paper section 6.3): pass 1 rasterizes a bounding mesh, depth
//! only (reverse-Z, float32 depth, infinite far plane by default; depth clamping instead of
//! near-plane clipping) plus a facing flag; pass 2, a full-screen triangle, turns depth into
//! the distance along each pixel's ray less the margin, into an R32F image, which is copied
//! into a host-visible buffer and read back. Two sets of per-frame resources alternate.

use ash::vk;
use glam::DVec3;
use hc_cast::{BoundLevel, Camera, DistanceBuffer, INSIDE};
use hc_field::MaxPyramid;

use crate::device::{Gpu, GpuError, vk_err};
use crate::mesh::BoundMesh;
use crate::twin::{DepthMode, DistancePush, clip_from_mesh};

/// The safety margin subtracted from a rasterized distance: `rel * t + abs + quad * t^2`.
///
/// Derivation (f32 everywhere on the device; `u = 2^-24`, the unit roundoff):
/// - the entry of a ray into the mesh's triangles, computed exactly, is what the `cpu` source
///   computes; its own rounding is covered by the `cpu` margin `1e-5 t + 0.01 cell`, kept;
/// - vertex positions are stored relative to the mesh's origin, rounded once: `|dp| <= u R`
///   with `R` the largest coordinate magnitude of the mesh;
/// - `clip = clip_from_mesh * p` sums four products of magnitude up to `R + E` (`E` the eye's
///   distance from the origin, which the matrix's translation carries): view depth is off by
///   at most about `4 u (R + E)`, absolute;
/// - the rasterizer interpolates `z/w` over the triangle in f32 and stores it in D32_SFLOAT:
///   a few `u` relative to the depth (reverse-Z keeps the relative precision of a float at
///   every distance, since `depth = near / z`); inverting (one division) and scaling by the
///   ray's length add three more roundings: `8 u` relative in all, rounded up to `16 u`;
/// - Eq. 1 stores `far (z - near) / (z (far - near))`: near 1 a step of `u` in depth is a step
///   of `u z^2 / near` in `z`. The stored depth is off by the same few `u` as above (the
///   vertex's `z/w` rounded once, the rasterizer's plane evaluation near 1 a few more), so its
///   margin needs `quad = 16 u / near`, the same 16-`u` budget — the precision loss the paper's
///   conversion suffers, measured by `bench`. (A budget of 4 `u` was tried first: `bench`
///   found 65 pixels past their hit at far/near 1e7 on the Puget Sound DEM, grazing surfaces
///   11 km away starting 60 m late, about 4.5 `u` of depth.)
///
/// Sum: `rel = 1e-5 + 16 u`, `abs = 0.01 cell + 8 u (R + E)` (twice the estimate), and `quad`
/// as above for Eq. 1, 0 for reverse-Z; `margin_scale` multiplies all three. Tested at far /
/// near ratios up to 1e7 (`tests/precision.rs`, on a generated terrain and the Puget Sound
/// DEM).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margin {
    /// Relative to the distance.
    pub rel: f32,
    /// Absolute (world units).
    pub abs: f32,
    /// Quadratic in the distance (Eq. 1 only).
    pub quad: f32,
}

const U: f64 = 1.0 / 16_777_216.0;

impl Margin {
    /// The derived margin for a field of cell size `cell`, a mesh whose coordinates reach
    /// `r_mesh`, an eye `e_eye` from the mesh's origin, depth `mode`, times `scale` (>= 1).
    pub fn derive(cell: f64, r_mesh: f64, e_eye: f64, mode: DepthMode, scale: f64) -> Margin {
        let s = scale.max(1.0);
        let quad = match mode {
            DepthMode::ReverseZ { .. } => 0.0,
            DepthMode::Eq1 { near, .. } => 16.0 * U / near,
        };
        Margin {
            rel: (s * (1e-5 + 16.0 * U)) as f32,
            abs: (s * (0.01 * cell + 8.0 * U * (r_mesh + e_eye))) as f32,
            quad: (s * quad) as f32,
        }
    }
}

/// A mesh resident on the device.
struct MeshGpu {
    vertices: (vk::Buffer, vk::DeviceMemory),
    indices: (vk::Buffer, vk::DeviceMemory),
    count: u32,
    origin: DVec3,
    radius: f64,
    triangles: usize,
    bytes: usize,
}

struct Img {
    image: vk::Image,
    mem: vk::DeviceMemory,
    view: vk::ImageView,
}

struct Readback {
    buf: vk::Buffer,
    mem: vk::DeviceMemory,
    ptr: *const u8,
    coherent: bool,
    bytes: u64,
}

/// One frame's resources: attachments, readback buffers, command buffer, fence, descriptors.
struct Slot {
    depth: Img,
    facing: Img,
    dist: Img,
    read_dist: Readback,
    read_depth: Readback,
    read_facing: Readback,
    cb: vk::CommandBuffer,
    fence: vk::Fence,
    set: vk::DescriptorSet,
}

/// A submitted frame: on the device in a slot, or answered on the CPU (eye inside).
enum Pending {
    Inside,
    Device {
        slot: usize,
        n: usize,
        triangles: usize,
        single: bool,
        t0: std::time::Instant,
    },
}

/// What one frame of the module did, for benchmarks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameTiming {
    /// Triangles drawn.
    pub triangles: usize,
    /// From the start of recording to the fence (recording, submission, the device's work,
    /// and whatever the thread did between `submit` and `collect`), milliseconds.
    pub gpu_ms: f64,
    /// Copying the mapped readback buffer into the distance buffer, milliseconds.
    pub readback_ms: f64,
}

/// The GPU module as a distance source: bounding meshes resident by level, the two passes,
/// the readback.
pub struct VulkanDistance<'a> {
    meshes: Vec<Option<MeshGpu>>,
    pyramid: &'a MaxPyramid,
    /// The levels as the `cpu` source sees them: the eye-inside test.
    bounds: Vec<Option<BoundLevel<'a>>>,
    cell: f64,
    h_min: f32,
    mode: DepthMode,
    margin_scale: f64,
    depth_layout: vk::PipelineLayout,
    depth_pipes: [vk::Pipeline; 2],
    single_pipes: [vk::Pipeline; 2],
    variant: Variant,
    dist_set_layout: vk::DescriptorSetLayout,
    dist_layout: vk::PipelineLayout,
    dist_pipe: vk::Pipeline,
    sampler: vk::Sampler,
    desc_pool: vk::DescriptorPool,
    slots: Vec<Slot>,
    size: (u32, u32),
    frame: u64,
    /// Also read back depth and facing (for the CPU twins' tests).
    capture: bool,
    /// The last frame's depth and surface (facing, dz/dx, dz/dy, 0) images, when capturing.
    pub captured: (Vec<f32>, Vec<[f32; 4]>),
    /// The last frame's push constants of pass 2.
    pub last_push: DistancePush,
    /// The last frame's `clip_from_mesh` (pass 1's push constant) and mesh origin.
    pub last_clip: (glam::Mat4, DVec3),
    /// The last frame's cost.
    pub last: FrameTiming,
    /// A submitted frame not yet collected.
    pending: Option<Pending>,
    gpu: std::sync::Arc<Gpu>,
}

fn spv(bytes: &[u8]) -> Result<Vec<u32>, GpuError> {
    ash::util::read_spv(&mut std::io::Cursor::new(bytes)).map_err(|_| GpuError::Vk {
        what: "reading built-in SPIR-V",
        code: vk::Result::ERROR_INVALID_SHADER_NV,
    })
}

const BOUND_VERT: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/bound.vert.spv"));
const BOUND_FRAG: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/bound.frag.spv"));
const FULLSCREEN_VERT: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/fullscreen.vert.spv"));
const DISTANCE_FRAG: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/distance.frag.spv"));
const BOUND_DISTANCE_FRAG: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/bound_distance.frag.spv"));

/// How the distance buffer is made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// Depth (and facing, gradient) in pass 1, distance from a 3x3 neighbourhood in pass 2:
    /// the default, conservative at silhouettes.
    TwoPass,
    /// Paper section 6.3.3: the mesh's fragment shader writes the distance; one pass, no
    /// neighbourhood (no silhouette guard), for comparison.
    SinglePass,
}

impl<'a> VulkanDistance<'a> {
    /// The module on `gpu` (shared: several modules may use one device) for a field with cell `cell` and lowest height `h_min`, with the
    /// levels of `pyramid` (meshes are built and uploaded on first use, then stay resident).
    pub fn new(
        gpu: std::sync::Arc<Gpu>,
        pyramid: &'a MaxPyramid,
        cell: f64,
        h_min: f32,
        mode: DepthMode,
        margin_scale: f64,
    ) -> Result<Self, GpuError> {
        let d = &gpu.device;
        // SAFETY: valid device; every object is destroyed in Drop (or here on error through
        // the partially built value's Drop).
        unsafe {
            let module = |code: &[u8]| -> Result<vk::ShaderModule, GpuError> {
                let words = spv(code)?;
                d.create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None)
                    .map_err(vk_err("vkCreateShaderModule"))
            };
            let (bv, bf, fv, df, sf) = (
                module(BOUND_VERT)?,
                module(BOUND_FRAG)?,
                module(FULLSCREEN_VERT)?,
                module(DISTANCE_FRAG)?,
                module(BOUND_DISTANCE_FRAG)?,
            );
            // clip_from_mesh (64 bytes, vertex) then, for the single-pass fragment shader,
            // distance.frag's constants (64 bytes): one range for both stages.
            let ranges = [vk::PushConstantRange::default()
                .stage_flags(vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT)
                .size(128)];
            let depth_layout = d
                .create_pipeline_layout(
                    &vk::PipelineLayoutCreateInfo::default().push_constant_ranges(&ranges),
                    None,
                )
                .map_err(vk_err("vkCreatePipelineLayout"))?;
            let bindings = [
                vk::DescriptorSetLayoutBinding::default()
                    .binding(0)
                    .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::FRAGMENT),
                vk::DescriptorSetLayoutBinding::default()
                    .binding(1)
                    .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::FRAGMENT),
                vk::DescriptorSetLayoutBinding::default()
                    .binding(2)
                    .descriptor_type(vk::DescriptorType::SAMPLER)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::FRAGMENT),
            ];
            let dist_set_layout = d
                .create_descriptor_set_layout(
                    &vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings),
                    None,
                )
                .map_err(vk_err("vkCreateDescriptorSetLayout"))?;
            let set_layouts = [dist_set_layout];
            let franges = [vk::PushConstantRange::default()
                .stage_flags(vk::ShaderStageFlags::FRAGMENT)
                .size(64)];
            let dist_layout = d
                .create_pipeline_layout(
                    &vk::PipelineLayoutCreateInfo::default()
                        .set_layouts(&set_layouts)
                        .push_constant_ranges(&franges),
                    None,
                )
                .map_err(vk_err("vkCreatePipelineLayout"))?;
            let rgba = vk::Format::R32G32B32A32_SFLOAT;
            let r32 = vk::Format::R32_SFLOAT;
            let depth_pipes = [
                Self::depth_pipeline(d, depth_layout, bv, bf, vk::CompareOp::GREATER, rgba)?,
                Self::depth_pipeline(d, depth_layout, bv, bf, vk::CompareOp::LESS_OR_EQUAL, rgba)?,
            ];
            let single_pipes = [
                Self::depth_pipeline(d, depth_layout, bv, sf, vk::CompareOp::GREATER, r32)?,
                Self::depth_pipeline(d, depth_layout, bv, sf, vk::CompareOp::LESS_OR_EQUAL, r32)?,
            ];
            let dist_pipe = Self::dist_pipeline(d, dist_layout, fv, df)?;
            for m in [bv, bf, fv, df, sf] {
                d.destroy_shader_module(m, None);
            }
            let sampler = d
                .create_sampler(
                    &vk::SamplerCreateInfo::default()
                        .mag_filter(vk::Filter::NEAREST)
                        .min_filter(vk::Filter::NEAREST)
                        .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
                        .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE),
                    None,
                )
                .map_err(vk_err("vkCreateSampler"))?;
            let sizes = [
                vk::DescriptorPoolSize::default()
                    .ty(vk::DescriptorType::SAMPLED_IMAGE)
                    .descriptor_count(4),
                vk::DescriptorPoolSize::default()
                    .ty(vk::DescriptorType::SAMPLER)
                    .descriptor_count(2),
            ];
            let desc_pool = d
                .create_descriptor_pool(
                    &vk::DescriptorPoolCreateInfo::default()
                        .max_sets(2)
                        .pool_sizes(&sizes)
                        .flags(vk::DescriptorPoolCreateFlags::FREE_DESCRIPTOR_SET),
                    None,
                )
                .map_err(vk_err("vkCreateDescriptorPool"))?;
            Ok(VulkanDistance {
                meshes: (0..=pyramid.len()).map(|_| None).collect(),
                pyramid,
                bounds: (0..=pyramid.len()).map(|_| None).collect(),
                cell,
                h_min,
                mode,
                margin_scale,
                depth_layout,
                depth_pipes,
                single_pipes,
                variant: Variant::TwoPass,
                dist_set_layout,
                dist_layout,
                dist_pipe,
                sampler,
                desc_pool,
                slots: Vec::new(),
                size: (0, 0),
                frame: 0,
                capture: false,
                captured: (Vec::new(), Vec::new()),
                last_push: DistancePush::default(),
                last_clip: (glam::Mat4::IDENTITY, DVec3::ZERO),
                last: FrameTiming::default(),
                pending: None,
                gpu,
            })
        }
    }

    /// The device.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// Also read back each frame's depth and facing images (`captured`).
    pub fn set_capture(&mut self, on: bool) {
        self.capture = on;
    }

    /// Switches between the two-pass default and the single-pass variant.
    pub fn set_variant(&mut self, variant: Variant) {
        self.variant = variant;
    }

    /// Switches the depth mode (reverse-Z or Eq. 1).
    pub fn set_mode(&mut self, mode: DepthMode) {
        self.mode = mode;
    }

    /// Sets the multiplier (at least 1) of the derived margin from the next frame on.
    pub fn set_margin_scale(&mut self, scale: f64) {
        self.margin_scale = scale.max(1.0);
    }

    /// Triangles and bytes of level `level`'s mesh, uploading it if needed.
    pub fn mesh_size(&mut self, level: usize) -> Result<(usize, usize), GpuError> {
        let m = self.mesh(level)?;
        Ok((m.triangles, m.bytes))
    }

    unsafe fn depth_pipeline(
        d: &ash::Device,
        layout: vk::PipelineLayout,
        vs: vk::ShaderModule,
        fs: vk::ShaderModule,
        compare: vk::CompareOp,
        color_format: vk::Format,
    ) -> Result<vk::Pipeline, GpuError> {
        let stages = [
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(vs)
                .name(c"main"),
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(fs)
                .name(c"main"),
        ];
        let vb = [vk::VertexInputBindingDescription::default()
            .binding(0)
            .stride(12)
            .input_rate(vk::VertexInputRate::VERTEX)];
        let va = [vk::VertexInputAttributeDescription::default()
            .location(0)
            .binding(0)
            .format(vk::Format::R32G32B32_SFLOAT)
            .offset(0)];
        let vi = vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&vb)
            .vertex_attribute_descriptions(&va);
        // Depth clamping: geometry nearer than the near plane is kept (its depth clamped to
        // the near value, which pass 2 turns into a start at 0) instead of clipped away, which
        // would let the ray see past it.
        let rs = vk::PipelineRasterizationStateCreateInfo::default()
            .depth_clamp_enable(true)
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(vk::CullModeFlags::NONE)
            .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
            .line_width(1.0);
        let ds = vk::PipelineDepthStencilStateCreateInfo::default()
            .depth_test_enable(true)
            .depth_write_enable(true)
            .depth_compare_op(compare);
        // SAFETY: forwarded from the caller.
        unsafe {
            Self::pipeline(
                d,
                layout,
                &stages,
                &vi,
                &rs,
                Some(&ds),
                color_format,
                vk::Format::D32_SFLOAT,
            )
        }
    }

    unsafe fn dist_pipeline(
        d: &ash::Device,
        layout: vk::PipelineLayout,
        vs: vk::ShaderModule,
        fs: vk::ShaderModule,
    ) -> Result<vk::Pipeline, GpuError> {
        let stages = [
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(vs)
                .name(c"main"),
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(fs)
                .name(c"main"),
        ];
        let vi = vk::PipelineVertexInputStateCreateInfo::default();
        let rs = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(vk::CullModeFlags::NONE)
            .line_width(1.0);
        // SAFETY: forwarded from the caller.
        unsafe {
            Self::pipeline(
                d,
                layout,
                &stages,
                &vi,
                &rs,
                None,
                vk::Format::R32_SFLOAT,
                vk::Format::UNDEFINED,
            )
        }
    }

    #[allow(clippy::too_many_arguments)]
    unsafe fn pipeline(
        d: &ash::Device,
        layout: vk::PipelineLayout,
        stages: &[vk::PipelineShaderStageCreateInfo<'_>],
        vi: &vk::PipelineVertexInputStateCreateInfo<'_>,
        rs: &vk::PipelineRasterizationStateCreateInfo<'_>,
        ds: Option<&vk::PipelineDepthStencilStateCreateInfo<'_>>,
        color_format: vk::Format,
        depth_format: vk::Format,
    ) -> Result<vk::Pipeline, GpuError> {
        let ia = vk::PipelineInputAssemblyStateCreateInfo::default()
            .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
        let vp = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        let ms = vk::PipelineMultisampleStateCreateInfo::default()
            .rasterization_samples(vk::SampleCountFlags::TYPE_1);
        let blend = [vk::PipelineColorBlendAttachmentState::default()
            .color_write_mask(vk::ColorComponentFlags::RGBA)];
        let cb = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend);
        let dyn_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dy = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dyn_states);
        let formats = [color_format];
        let mut rendering = vk::PipelineRenderingCreateInfo::default()
            .color_attachment_formats(&formats)
            .depth_attachment_format(depth_format);
        let no_depth = vk::PipelineDepthStencilStateCreateInfo::default();
        let info = vk::GraphicsPipelineCreateInfo::default()
            .push_next(&mut rendering)
            .stages(stages)
            .vertex_input_state(vi)
            .input_assembly_state(&ia)
            .viewport_state(&vp)
            .rasterization_state(rs)
            .multisample_state(&ms)
            .depth_stencil_state(ds.unwrap_or(&no_depth))
            .color_blend_state(&cb)
            .dynamic_state(&dy)
            .layout(layout);
        // SAFETY: valid device and create info.
        let pipes =
            unsafe { d.create_graphics_pipelines(vk::PipelineCache::null(), &[info], None) }
                .map_err(|(_, code)| GpuError::Vk {
                    what: "vkCreateGraphicsPipelines",
                    code,
                })?;
        Ok(pipes[0])
    }

    /// Whether the eye is inside level `level`'s bounding volume (by the `cpu` source's test;
    /// `false` for a level the pyramid lacks, which `mesh` then reports).
    fn eye_inside(&mut self, cam: &Camera, level: usize) -> bool {
        let (pyramid, cell, h_min) = (self.pyramid, self.cell as f32, self.h_min);
        let Some(slot) = self.bounds.get_mut(level).filter(|_| level >= 1) else {
            return false;
        };
        if slot.is_none() {
            *slot = BoundLevel::new(pyramid, level, cell, h_min);
        }
        // Straight down: the entry is at 0 exactly when the eye is inside.
        slot.as_ref()
            .and_then(|b| b.entry(cam.eye.as_vec3(), glam::Vec3::NEG_Y))
            .is_some_and(|t| t <= 0.0)
    }

    /// Level `level`'s mesh, built and uploaded on first use.
    fn mesh(&mut self, level: usize) -> Result<&MeshGpu, GpuError> {
        let grid = level
            .checked_sub(1)
            .and_then(|k| self.pyramid.levels().get(k))
            .ok_or(GpuError::Missing {
                device: self.gpu.name().to_string(),
                what: "the requested pyramid level (the pack has fewer)",
            })?;
        if self.meshes[level].is_none() {
            let mesh = BoundMesh::from_level(grid, level, self.cell, self.h_min);
            let vbytes: Vec<u8> = mesh
                .vertices
                .iter()
                .flat_map(|v| v.iter().flat_map(|c| c.to_le_bytes()))
                .collect();
            let ibytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
            let vertices = self
                .gpu
                .upload(&vbytes, vk::BufferUsageFlags::VERTEX_BUFFER)?;
            let indices = match self.gpu.upload(&ibytes, vk::BufferUsageFlags::INDEX_BUFFER) {
                Ok(i) => i,
                Err(e) => {
                    // SAFETY: unused yet.
                    unsafe {
                        self.gpu.device.destroy_buffer(vertices.0, None);
                        self.gpu.device.free_memory(vertices.1, None);
                    }
                    return Err(e);
                }
            };
            let radius = mesh
                .vertices
                .iter()
                .map(|v| v.iter().fold(0.0f32, |a, c| a.max(c.abs())))
                .fold(0.0f32, f32::max);
            self.meshes[level] = Some(MeshGpu {
                vertices,
                indices,
                count: mesh.indices.len() as u32,
                origin: mesh.origin,
                radius: f64::from(radius),
                triangles: mesh.triangles(),
                bytes: mesh.bytes(),
            });
        }
        self.meshes[level].as_ref().ok_or(GpuError::NoDevice)
    }

    fn image(
        &self,
        w: u32,
        h: u32,
        format: vk::Format,
        usage: vk::ImageUsageFlags,
        aspect: vk::ImageAspectFlags,
    ) -> Result<Img, GpuError> {
        let d = &self.gpu.device;
        let info = vk::ImageCreateInfo::default()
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
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: valid device and create infos; the caller destroys the result.
        unsafe {
            let image = d
                .create_image(&info, None)
                .map_err(vk_err("vkCreateImage"))?;
            let req = d.get_image_memory_requirements(image);
            let ty = self
                .gpu
                .memory_type(req.memory_type_bits, vk::MemoryPropertyFlags::DEVICE_LOCAL)
                .or_else(|| {
                    self.gpu
                        .memory_type(req.memory_type_bits, vk::MemoryPropertyFlags::empty())
                })
                .ok_or(GpuError::Missing {
                    device: self.gpu.name().to_string(),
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
                .create_image_view(
                    &vk::ImageViewCreateInfo::default()
                        .image(image)
                        .view_type(vk::ImageViewType::TYPE_2D)
                        .format(format)
                        .subresource_range(
                            vk::ImageSubresourceRange::default()
                                .aspect_mask(aspect)
                                .level_count(1)
                                .layer_count(1),
                        ),
                    None,
                )
                .map_err(vk_err("vkCreateImageView"))?;
            Ok(Img { image, mem, view })
        }
    }

    fn readback(&self, bytes: u64) -> Result<Readback, GpuError> {
        use vk::MemoryPropertyFlags as M;
        let (buf, mem, flags) = self.gpu.buffer(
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
            self.gpu
                .device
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

    /// Makes the two slots fit a `w x h` viewport.
    fn ensure_size(&mut self, w: u32, h: u32) -> Result<(), GpuError> {
        if self.size == (w, h) && self.slots.len() == 2 {
            return Ok(());
        }
        self.destroy_slots();
        use vk::ImageUsageFlags as U;
        for _ in 0..2 {
            let depth = self.image(
                w,
                h,
                vk::Format::D32_SFLOAT,
                U::DEPTH_STENCIL_ATTACHMENT | U::SAMPLED | U::TRANSFER_SRC,
                vk::ImageAspectFlags::DEPTH,
            )?;
            let facing = self.image(
                w,
                h,
                vk::Format::R32G32B32A32_SFLOAT,
                U::COLOR_ATTACHMENT | U::SAMPLED | U::TRANSFER_SRC,
                vk::ImageAspectFlags::COLOR,
            )?;
            let dist = self.image(
                w,
                h,
                vk::Format::R32_SFLOAT,
                U::COLOR_ATTACHMENT | U::TRANSFER_SRC,
                vk::ImageAspectFlags::COLOR,
            )?;
            let bytes = 4 * u64::from(w) * u64::from(h);
            // The surface image is RGBA32F: four times the bytes.
            let (read_dist, read_depth, read_facing) = (
                self.readback(bytes)?,
                self.readback(bytes)?,
                self.readback(4 * bytes)?,
            );
            let d = &self.gpu.device;
            // SAFETY: valid pool and layouts; freed with the slot.
            let (cb, fence, set) = unsafe {
                let cb = d
                    .allocate_command_buffers(
                        &vk::CommandBufferAllocateInfo::default()
                            .command_pool(self.gpu.pool)
                            .level(vk::CommandBufferLevel::PRIMARY)
                            .command_buffer_count(1),
                    )
                    .map_err(vk_err("vkAllocateCommandBuffers"))?[0];
                let fence = d
                    .create_fence(
                        &vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED),
                        None,
                    )
                    .map_err(vk_err("vkCreateFence"))?;
                let layouts = [self.dist_set_layout];
                let set = d
                    .allocate_descriptor_sets(
                        &vk::DescriptorSetAllocateInfo::default()
                            .descriptor_pool(self.desc_pool)
                            .set_layouts(&layouts),
                    )
                    .map_err(vk_err("vkAllocateDescriptorSets"))?[0];
                let depth_info = [vk::DescriptorImageInfo::default()
                    .image_view(depth.view)
                    .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)];
                let facing_info = [vk::DescriptorImageInfo::default()
                    .image_view(facing.view)
                    .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)];
                let sampler_info = [vk::DescriptorImageInfo::default().sampler(self.sampler)];
                let writes = [
                    vk::WriteDescriptorSet::default()
                        .dst_set(set)
                        .dst_binding(0)
                        .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                        .image_info(&depth_info),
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
                (cb, fence, set)
            };
            self.slots.push(Slot {
                depth,
                facing,
                dist,
                read_dist,
                read_depth,
                read_facing,
                cb,
                fence,
                set,
            });
        }
        self.size = (w, h);
        Ok(())
    }

    fn destroy_slots(&mut self) {
        let d = &self.gpu.device;
        // SAFETY: waited idle; every handle belongs to this module.
        unsafe {
            let _ = d.device_wait_idle();
            for s in self.slots.drain(..) {
                for img in [s.depth, s.facing, s.dist] {
                    d.destroy_image_view(img.view, None);
                    d.destroy_image(img.image, None);
                    d.free_memory(img.mem, None);
                }
                for r in [s.read_dist, s.read_depth, s.read_facing] {
                    d.unmap_memory(r.mem);
                    d.destroy_buffer(r.buf, None);
                    d.free_memory(r.mem, None);
                }
                d.free_command_buffers(self.gpu.pool, &[s.cb]);
                d.destroy_fence(s.fence, None);
                let _ = d.free_descriptor_sets(self.desc_pool, &[s.set]);
            }
        }
        self.size = (0, 0);
    }

    /// Fills `out` (sized to `cam`'s viewport) from level `level`'s bounding mesh: [`submit`]
    /// then [`collect`].
    ///
    /// [`submit`]: VulkanDistance::submit
    /// [`collect`]: VulkanDistance::collect
    pub fn fill(
        &mut self,
        cam: &Camera,
        level: usize,
        out: &mut DistanceBuffer,
    ) -> Result<(), GpuError> {
        self.submit(cam, level)?;
        self.collect(out)
    }

    /// Records and submits the frame for `cam` from level `level`'s mesh, and returns without
    /// waiting: the device works while the calling thread does something else (the display
    /// stage, in the pipeline) until [`VulkanDistance::collect`]. The two slot sets alternate,
    /// so a submission never waits for the previous frame's buffers to be read.
    pub fn submit(&mut self, cam: &Camera, level: usize) -> Result<(), GpuError> {
        let (w, h) = (cam.width, cam.height);
        // An eye inside the closed volume starts every ray inside it. Known exactly on the CPU
        // (one cell's triangles under the eye), so the device is not asked: the triangles all
        // around the eye are the ones a rasterizer clips, where cracks could open.
        if self.eye_inside(cam, level) {
            self.pending = Some(Pending::Inside);
            return Ok(());
        }
        self.ensure_size(w, h)?;
        let (origin, radius, count, vbuf, ibuf, triangles) = {
            let m = self.mesh(level)?;
            (
                m.origin,
                m.radius,
                m.count,
                m.vertices.0,
                m.indices.0,
                m.triangles,
            )
        };
        let mode = self.mode;
        let margin = Margin::derive(
            self.cell,
            radius,
            (cam.eye - origin).length(),
            mode,
            self.margin_scale,
        );
        let clip = clip_from_mesh(cam, origin, mode);
        let mut push =
            DistancePush::new(cam, mode, margin.rel, margin.abs, self.gpu.subpixel_bits());
        push.margin[3] = margin.quad;
        self.last_push = push;
        self.last_clip = (clip, origin);
        let single = self.variant == Variant::SinglePass;
        let k = usize::from(matches!(mode, DepthMode::Eq1 { .. }));
        let clear = if k == 0 { 0.0 } else { 1.0 };
        let pipe = if single {
            self.single_pipes[k]
        } else {
            self.depth_pipes[k]
        };
        let slot_index = (self.frame % 2) as usize;
        let slot = &self.slots[slot_index];
        self.frame += 1;
        let d = &self.gpu.device;
        let t0 = std::time::Instant::now();
        // SAFETY: all handles are this module's; the fence orders reuse of the slot; barriers
        // order the passes, the copies and the host read.
        unsafe {
            d.wait_for_fences(&[slot.fence], true, u64::MAX)
                .map_err(vk_err("vkWaitForFences"))?;
            d.reset_fences(&[slot.fence])
                .map_err(vk_err("vkResetFences"))?;
            d.reset_command_buffer(slot.cb, vk::CommandBufferResetFlags::empty())
                .map_err(vk_err("vkResetCommandBuffer"))?;
            d.begin_command_buffer(
                slot.cb,
                &vk::CommandBufferBeginInfo::default()
                    .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )
            .map_err(vk_err("vkBeginCommandBuffer"))?;
            let cb = slot.cb;
            use vk::AccessFlags2 as A;
            use vk::ImageLayout as L;
            use vk::PipelineStageFlags2 as S;
            let colour = vk::ImageAspectFlags::COLOR;
            let depth_aspect = vk::ImageAspectFlags::DEPTH;
            let barrier = |image: vk::Image,
                           aspect: vk::ImageAspectFlags,
                           old: L,
                           new: L,
                           src: (S, A),
                           dst: (S, A)| {
                vk::ImageMemoryBarrier2::default()
                    .image(image)
                    .old_layout(old)
                    .new_layout(new)
                    .src_stage_mask(src.0)
                    .src_access_mask(src.1)
                    .dst_stage_mask(dst.0)
                    .dst_access_mask(dst.1)
                    .subresource_range(
                        vk::ImageSubresourceRange::default()
                            .aspect_mask(aspect)
                            .level_count(1)
                            .layer_count(1),
                    )
            };
            let depth_stages = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
            let before = [
                barrier(
                    slot.depth.image,
                    depth_aspect,
                    L::UNDEFINED,
                    L::DEPTH_ATTACHMENT_OPTIMAL,
                    (S::TOP_OF_PIPE, A::NONE),
                    (
                        depth_stages,
                        A::DEPTH_STENCIL_ATTACHMENT_WRITE | A::DEPTH_STENCIL_ATTACHMENT_READ,
                    ),
                ),
                barrier(
                    slot.facing.image,
                    colour,
                    L::UNDEFINED,
                    L::COLOR_ATTACHMENT_OPTIMAL,
                    (S::TOP_OF_PIPE, A::NONE),
                    (S::COLOR_ATTACHMENT_OUTPUT, A::COLOR_ATTACHMENT_WRITE),
                ),
                barrier(
                    slot.dist.image,
                    colour,
                    L::UNDEFINED,
                    L::COLOR_ATTACHMENT_OPTIMAL,
                    (S::TOP_OF_PIPE, A::NONE),
                    (S::COLOR_ATTACHMENT_OUTPUT, A::COLOR_ATTACHMENT_WRITE),
                ),
            ];
            d.cmd_pipeline_barrier2(
                cb,
                &vk::DependencyInfo::default().image_memory_barriers(&before),
            );
            let extent = vk::Extent2D {
                width: w,
                height: h,
            };
            let area = vk::Rect2D {
                offset: vk::Offset2D::default(),
                extent,
            };
            let viewport = vk::Viewport {
                x: 0.0,
                y: 0.0,
                width: w as f32,
                height: h as f32,
                min_depth: 0.0,
                max_depth: 1.0,
            };
            // Pass 1: the bounding mesh, depth and facing (single pass: depth and distance,
            // the distance image cleared to BYPASS).
            let (target, clear_colour) = if single {
                (slot.dist.view, [f32::INFINITY; 4])
            } else {
                (slot.facing.view, [0.0; 4])
            };
            let facing_att = [vk::RenderingAttachmentInfo::default()
                .image_view(target)
                .image_layout(L::COLOR_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue {
                    color: vk::ClearColorValue {
                        float32: clear_colour,
                    },
                })];
            let depth_att = vk::RenderingAttachmentInfo::default()
                .image_view(slot.depth.view)
                .image_layout(L::DEPTH_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue {
                    depth_stencil: vk::ClearDepthStencilValue {
                        depth: clear,
                        stencil: 0,
                    },
                });
            d.cmd_begin_rendering(
                cb,
                &vk::RenderingInfo::default()
                    .render_area(area)
                    .layer_count(1)
                    .color_attachments(&facing_att)
                    .depth_attachment(&depth_att),
            );
            d.cmd_set_viewport(cb, 0, &[viewport]);
            d.cmd_set_scissor(cb, 0, &[area]);
            d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, pipe);
            let mut m = [0u8; 128];
            for (k, v) in clip.to_cols_array().iter().enumerate() {
                m[4 * k..4 * k + 4].copy_from_slice(&v.to_le_bytes());
            }
            m[64..].copy_from_slice(&push.bytes());
            d.cmd_push_constants(
                cb,
                self.depth_layout,
                vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
                0,
                &m,
            );
            d.cmd_bind_vertex_buffers(cb, 0, &[vbuf], &[0]);
            d.cmd_bind_index_buffer(cb, ibuf, 0, vk::IndexType::UINT32);
            d.cmd_draw_indexed(cb, count, 1, 0, 0, 0);
            d.cmd_end_rendering(cb);
            if !single {
                let mid = [
                    barrier(
                        slot.depth.image,
                        depth_aspect,
                        L::DEPTH_ATTACHMENT_OPTIMAL,
                        L::SHADER_READ_ONLY_OPTIMAL,
                        (depth_stages, A::DEPTH_STENCIL_ATTACHMENT_WRITE),
                        (S::FRAGMENT_SHADER, A::SHADER_SAMPLED_READ),
                    ),
                    barrier(
                        slot.facing.image,
                        colour,
                        L::COLOR_ATTACHMENT_OPTIMAL,
                        L::SHADER_READ_ONLY_OPTIMAL,
                        (S::COLOR_ATTACHMENT_OUTPUT, A::COLOR_ATTACHMENT_WRITE),
                        (S::FRAGMENT_SHADER, A::SHADER_SAMPLED_READ),
                    ),
                ];
                d.cmd_pipeline_barrier2(
                    cb,
                    &vk::DependencyInfo::default().image_memory_barriers(&mid),
                );
                // Pass 2: depth to distance, full screen.
                let dist_att = [vk::RenderingAttachmentInfo::default()
                    .image_view(slot.dist.view)
                    .image_layout(L::COLOR_ATTACHMENT_OPTIMAL)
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
                d.cmd_bind_pipeline(cb, vk::PipelineBindPoint::GRAPHICS, self.dist_pipe);
                d.cmd_bind_descriptor_sets(
                    cb,
                    vk::PipelineBindPoint::GRAPHICS,
                    self.dist_layout,
                    0,
                    &[slot.set],
                    &[],
                );
                d.cmd_push_constants(
                    cb,
                    self.dist_layout,
                    vk::ShaderStageFlags::FRAGMENT,
                    0,
                    &push.bytes(),
                );
                d.cmd_draw(cb, 3, 1, 0, 0);
                d.cmd_end_rendering(cb);
            }
            // Copies into the host-visible buffers.
            // Barriers in a fixed array (no allocation per frame); the last two only when
            // capturing depth and surface.
            let to_copy = [
                barrier(
                    slot.dist.image,
                    colour,
                    L::COLOR_ATTACHMENT_OPTIMAL,
                    L::TRANSFER_SRC_OPTIMAL,
                    (S::COLOR_ATTACHMENT_OUTPUT, A::COLOR_ATTACHMENT_WRITE),
                    (S::COPY, A::TRANSFER_READ),
                ),
                barrier(
                    slot.depth.image,
                    depth_aspect,
                    L::SHADER_READ_ONLY_OPTIMAL,
                    L::TRANSFER_SRC_OPTIMAL,
                    (S::FRAGMENT_SHADER, A::SHADER_SAMPLED_READ),
                    (S::COPY, A::TRANSFER_READ),
                ),
                barrier(
                    slot.facing.image,
                    colour,
                    L::SHADER_READ_ONLY_OPTIMAL,
                    L::TRANSFER_SRC_OPTIMAL,
                    (S::FRAGMENT_SHADER, A::SHADER_SAMPLED_READ),
                    (S::COPY, A::TRANSFER_READ),
                ),
            ];
            // (The single pass captures nothing but the distance: it has no surface image.)
            let capture = self.capture && !single;
            let n_barriers = if capture { 3 } else { 1 };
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
            d.cmd_copy_image_to_buffer(
                cb,
                slot.dist.image,
                L::TRANSFER_SRC_OPTIMAL,
                slot.read_dist.buf,
                &[region(colour)],
            );
            if capture {
                d.cmd_copy_image_to_buffer(
                    cb,
                    slot.depth.image,
                    L::TRANSFER_SRC_OPTIMAL,
                    slot.read_depth.buf,
                    &[region(depth_aspect)],
                );
                d.cmd_copy_image_to_buffer(
                    cb,
                    slot.facing.image,
                    L::TRANSFER_SRC_OPTIMAL,
                    slot.read_facing.buf,
                    &[region(colour)],
                );
            }
            let host = [vk::MemoryBarrier2::default()
                .src_stage_mask(S::COPY)
                .src_access_mask(A::TRANSFER_WRITE)
                .dst_stage_mask(S::HOST)
                .dst_access_mask(A::HOST_READ)];
            d.cmd_pipeline_barrier2(cb, &vk::DependencyInfo::default().memory_barriers(&host));
            d.end_command_buffer(cb)
                .map_err(vk_err("vkEndCommandBuffer"))?;
            let cbs = [cb];
            let submit = vk::SubmitInfo::default().command_buffers(&cbs);
            d.queue_submit(self.gpu.queue, &[submit], slot.fence)
                .map_err(vk_err("vkQueueSubmit"))?;
        }
        self.pending = Some(Pending::Device {
            slot: slot_index,
            n: w as usize * h as usize,
            triangles,
            single,
            t0,
        });
        Ok(())
    }

    /// Waits for the submitted frame and reads its distance buffer into `out` (sized to the
    /// camera's viewport); an error if nothing was submitted.
    pub fn collect(&mut self, out: &mut DistanceBuffer) -> Result<(), GpuError> {
        let (slot_index, n, triangles, single, t0) = match self.pending.take() {
            None => {
                return Err(GpuError::Vk {
                    what: "collect without submit",
                    code: vk::Result::ERROR_UNKNOWN,
                });
            }
            Some(Pending::Inside) => {
                out.t.fill(INSIDE);
                self.last = FrameTiming::default();
                return Ok(());
            }
            Some(Pending::Device {
                slot,
                n,
                triangles,
                single,
                t0,
            }) => (slot, n, triangles, single, t0),
        };
        let slot = &self.slots[slot_index];
        let d = &self.gpu.device;
        // SAFETY: the fence belongs to this slot and was submitted with its work.
        unsafe {
            d.wait_for_fences(&[slot.fence], true, u64::MAX)
                .map_err(vk_err("vkWaitForFences"))?;
        }
        let t1 = std::time::Instant::now();
        let read_n = |r: &Readback, dst: &mut [f32]| -> Result<(), GpuError> {
            assert!(
                4 * dst.len() as u64 <= r.bytes,
                "readback larger than its buffer"
            );
            if !r.coherent {
                let range = vk::MappedMemoryRange::default()
                    .memory(r.mem)
                    .size(vk::WHOLE_SIZE);
                // SAFETY: mapped memory of this module.
                unsafe { d.invalidate_mapped_memory_ranges(&[range]) }
                    .map_err(vk_err("vkInvalidateMappedMemoryRanges"))?;
            }
            // SAFETY: the buffer holds `dst.len()` f32 written by the copy the fence waited
            // for; the mapping is aligned for f32 (Vulkan maps at least 64-byte aligned).
            let src = unsafe { std::slice::from_raw_parts(r.ptr.cast::<f32>(), dst.len()) };
            dst.copy_from_slice(src);
            Ok(())
        };
        let read = |r: &Readback, dst: &mut [f32]| {
            debug_assert_eq!(dst.len(), n);
            read_n(r, dst)
        };
        read(&slot.read_dist, &mut out.t)?;
        if self.capture && !single {
            let (mut dep, mut fac) = (vec![0f32; n], vec![0f32; 4 * n]);
            read(&slot.read_depth, &mut dep)?;
            read_n(&slot.read_facing, &mut fac)?;
            self.captured = (
                dep,
                fac.chunks_exact(4)
                    .map(|c| [c[0], c[1], c[2], c[3]])
                    .collect(),
            );
        }
        self.last = FrameTiming {
            triangles,
            gpu_ms: (t1 - t0).as_secs_f64() * 1e3,
            readback_ms: t1.elapsed().as_secs_f64() * 1e3,
        };
        Ok(())
    }
}

impl Drop for VulkanDistance<'_> {
    fn drop(&mut self) {
        self.destroy_slots();
        let d = &self.gpu.device;
        // SAFETY: idle (destroy_slots waited); these handles are this module's.
        unsafe {
            for m in self.meshes.iter_mut().filter_map(Option::take) {
                for (b, mem) in [m.vertices, m.indices] {
                    d.destroy_buffer(b, None);
                    d.free_memory(mem, None);
                }
            }
            for p in self
                .depth_pipes
                .into_iter()
                .chain(self.single_pipes)
                .chain([self.dist_pipe])
            {
                d.destroy_pipeline(p, None);
            }
            d.destroy_pipeline_layout(self.depth_layout, None);
            d.destroy_pipeline_layout(self.dist_layout, None);
            d.destroy_descriptor_set_layout(self.dist_set_layout, None);
            d.destroy_descriptor_pool(self.desc_pool, None);
            d.destroy_sampler(self.sampler, None);
        }
    }
}
