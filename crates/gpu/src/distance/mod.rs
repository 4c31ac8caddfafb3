//! The two-pass distance buffer (paper section 6.3): pass 1 rasterizes a bounding mesh, depth
//! only (reverse-Z, float32 depth, infinite far plane by default; depth clamping instead of
//! near-plane clipping) plus a facing flag; pass 2, a full-screen triangle, turns depth into
//! the distance along each pixel's ray less the margin, into an R32F image, which is copied
//! into a host-visible buffer and read back. Two sets of per-frame resources alternate. On a
//! CPU implementation of Vulkan pass 2 runs on the host instead (`host.rs`: the shader's
//! arithmetic bit for bit), from pass 1's surface image read back.
//!
//! By responsibility: `margin.rs` derives the safety margin, `pipelines.rs` builds the
//! pipelines once, `frames.rs` holds the per-frame resources, `record.rs` records a frame,
//! `host.rs` is pass 2 on the host; this file keeps the meshes and the submit/collect protocol.

mod frames;
mod host;
mod margin;
mod pipelines;
mod record;

use ash::vk;
use glam::DVec3;
use hc_cast::{BoundKind, BoundSel, Bounds, Camera, DistanceBuffer, INSIDE};
use hc_field::MaxPyramid;

use crate::device::{DeviceKind, Gpu, GpuError, vk_err};
use crate::mesh::BoundMesh;
use crate::twin::{DepthMode, DistancePush, clip_from_mesh};
use frames::{Pending, Slot};
pub use margin::Margin;
use pipelines::Pipelines;
use record::{FrameDraw, record_frame};

/// A mesh resident on the device.
struct MeshGpu {
    vertices: (vk::Buffer, vk::DeviceMemory),
    indices: (vk::Buffer, vk::DeviceMemory),
    at: MeshRef,
    bytes: usize,
}

/// What drawing a resident mesh needs of it.
#[derive(Clone, Copy)]
struct MeshRef {
    vbuf: vk::Buffer,
    ibuf: vk::Buffer,
    count: u32,
    origin: DVec3,
    radius: f64,
    triangles: usize,
}

impl MeshGpu {
    /// Uploads `mesh`.
    fn upload(gpu: &Gpu, mesh: &BoundMesh) -> Result<MeshGpu, GpuError> {
        let vbytes: Vec<u8> = mesh
            .vertices
            .iter()
            .flat_map(|v| v.iter().flat_map(|c| c.to_le_bytes()))
            .collect();
        let ibytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let vertices = gpu.upload(&vbytes, vk::BufferUsageFlags::VERTEX_BUFFER)?;
        let indices = match gpu.upload(&ibytes, vk::BufferUsageFlags::INDEX_BUFFER) {
            Ok(i) => i,
            Err(e) => {
                // SAFETY: unused yet.
                unsafe {
                    gpu.device.destroy_buffer(vertices.0, None);
                    gpu.device.free_memory(vertices.1, None);
                }
                return Err(e);
            }
        };
        let radius = mesh
            .vertices
            .iter()
            .map(|v| v.iter().fold(0.0f32, |a, c| a.max(c.abs())))
            .fold(0.0f32, f32::max);
        Ok(MeshGpu {
            at: MeshRef {
                vbuf: vertices.0,
                ibuf: indices.0,
                count: mesh.indices.len() as u32,
                origin: mesh.origin,
                radius: f64::from(radius),
                triangles: mesh.triangles(),
            },
            vertices,
            indices,
            bytes: mesh.bytes(),
        })
    }

    /// Frees the buffers.
    ///
    /// # Safety
    /// The device no longer uses them.
    unsafe fn destroy(self, d: &ash::Device) {
        // SAFETY: as the caller promises.
        unsafe {
            for (b, mem) in [self.vertices, self.indices] {
                d.destroy_buffer(b, None);
                d.free_memory(mem, None);
            }
        }
    }
}

/// The chunks on the device: their vertices, resident, and one host-visible index list per
/// slot, rewritten only when the slot's last plan differs.
struct ChunksGpu {
    mesh: crate::chunks::ChunkMesh,
    vertices: (vk::Buffer, vk::DeviceMemory),
    radius: f64,
    bytes: usize,
    slots: [ChunkIndices; 2],
    scratch: Vec<u32>,
}

