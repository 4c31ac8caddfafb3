//! The GPU module's pipelines and their layouts: pass 1 (depth, facing, gradients and
//! coverage; or the single-pass variant's distance), pass 2 (depth to distance, full screen),
//! built once from the SPIR-V `build.rs` made of `shaders/`.

use ash::vk;

use crate::device::{GpuError, vk_err};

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

/// Pipelines, layouts, the sampler and the descriptor pool of the module: everything that
/// does not depend on the viewport.
pub(super) struct Pipelines {
    /// Pass 1's layout (one push-constant range for both stages).
    pub depth_layout: vk::PipelineLayout,
    /// Pass 1, two-pass: reverse-Z (GREATER) and Eq. 1 (LESS_OR_EQUAL).
    pub depth_pipes: [vk::Pipeline; 2],
    /// Pass 1, single-pass variant: the same two depth tests.
    pub single_pipes: [vk::Pipeline; 2],
    /// Pass 2's descriptor set layout (surface, sampler).
    pub dist_set_layout: vk::DescriptorSetLayout,
    /// Pass 2's layout.
    pub dist_layout: vk::PipelineLayout,
    /// Pass 2.
    pub dist_pipe: vk::Pipeline,
    /// Nearest-texel sampler for pass 2's fetches.
    pub sampler: vk::Sampler,
    /// The two frame slots' descriptor sets.
    pub desc_pool: vk::DescriptorPool,
}

impl Pipelines {
    /// Builds everything on `d`.
    pub(super) fn new(d: &ash::Device) -> Result<Self, GpuError> {
        // SAFETY: valid device; the caller destroys the result with `destroy`.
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
            // Pass 1's surface target (which carries the depth too) and the sampler.
            let bindings = [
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
                depth_pipeline(d, depth_layout, bv, bf, vk::CompareOp::GREATER, rgba)?,
                depth_pipeline(d, depth_layout, bv, bf, vk::CompareOp::LESS_OR_EQUAL, rgba)?,
            ];
            let single_pipes = [
                depth_pipeline(d, depth_layout, bv, sf, vk::CompareOp::GREATER, r32)?,
                depth_pipeline(d, depth_layout, bv, sf, vk::CompareOp::LESS_OR_EQUAL, r32)?,
            ];
            let dist_pipe = dist_pipeline(d, dist_layout, fv, df)?;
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
                    .descriptor_count(2),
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
            Ok(Pipelines {
                depth_layout,
                depth_pipes,
                single_pipes,
                dist_set_layout,
                dist_layout,
                dist_pipe,
                sampler,
                desc_pool,
            })
        }
    }

    /// Destroys everything.
    ///
    /// # Safety
    /// The device is idle and nothing built from these objects is in use.
    pub(super) unsafe fn destroy(&self, d: &ash::Device) {
        // SAFETY: as the caller promises.
        unsafe {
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

/// The vertex and fragment stages of a pipeline, both entered at `main`.
fn vertex_fragment(
    vs: vk::ShaderModule,
    fs: vk::ShaderModule,
) -> [vk::PipelineShaderStageCreateInfo<'static>; 2] {
    [
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::VERTEX)
            .module(vs)
            .name(c"main"),
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::FRAGMENT)
            .module(fs)
            .name(c"main"),
    ]
}

unsafe fn depth_pipeline(
    d: &ash::Device,
    layout: vk::PipelineLayout,
    vs: vk::ShaderModule,
    fs: vk::ShaderModule,
    compare: vk::CompareOp,
    color_format: vk::Format,
) -> Result<vk::Pipeline, GpuError> {
    let stages = vertex_fragment(vs, fs);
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
        pipeline(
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
    let stages = vertex_fragment(vs, fs);
    let vi = vk::PipelineVertexInputStateCreateInfo::default();
    let rs = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .line_width(1.0);
    // SAFETY: forwarded from the caller.
    unsafe {
        pipeline(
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
    let pipes = unsafe { d.create_graphics_pipelines(vk::PipelineCache::null(), &[info], None) }
        .map_err(|(_, code)| GpuError::Vk {
            what: "vkCreateGraphicsPipelines",
            code,
        })?;
    Ok(pipes[0])
}