/// One slot's index list and the plan it holds.
#[derive(Default)]
struct ChunkIndices {
    buffer: Option<(vk::Buffer, vk::DeviceMemory)>,
    capacity: usize,
    count: u32,
    plan: Option<hc_cast::ChunkPlan>,
}

impl ChunksGpu {
    fn new(gpu: &Gpu, grid: &hc_cast::ChunkGrid<'_>) -> Result<Self, GpuError> {
        let mesh = crate::chunks::ChunkMesh::new(grid);
        let vbytes: Vec<u8> = mesh
            .vertices
            .iter()
            .flat_map(|v| v.iter().flat_map(|c| c.to_le_bytes()))
            .collect();
        let vertices = gpu.upload(&vbytes, vk::BufferUsageFlags::VERTEX_BUFFER)?;
        Ok(ChunksGpu {
            radius: mesh.radius(),
            bytes: mesh.bytes(),
            mesh,
            vertices,
            slots: Default::default(),
            scratch: Vec::new(),
        })
    }

    /// Writes `chunks`' plan into slot `slot`'s index list (unless it holds it already) and
    /// returns the mesh to draw. The slot's last frame has completed.
    fn write(
        &mut self,
        gpu: &Gpu,
        slot: usize,
        chunks: &hc_cast::BoundChunks<'_>,
    ) -> Result<MeshRef, GpuError> {
        use vk::MemoryPropertyFlags as M;
        let s = &mut self.slots[slot];
        if s.plan.as_ref() != Some(chunks.plan()) || s.buffer.is_none() {
            self.mesh.indices(chunks, &mut self.scratch);
            let n = self.scratch.len();
            if s.buffer.is_none() || s.capacity < n {
                if let Some((b, m)) = s.buffer.take() {
                    // SAFETY: the slot's frames have completed (the caller waited).
                    unsafe {
                        gpu.device.destroy_buffer(b, None);
                        gpu.device.free_memory(m, None);
                    }
                }
                let capacity = n.next_power_of_two().max(1024);
                let (b, m, _) = gpu.buffer(
                    4 * capacity as u64,
                    vk::BufferUsageFlags::INDEX_BUFFER,
                    &[M::HOST_VISIBLE | M::HOST_COHERENT],
                )?;
                s.buffer = Some((b, m));
                s.capacity = capacity;
            }
            let Some((_, mem)) = s.buffer else {
                return Err(GpuError::NoDevice);
            };
            // SAFETY: host-visible, coherent memory of `capacity >= n` u32s, not in use.
            unsafe {
                let p = gpu
                    .device
                    .map_memory(mem, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())
                    .map_err(vk_err("vkMapMemory"))?;
                std::ptr::copy_nonoverlapping(self.scratch.as_ptr(), p.cast::<u32>(), n);
                gpu.device.unmap_memory(mem);
            }
            s.count = n as u32;
            s.plan = Some(chunks.plan().clone());
        }
        let Some((ibuf, _)) = s.buffer else {
            return Err(GpuError::NoDevice);
        };
        Ok(MeshRef {
            vbuf: self.vertices.0,
            ibuf,
            count: s.count,
            origin: self.mesh.origin,
            radius: self.radius,
            triangles: s.count as usize / 3,
        })
    }

    /// Frees the buffers.
    ///
    /// # Safety
    /// The device no longer uses them.
    unsafe fn destroy(self, d: &ash::Device) {
        // SAFETY: as the caller promises.
        unsafe {
            let lists = self.slots.into_iter().filter_map(|s| s.buffer);
            for (b, mem) in std::iter::once(self.vertices).chain(lists) {
                d.destroy_buffer(b, None);
                d.free_memory(mem, None);
            }
        }
    }
}

/// How a layer's frame is drawn: the module's settings at submission.
#[derive(Clone, Copy)]
struct Settings {
    mode: DepthMode,
    margin_scale: f64,
    cell: f64,
    single: bool,
    host_pass2: bool,
    capture: bool,
}

/// One mesh's frames (the terrain's level, or the objects' proxies): two slots alternating,
/// the frame in flight, pass 2's host buffers, the last frame's constants and cost.
#[derive(Default)]
struct Layer {
    slots: Vec<Slot>,
    size: (u32, u32),
    frame: u64,
    pending: Option<Pending>,
    scratch: host::Scratch,
    push: DistancePush,
    clip: (glam::Mat4, DVec3),
    last: FrameTiming,
}

impl Layer {
    /// Makes the two slots fit a `w x h` viewport.
    fn ensure_size(
        &mut self,
        gpu: &Gpu,
        pipes: &Pipelines,
        w: u32,
        h: u32,
    ) -> Result<(), GpuError> {
        if self.size == (w, h) && self.slots.len() == 2 {
            return Ok(());
        }
        self.destroy_slots(gpu, pipes);
        for _ in 0..2 {
            // A CPU implementation renders into plain memory: a linear surface image there is
            // read in place by pass 2 on the host.
            let linear = gpu.kind() == DeviceKind::Cpu;
            let slot = Slot::new(gpu, pipes, w, h, linear)?;
            self.slots.push(slot);
        }
        self.size = (w, h);
        Ok(())
    }

    fn destroy_slots(&mut self, gpu: &Gpu, pipes: &Pipelines) {
        // SAFETY: waited idle; the slots' descriptor sets came from `pipes`.
        unsafe {
            let _ = gpu.device.device_wait_idle();
            for s in self.slots.drain(..) {
                s.destroy(gpu, pipes);
            }
        }
        self.size = (0, 0);
    }

    /// Records and submits `mesh` drawn from `cam` (see [`VulkanDistance::submit`]).
    fn submit(
        &mut self,
        gpu: &Gpu,
        pipes: &Pipelines,
        cam: &Camera,
        mesh: MeshRef,
        s: Settings,
    ) -> Result<(), GpuError> {
        let (w, h) = (cam.width, cam.height);
        self.ensure_size(gpu, pipes, w, h)?;
        let mode = s.mode;
        let margin = Margin::derive(
            s.cell,
            mesh.radius,
            (cam.eye - mesh.origin).length(),
            mode,
            s.margin_scale,
        );
        let clip = clip_from_mesh(cam, mesh.origin, mode);
        let mut push = DistancePush::new(cam, mode, margin.rel, margin.abs, gpu.subpixel_bits());
        push.margin[3] = margin.quad;
        self.push = push;
        self.clip = (clip, mesh.origin);
        let host_pass2 = s.host_pass2 && !s.single;
        let k = usize::from(matches!(mode, DepthMode::Eq1 { .. }));
        let clear = if k == 0 { 0.0 } else { 1.0 };
        let pipe = if s.single {
            pipes.single_pipes[k]
        } else {
            pipes.depth_pipes[k]
        };
        let slot_index = (self.frame % 2) as usize;
        let slot = &self.slots[slot_index];
        let surface_mapped = host_pass2 && !s.capture && slot.facing_host.is_some();
        self.frame += 1;
        let mut push1 = [0u8; 128];
        for (k, v) in clip.to_cols_array().iter().enumerate() {
            push1[4 * k..4 * k + 4].copy_from_slice(&v.to_le_bytes());
        }
        push1[64..].copy_from_slice(&push.bytes());
        let draw = FrameDraw {
            pipe,
            clear_depth: clear,
            single: s.single,
            capture: s.capture,
            host_pass2,
            surface_mapped,
            push1,
            push2: push.bytes(),
            mesh: (mesh.vbuf, mesh.ibuf, mesh.count),
            size: (w, h),
        };
        let d = &gpu.device;
        let t0 = std::time::Instant::now();
        // SAFETY: all handles are this module's; the fence orders reuse of the slot (waited
        // for before its command buffer is recorded again).
        unsafe {
            d.wait_for_fences(&[slot.fence], true, u64::MAX)
                .map_err(vk_err("vkWaitForFences"))?;
            d.reset_fences(&[slot.fence])
                .map_err(vk_err("vkResetFences"))?;
            record_frame(d, slot, pipes, &draw)?;
            let cbs = [slot.cb];
            let submit = vk::SubmitInfo::default().command_buffers(&cbs);
            d.queue_submit(gpu.queue, &[submit], slot.fence)
                .map_err(vk_err("vkQueueSubmit"))?;
        }
        self.pending = Some(Pending::Device {
            slot: slot_index,
            n: w as usize * h as usize,
            triangles: mesh.triangles,
            single: s.single,
            host_pass2,
            surface_mapped,
            t0,
        });
        Ok(())
    }

    /// Waits for the layer's submitted frame and writes its distances into `out` (`w x h`);
    /// with `captured`, also its depth and surface images.
    fn collect(
        &mut self,
        gpu: &Gpu,
        out: &mut [f32],
        (w, h): (u32, u32),
        captured: Option<&mut (Vec<f32>, Vec<[f32; 4]>)>,
    ) -> Result<(), GpuError> {
        let (slot_index, n, triangles, single, host_pass2, surface_mapped, t0) =
            match self.pending.take() {
                None => {
                    return Err(GpuError::Vk {
                        what: "collect without submit",
                        code: vk::Result::ERROR_UNKNOWN,
                    });
                }
                Some(Pending::Inside) => {
                    out.fill(INSIDE);
                    self.last = FrameTiming::default();
                    return Ok(());
                }
                Some(Pending::Device {
                    slot,
                    n,
                    triangles,
                    single,
                    host_pass2,
                    surface_mapped,
                    t0,
                }) => (slot, n, triangles, single, host_pass2, surface_mapped, t0),
            };
        let slot = &self.slots[slot_index];
        let d = &gpu.device;
        let waiting = std::time::Instant::now();
        // SAFETY: the fence belongs to this slot and was submitted with its work.
        unsafe {
            d.wait_for_fences(&[slot.fence], true, u64::MAX)
                .map_err(vk_err("vkWaitForFences"))?;
        }
        let t1 = std::time::Instant::now();
        debug_assert_eq!(out.len(), n);
        if host_pass2 {
            let floats = match slot.mapped_surface(d, n)?.filter(|_| surface_mapped) {
                Some(f) => f,
                None => slot.read_facing.floats(d, 4 * n)?,
            };
            let (texels, _) = floats.as_chunks::<4>();
            host::distance_image(texels, w, h, &self.push, out, &mut self.scratch);
        } else {
            slot.read_dist.read_into(d, out)?;
        }
        if let Some(captured) = captured.filter(|_| !single) {
            let mut dep = vec![0f32; n];
            slot.read_depth.read_into(d, &mut dep)?;
            let (texels, _) = slot.read_facing.floats(d, 4 * n)?.as_chunks::<4>();
            *captured = (dep, texels.to_vec());
        }
        self.last = FrameTiming {
            triangles,
            gpu_ms: (t1 - t0).as_secs_f64() * 1e3,
            wait_ms: (t1 - waiting).as_secs_f64() * 1e3,
            readback_ms: t1.elapsed().as_secs_f64() * 1e3,
            host_pass2,
            surface_mapped,
        };
        Ok(())
    }
}

/// The scene's objects as the module draws them (issue 14): their proxies' mesh, resident,
/// with its own frames, and the boxes for the eye-inside test.
struct ProxyLayer {
    mesh: MeshGpu,
    boxes: Vec<hc_scene::OrientedBox>,
    layer: Layer,
}

/// What one frame of the module did, for benchmarks.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameTiming {
    /// Triangles drawn.
    pub triangles: usize,
    /// From the start of recording to the fence (recording, submission, the device's work,
    /// and whatever the thread did between `submit` and `collect`), milliseconds.
    pub gpu_ms: f64,
    /// Of `gpu_ms`, how long `collect` blocked on the fence, milliseconds.
    pub wait_ms: f64,
    /// Copying the mapped readback buffer into the distance buffer (or, where pass 2 runs on
    /// the host, computing it there from the surface image), milliseconds.
    pub readback_ms: f64,
    /// Whether pass 2 ran on the host (the readback is then pass 2's time).
    pub host_pass2: bool,
    /// ... from the surface image's own mapping (linear, host-visible), without a copy.
    pub surface_mapped: bool,
}

/// The GPU module as a distance source: bounding meshes resident by level, the two passes,
/// the readback; and, for a scene with objects, their proxies drawn the same way into the
/// buffer's objects plane.
pub struct VulkanDistance<'a> {
    meshes: Vec<Option<MeshGpu>>,
    /// The TINs' meshes (index: the TIN's number).
    tin_meshes: Vec<Option<MeshGpu>>,
    /// The view-dependent chunks' vertices and per-slot index lists, on first use.
    chunks: Option<ChunksGpu>,
    pyramid: &'a MaxPyramid,
    tins: &'a [hc_field::Tin],
    /// The volumes as the `cpu` source sees them: the eye-inside test.
    bounds: Bounds<'a>,
    cell: f64,
    h_min: f32,
    mode: DepthMode,
    margin_scale: f64,
    pipes: Pipelines,
    variant: Variant,
    /// Pass 2 of the two-pass variant runs on the host (`host.rs`) instead of the device.
    host_pass2: bool,
    /// The terrain's frames.
    terrain: Layer,
    /// The objects' proxies and their frames, when the scene has objects.
    proxies: Option<ProxyLayer>,
    /// Also read back depth and facing (for the CPU twins' tests).
    capture: bool,
    /// The last frame's depth and surface (coverage and facing, dz/dx, dz/dy, depth) images,
    /// when capturing (the terrain's).
    pub captured: (Vec<f32>, Vec<[f32; 4]>),
    /// The last frame's push constants of pass 2 (the terrain's).
    pub last_push: DistancePush,
    /// The last frame's `clip_from_mesh` (pass 1's push constant) and mesh origin.
    pub last_clip: (glam::Mat4, DVec3),
    /// The last frame's cost (the terrain's).
    pub last: FrameTiming,
    /// The last frame's cost for the objects' proxies (zero without objects, or with the eye
    /// inside a proxy).
    pub last_objects: FrameTiming,
    gpu: std::sync::Arc<Gpu>,
}

/// Where pass 2 of the two-pass variant runs. The distances are the same either way: the
/// host's are [`crate::twin::distance_frag`]'s bit for bit, which the tests hold within 4 ulp
/// of the device's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Pass2 {
    /// On the host where the device is a CPU implementation (lavapipe: its pass 2 would take
    /// the casters' cores at several times the cost), else on the device.
    #[default]
    Auto,
    /// On the device: the full-screen pass `distance.frag`.
    Device,
    /// On the host, from pass 1's surface image read back (`host.rs`).
    Host,
}

impl Pass2 {
    /// Whether pass 2 runs on the host for a device of kind `kind`.
    pub fn on_host(self, kind: DeviceKind) -> bool {
        match self {
            Pass2::Auto => kind == DeviceKind::Cpu,
            Pass2::Device => false,
            Pass2::Host => true,
        }
    }

    /// The name `--pass2` takes.
    pub fn name(self) -> &'static str {
        match self {
            Pass2::Auto => "auto",
            Pass2::Device => "device",
            Pass2::Host => "host",
        }
    }
}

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
    /// The module on `gpu` (shared: several modules may use one device) for a field with cell
    /// `cell` and lowest height `h_min`, with the levels of `pyramid` (meshes are built and
    /// uploaded on first use, then stay resident).
    pub fn new(
        gpu: std::sync::Arc<Gpu>,
        pyramid: &'a MaxPyramid,
        cell: f64,
        h_min: f32,
        mode: DepthMode,
        margin_scale: f64,
    ) -> Result<Self, GpuError> {
        let pipes = Pipelines::new(&gpu.device)?;
        let host_pass2 = Pass2::Auto.on_host(gpu.kind());
        Ok(VulkanDistance {
            meshes: (0..=pyramid.len()).map(|_| None).collect(),
            tin_meshes: Vec::new(),
            chunks: None,
            pyramid,
            tins: &[],
            bounds: Bounds::new(pyramid, &[], cell as f32, h_min),
            cell,
            h_min,
            mode,
            margin_scale,
            pipes,
            variant: Variant::TwoPass,
            host_pass2,
            terrain: Layer::default(),
            proxies: None,
            capture: false,
            captured: (Vec::new(), Vec::new()),
            last_push: DistancePush::default(),
            last_clip: (glam::Mat4::IDENTITY, DVec3::ZERO),
            last: FrameTiming::default(),
            last_objects: FrameTiming::default(),
            gpu,
        })
    }

    /// Also draws the pack's conservative TINs (checked by `hc_field::Tin::check`) when a
    /// frame asks for one (`BoundKind::Tin`).
    pub fn with_tins(mut self, tins: &'a [hc_field::Tin]) -> Self {
        self.tins = tins;
        self.tin_meshes = (0..=tins.len()).map(|_| None).collect();
        self.bounds = Bounds::new(self.pyramid, tins, self.cell as f32, self.h_min);
        self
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

    /// Where pass 2 of the two-pass variant runs from the next frame on ([`Pass2`]).
    pub fn set_pass2(&mut self, pass2: Pass2) {
        self.host_pass2 = pass2.on_host(self.gpu.kind());
    }

    /// Whether pass 2 of the two-pass variant runs on the host.
    pub fn pass2_on_host(&self) -> bool {
        self.host_pass2
    }

    /// Switches the depth mode (reverse-Z or Eq. 1).
    pub fn set_mode(&mut self, mode: DepthMode) {
        self.mode = mode;
    }

    /// Sets the multiplier (at least 1) of the derived margin from the next frame on.
    pub fn set_margin_scale(&mut self, scale: f64) {
        self.margin_scale = scale.max(1.0);
    }

    /// Triangles and bytes of the mesh of `bound` (a pyramid level, or a TIN), uploading it
    /// if needed.
    /// For the chunks: the last frame's triangles and the resident vertices' bytes (zeros
    /// before a frame drew them).
    pub fn mesh_size(&mut self, bound: impl Into<BoundSel>) -> Result<(usize, usize), GpuError> {
        let bound = bound.into();
        if bound.kind == BoundKind::Chunks {
            return Ok(self
                .chunks
                .as_ref()
                .map_or((0, 0), |c| (self.last.triangles, c.bytes)));
        }
        let m = self.mesh(bound)?;
        Ok((m.at.triangles, m.bytes))
    }

    /// Whether the eye is inside the volume of `bound` (by the `cpu` source's test; `false`
    /// for a volume the pack lacks, which `mesh` then reports).
    fn eye_inside(&mut self, cam: &Camera, bound: BoundSel) -> bool {
        // Straight down: the entry is at 0 exactly when the eye is inside.
        self.bounds
            .get(bound, cam)
            .ok()
            .and_then(|b| b.entry(cam.eye, glam::Vec3::NEG_Y))
            .is_some_and(|t| t <= 0.0)
    }

    /// The mesh of `bound`, built and uploaded on first use.
    fn mesh(&mut self, bound: BoundSel) -> Result<&MeshGpu, GpuError> {
        let level = bound.level;
        match bound.kind {
            BoundKind::Pyramid => {
                let grid = level
                    .checked_sub(1)
                    .and_then(|k| self.pyramid.levels().get(k))
                    .ok_or(GpuError::Missing {
                        device: self.gpu.name().to_string(),
                        what: "the requested pyramid level (the pack has fewer)",
                    })?;
                if self.meshes[level].is_none() {
                    let mesh = BoundMesh::from_level(grid, level, self.cell, self.h_min);
                    self.meshes[level] = Some(MeshGpu::upload(&self.gpu, &mesh)?);
                }
                self.meshes[level].as_ref().ok_or(GpuError::NoDevice)
            }
            BoundKind::Tin => {
                let tin = level.checked_sub(1).and_then(|k| self.tins.get(k)).ok_or(
                    GpuError::Missing {
                        device: self.gpu.name().to_string(),
                        what: "the requested TIN (the pack has fewer: `heightcast prep --tin N`)",
                    },
                )?;
                if self.tin_meshes[level].is_none() {
                    let mesh = BoundMesh::from_tin(tin, level, self.cell, self.h_min);
                    self.tin_meshes[level] = Some(MeshGpu::upload(&self.gpu, &mesh)?);
                }
                self.tin_meshes[level].as_ref().ok_or(GpuError::NoDevice)
            }
            BoundKind::Chunks => Err(GpuError::Missing {
                device: self.gpu.name().to_string(),
                what: "one mesh for the chunks (their triangles are chosen per frame)",
            }),
        }
    }

    /// The chunks' mesh for the plan [`Bounds::get`] just made (the eye-inside test asked for
    /// it), its indices written into the slot the frame will use.
    fn chunk_mesh(&mut self, bound: BoundSel) -> Result<MeshRef, GpuError> {
        let missing = || GpuError::Missing {
            device: self.gpu.name().to_string(),
            what: "the chunks asked for (no pyramid, or no such threshold step)",
        };
        let Some(chunks) = self
            .bounds
            .chunks()
            .filter(|c| c.plan().step == bound.level)
        else {
            return Err(missing());
        };
        if self.chunks.is_none() {
            self.chunks = Some(ChunksGpu::new(&self.gpu, chunks.grid())?);
        }
        let Some(gpu_chunks) = self.chunks.as_mut() else {
            return Err(missing());
        };
        let slot = (self.terrain.frame % 2) as usize;
        if let Some(s) = self.terrain.slots.get(slot) {
            // The slot's last frame may still read its index list: wait for it (collected
            // frames have signalled already).
            // SAFETY: the fence is the slot's.
            unsafe {
                self.gpu
                    .device
                    .wait_for_fences(&[s.fence], true, u64::MAX)
                    .map_err(vk_err("vkWaitForFences"))?;
            }
        }
        gpu_chunks.write(&self.gpu, slot, chunks)
    }

    /// Draws `boxes` (a scene's proxies) into every frame's objects plane from now on (see
    /// [`DistanceBuffer::objects`]): the `cpu` source's `hc_cast::objects::fold_proxies` is
    /// their exact twin. No boxes: no objects plane.
    pub fn set_proxies(&mut self, boxes: &[hc_scene::OrientedBox]) -> Result<(), GpuError> {
        if let Some(old) = self.proxies.take() {
            let mut layer = old.layer;
            layer.destroy_slots(&self.gpu, &self.pipes);
            // SAFETY: idle (destroy_slots waited).
            unsafe { old.mesh.destroy(&self.gpu.device) };
        }
        if boxes.is_empty() {
            return Ok(());
        }
        let mesh = MeshGpu::upload(&self.gpu, &BoundMesh::from_boxes(boxes))?;
        self.proxies = Some(ProxyLayer {
            mesh,
            boxes: boxes.to_vec(),
            layer: Layer::default(),
        });
        Ok(())
    }

    /// Triangles and bytes of the proxies' mesh (zeros without objects).
    pub fn proxies_size(&self) -> (usize, usize) {
        self.proxies
            .as_ref()
            .map_or((0, 0), |p| (p.mesh.at.triangles, p.mesh.bytes))
    }

    /// Fills `out` (sized to `cam`'s viewport) from the bounding mesh of `bound` (a pyramid
    /// level, or a TIN): [`submit`] then [`collect`].
    ///
    /// [`submit`]: VulkanDistance::submit
    /// [`collect`]: VulkanDistance::collect
    pub fn fill(
        &mut self,
        cam: &Camera,
        bound: impl Into<BoundSel>,
        out: &mut DistanceBuffer,
    ) -> Result<(), GpuError> {
        self.submit(cam, bound)?;
        self.collect(out)
    }

    /// Records and submits the frame for `cam` from the mesh of `bound`, and returns without
    /// waiting: the device works while the calling thread does something else (the display
    /// stage, in the pipeline) until [`VulkanDistance::collect`]. The two slot sets alternate,
    /// so a submission never waits for the previous frame's buffers to be read.
    pub fn submit(&mut self, cam: &Camera, bound: impl Into<BoundSel>) -> Result<(), GpuError> {
        let bound = bound.into();
        let settings = Settings {
            mode: self.mode,
            margin_scale: self.margin_scale,
            cell: self.cell,
            single: self.variant == Variant::SinglePass,
            host_pass2: self.host_pass2,
            capture: self.capture,
        };
        // An eye inside the closed volume starts every ray inside it. Known exactly on the CPU
        // (one cell's triangles under the eye), so the device is not asked: the triangles all
        // around the eye are the ones a rasterizer clips, where cracks could open.
        if self.eye_inside(cam, bound) {
            self.terrain.pending = Some(Pending::Inside);
        } else {
            let mesh = if bound.kind == BoundKind::Chunks {
                self.chunk_mesh(bound)?
            } else {
                self.mesh(bound)?.at
            };
            self.terrain
                .submit(&self.gpu, &self.pipes, cam, mesh, settings)?;
            self.last_push = self.terrain.push;
            self.last_clip = self.terrain.clip;
        }
        if let Some(p) = &mut self.proxies {
            // The same for the proxies: an eye inside one, or so near that the rasterizer
            // would clip its faces about the eye, starts every object ray at the eye.
            let near = match self.mode {
                DepthMode::ReverseZ { near } | DepthMode::Eq1 { near, .. } => near,
            };
            if p.boxes
                .iter()
                .any(|b| near_or_inside(b, cam.eye, 16.0 * near))
            {
                p.layer.pending = Some(Pending::Inside);
            } else {
                // Conservative at silhouettes whatever the terrain's variant: two passes.
                let s = Settings {
                    single: false,
                    capture: false,
                    ..settings
                };
                p.layer.submit(&self.gpu, &self.pipes, cam, p.mesh.at, s)?;
            }
        }
        Ok(())
    }

    /// Waits for the submitted frame and reads its distance buffer into `out` (sized to the
    /// camera's viewport), the objects plane too when the module has proxies; an error if
    /// nothing was submitted.
    pub fn collect(&mut self, out: &mut DistanceBuffer) -> Result<(), GpuError> {
        let size = (out.width, out.height);
        let captured = self.capture.then_some(&mut self.captured);
        self.terrain
            .collect(&self.gpu, &mut out.t, size, captured)?;
        self.last = self.terrain.last;
        match &mut self.proxies {
            Some(p) => {
                out.objects.resize(out.t.len(), 0.0);
                p.layer.collect(&self.gpu, &mut out.objects, size, None)?;
                self.last_objects = p.layer.last;
            }
            None => {
                out.objects.clear();
                self.last_objects = FrameTiming::default();
            }
        }
        Ok(())
    }
}

/// Whether `eye` is inside `b` grown by `pad` world units on every side.
fn near_or_inside(b: &hc_scene::OrientedBox, eye: DVec3, pad: f64) -> bool {
    let c = &b.corners;
    let f = b.frame();
    let u = f.point(eye);
    [c[1] - c[0], c[2] - c[0], c[4] - c[0]]
        .iter()
        .enumerate()
        .all(|(k, a)| {
            let l = a.length();
            // A side of no length: the box is a face there, and the eye's distance to its
            // plane is not in `u` (0); taken as near, which starts rays at the eye.
            let p = if l > 0.0 { pad / l } else { f64::INFINITY };
            u[k] >= -p && u[k] <= 1.0 + p
        })
}

impl Drop for VulkanDistance<'_> {
    fn drop(&mut self) {
        self.terrain.destroy_slots(&self.gpu, &self.pipes);
        if let Some(mut p) = self.proxies.take() {
            p.layer.destroy_slots(&self.gpu, &self.pipes);
            // SAFETY: idle (destroy_slots waited).
            unsafe { p.mesh.destroy(&self.gpu.device) };
        }
        let d = &self.gpu.device;
        // SAFETY: idle (destroy_slots waited); these handles are this module's.
        unsafe {
            for m in self
                .meshes
                .iter_mut()
                .chain(self.tin_meshes.iter_mut())
                .filter_map(Option::take)
            {
                m.destroy(d);
            }
            if let Some(c) = self.chunks.take() {
                c.destroy(d);
            }
            self.pipes.destroy(d);
        }
    }
}
