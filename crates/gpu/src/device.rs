//! The Vulkan device: the loader opened at run time, an instance (with the validation layer
//! and a message collector when asked), the physical device chosen by kind or by name, one
//! graphics queue, and the helpers the passes need (buffers, images, one-shot submissions).

use std::ffi::{CStr, c_void};
use std::sync::{Arc, Mutex, PoisonError};

use ash::vk;

/// Why the GPU module cannot run.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No Vulkan loader (`libvulkan.so.1`) could be opened.
    #[error("no Vulkan loader: {0} (install libvulkan1 and a driver such as mesa-vulkan-drivers)")]
    NoLoader(ash::LoadingError),
    /// The loader found no physical device.
    #[error("no Vulkan device (install a driver, e.g. mesa-vulkan-drivers for lavapipe)")]
    NoDevice,
    /// `--device NAME` matched none of the devices.
    #[error("no Vulkan device matches '{asked}' (available: {available})")]
    NoSuchDevice {
        /// What was asked for.
        asked: String,
        /// The devices there are.
        available: String,
    },
    /// The device lacks something the module needs.
    #[error("Vulkan device '{device}' lacks {what}")]
    Missing {
        /// The device.
        device: String,
        /// What it lacks.
        what: &'static str,
    },
    /// A Vulkan call failed.
    #[error("Vulkan: {what} failed: {code}")]
    Vk {
        /// The call.
        what: &'static str,
        /// Its result.
        code: vk::Result,
    },
    /// The validation layer was asked for but is not installed.
    #[error("the Vulkan validation layer is not installed (vulkan-validationlayers)")]
    NoValidationLayer,
}

/// A primary command buffer from `gpu`'s pool and a fence created signalled: what a frame
/// slot (the distance stage's, the presenter's) records and waits on.
pub(crate) fn command_buffer_and_fence(
    gpu: &Gpu,
) -> Result<(vk::CommandBuffer, vk::Fence), GpuError> {
    let d = &gpu.device;
    // SAFETY: valid device and pool; the caller frees both.
    unsafe {
        let cb = d
            .allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(gpu.pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(1),
            )
            .map_err(vk_err("vkAllocateCommandBuffers"))?[0];
        let fence = match d.create_fence(
            &vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED),
            None,
        ) {
            Ok(f) => f,
            Err(code) => {
                d.free_command_buffers(gpu.pool, &[cb]);
                return Err(GpuError::Vk {
                    what: "vkCreateFence",
                    code,
                });
            }
        };
        Ok((cb, fence))
    }
}

/// Resets `cb` and begins it for one submission.
///
/// # Safety
/// `cb` is not in use by the device (its fence has signalled).
pub(crate) unsafe fn begin_one_time(
    d: &ash::Device,
    cb: vk::CommandBuffer,
) -> Result<(), GpuError> {
    // SAFETY: as the caller promises.
    unsafe {
        d.reset_command_buffer(cb, vk::CommandBufferResetFlags::empty())
            .map_err(vk_err("vkResetCommandBuffer"))?;
        d.begin_command_buffer(
            cb,
            &vk::CommandBufferBeginInfo::default()
                .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
        )
        .map_err(vk_err("vkBeginCommandBuffer"))
    }
}

/// `map_err` helper: a failed call named.
pub(crate) fn vk_err(what: &'static str) -> impl Fn(vk::Result) -> GpuError {
    move |code| GpuError::Vk { what, code }
}

/// The kind of a physical device, in the order the module prefers them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum DeviceKind {
    /// A discrete GPU.
    Discrete,
    /// An integrated GPU.
    Integrated,
    /// A virtual GPU.
    Virtual,
    /// A CPU implementation (lavapipe).
    Cpu,
    /// Anything else.
    Other,
}

impl DeviceKind {
    fn of(t: vk::PhysicalDeviceType) -> Self {
        match t {
            vk::PhysicalDeviceType::DISCRETE_GPU => DeviceKind::Discrete,
            vk::PhysicalDeviceType::INTEGRATED_GPU => DeviceKind::Integrated,
            vk::PhysicalDeviceType::VIRTUAL_GPU => DeviceKind::Virtual,
            vk::PhysicalDeviceType::CPU => DeviceKind::Cpu,
            _ => DeviceKind::Other,
        }
    }
    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            DeviceKind::Discrete => "discrete GPU",
            DeviceKind::Integrated => "integrated GPU",
            DeviceKind::Virtual => "virtual GPU",
            DeviceKind::Cpu => "CPU implementation",
            DeviceKind::Other => "other",
        }
    }
}

/// How to open the device.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GpuOptions {
    /// A device whose name contains this (case-insensitive); `None`: the preferred kind.
    pub device: Option<String>,
    /// Enable the Khronos validation layer and collect its messages.
    pub validation: bool,
    /// Upload meshes through a staging buffer and a copy even where device-local memory is
    /// host-visible (lavapipe, resizable BAR): the path a discrete GPU without it takes, made
    /// testable here. `HEIGHTCAST_STAGING=1` sets it.
    pub staging_uploads: bool,
    /// The display windows will be shown on: the instance then gets its surface extensions
    /// and the device the swapchain extension (`None`: headless).
    pub display: Option<raw_window_handle::RawDisplayHandle>,
}

impl GpuOptions {
    /// Options from the environment: `HEIGHTCAST_VALIDATION=1` turns validation on.
    pub fn from_env() -> Self {
        GpuOptions {
            device: None,
            validation: std::env::var("HEIGHTCAST_VALIDATION").is_ok_and(|v| v == "1"),
            staging_uploads: std::env::var("HEIGHTCAST_STAGING").is_ok_and(|v| v == "1"),
            display: None,
        }
    }
}

/// Messages from the validation layer (warnings and errors), shared with its callback.
type Messages = Mutex<Vec<String>>;

unsafe extern "system" fn on_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    if severity.intersects(
        vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
            | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
    ) && !user.is_null()
        && !data.is_null()
    {
        // SAFETY: `user` is the `Messages` the messenger was created with, alive until it is
        // destroyed; `data` is valid for the call, per the Vulkan spec.
        let (messages, data) = unsafe { (&*(user as *const Messages), &*data) };
        let text = if data.p_message.is_null() {
            "(no message)".to_string()
        } else {
            // SAFETY: a NUL-terminated string valid for the call.
            unsafe { CStr::from_ptr(data.p_message) }
                .to_string_lossy()
                .into_owned()
        };
        messages
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push(text);
    }
    vk::FALSE
}

/// What presenting to windows takes, when the instance and device have it.
pub(crate) struct Present {
    pub surface: ash::khr::surface::Instance,
    pub swapchain: ash::khr::swapchain::Device,
}

/// The instance and its debug messenger, destroyed (messenger first) when dropped: a device
/// that fails half-way through `Gpu::new` leaves nothing behind, and an open one is torn down
/// by its fields' drops in declaration order (device, then instance, then the loader).
pub(crate) struct InstanceGuard {
    instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
}

impl std::ops::Deref for InstanceGuard {
    type Target = ash::Instance;
    fn deref(&self) -> &ash::Instance {
        &self.instance
    }
}

impl Drop for InstanceGuard {
    fn drop(&mut self) {
        // SAFETY: every object made from the instance (the device) is gone first: the device
        // guard is declared, and so dropped, before this one.
        unsafe {
            if let Some((du, m)) = &self.debug {
                du.destroy_debug_utils_messenger(*m, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

/// The logical device, destroyed when dropped (after waiting for it to go idle).
pub(crate) struct DeviceGuard {
    device: ash::Device,
}

impl std::ops::Deref for DeviceGuard {
    type Target = ash::Device;
    fn deref(&self) -> &ash::Device {
        &self.device
    }
}

impl Drop for DeviceGuard {
    fn drop(&mut self) {
        // SAFETY: its users (the distance module, the command pool) are gone first.
        unsafe {
            let _ = self.device.device_wait_idle();
            self.device.destroy_device(None);
        }
    }
}

/// An open Vulkan device and queue.
pub struct Gpu {
    /// Surface and swapchain functions, when the device was opened for a display that has them.
    pub(crate) present: Option<Present>,
    pub(crate) physical: vk::PhysicalDevice,
    /// The queue family of `queue`.
    pub(crate) family: u32,
    pub(crate) queue: vk::Queue,
    pub(crate) pool: vk::CommandPool,
    // Dropped in this order: the device, the instance and its messenger, the loader, then the
    // messenger's messages.
    pub(crate) device: DeviceGuard,
    pub(crate) instance: InstanceGuard,
    pub(crate) entry: ash::Entry,
    messages: Arc<Messages>,
    mem: vk::PhysicalDeviceMemoryProperties,
    name: String,
    kind: DeviceKind,
    driver: String,
    subpixel_bits: u32,
    staging_uploads: bool,
    /// Uploads that went through a staging buffer.
    staged: std::sync::atomic::AtomicU64,
}

impl Gpu {
    /// Opens the loader, an instance and the chosen device.
    pub fn new(opts: &GpuOptions) -> Result<Gpu, GpuError> {
        // SAFETY: loading the system's Vulkan loader; its functions are used per the spec.
        let entry = unsafe { ash::Entry::load() }.map_err(GpuError::NoLoader)?;
        let messages: Arc<Messages> = Arc::new(Mutex::new(Vec::new()));
        let (instance, presentable) = Self::instance(&entry, opts, &messages)?;
        let (physical, name, kind, driver, subpixel_bits) = Self::pick(&instance, opts)?;
        // SAFETY: a plain query on a valid physical device.
        let mem = unsafe { instance.get_physical_device_memory_properties(physical) };
        let (device, family, swapchain) = Self::device(&instance, physical, &name, presentable)?;
        // SAFETY: the family exists and has one queue.
        let queue = unsafe { device.get_device_queue(family, 0) };
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: valid device; the pool is destroyed in Drop (a failure here drops the guards).
        let pool = unsafe { device.create_command_pool(&pool_info, None) }
            .map_err(vk_err("vkCreateCommandPool"))?;
        let present = swapchain.then(|| Present {
            surface: ash::khr::surface::Instance::new(&entry, &instance),
            swapchain: ash::khr::swapchain::Device::new(&instance, &device),
        });
        Ok(Gpu {
            present,
            physical,
            family,
            queue,
            pool,
            device,
            instance,
            entry,
            messages,
            mem,
            name,
            kind,
            driver,
            subpixel_bits,
            staging_uploads: opts.staging_uploads,
            staged: std::sync::atomic::AtomicU64::new(0),
        })
    }

    /// The instance (with the validation layer and its messenger writing into `messages` when
    /// asked for), and whether it can present to `opts.display`'s windows.
    fn instance(
        entry: &ash::Entry,
        opts: &GpuOptions,
        messages: &Arc<Messages>,
    ) -> Result<(InstanceGuard, bool), GpuError> {
        let layer = c"VK_LAYER_KHRONOS_validation";
        if opts.validation {
            // SAFETY: plain enumeration.
            let layers = unsafe { entry.enumerate_instance_layer_properties() }
                .map_err(vk_err("vkEnumerateInstanceLayerProperties"))?;
            let found = layers
                .iter()
                .any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == layer));
            if !found {
                return Err(GpuError::NoValidationLayer);
            }
        }
        let app = vk::ApplicationInfo::default()
            .application_name(c"heightcast")
            .api_version(vk::API_VERSION_1_3);
        let layers = if opts.validation {
            vec![layer.as_ptr()]
        } else {
            vec![]
        };
        let mut exts = if opts.validation {
            vec![ash::ext::debug_utils::NAME.as_ptr()]
        } else {
            vec![]
        };
        // Presentation: the surface extensions this display needs, when the loader has them
        // (without them the instance stays headless and `create_surface` says why).
        let presentable = match opts.display {
            Some(display) => match ash_window::enumerate_required_extensions(display) {
                Ok(needed) => {
                    // SAFETY: plain enumeration.
                    let have = unsafe { entry.enumerate_instance_extension_properties(None) }
                        .unwrap_or_default();
                    let all = needed.iter().all(|&n| {
                        // SAFETY: `n` is a NUL-terminated extension name from ash-window.
                        let n = unsafe { CStr::from_ptr(n) };
                        have.iter().any(|e| e.extension_name_as_c_str() == Ok(n))
                    });
                    if all {
                        exts.extend_from_slice(needed);
                    }
                    all
                }
                Err(_) => false,
            },
            None => false,
        };
        let info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layers)
            .enabled_extension_names(&exts);
        // SAFETY: valid create info; the guard destroys the instance.
        let instance =
            unsafe { entry.create_instance(&info, None) }.map_err(vk_err("vkCreateInstance"))?;
        let mut guard = InstanceGuard {
            instance,
            debug: None,
        };
        if opts.validation {
            let du = ash::ext::debug_utils::Instance::new(entry, &guard.instance);
            let info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                        | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
                )
                .message_type(
                    vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                        | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                        | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
                )
                .pfn_user_callback(Some(on_message))
                .user_data(Arc::as_ptr(messages) as *mut c_void);
            // SAFETY: the messages outlive the messenger (the Gpu drops its instance guard,
            // messenger first, before its messages; a failed `new` drops the guard first too).
            let m = unsafe { du.create_debug_utils_messenger(&info, None) }
                .map_err(vk_err("vkCreateDebugUtilsMessengerEXT"))?;
            guard.debug = Some((du, m));
        }
        Ok((guard, presentable))
    }

    /// The logical device on `physical` (graphics queue, depth clamp, Vulkan 1.3's dynamic
    /// rendering and synchronization2, the swapchain when `presentable` and the device has
    /// it): the device, its queue family and whether it can present.
    fn device(
        instance: &ash::Instance,
        physical: vk::PhysicalDevice,
        name: &str,
        presentable: bool,
    ) -> Result<(DeviceGuard, u32, bool), GpuError> {
        // SAFETY: plain queries on a valid physical device.
        let (families, features) = unsafe {
            (
                instance.get_physical_device_queue_family_properties(physical),
                instance.get_physical_device_features(physical),
            )
        };
        let missing = |what: &'static str| GpuError::Missing {
            device: name.to_string(),
            what,
        };
        let family = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
            .ok_or_else(|| missing("a graphics queue"))?;
        if features.depth_clamp == vk::FALSE {
            return Err(missing(
                "depthClamp (geometry nearer than the near plane must not be clipped)",
            ));
        }
        let prio = [1.0f32];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(family as u32)
            .queue_priorities(&prio)];
        let enabled = vk::PhysicalDeviceFeatures::default().depth_clamp(true);
        // SAFETY: plain enumeration on a valid physical device.
        let device_exts =
            unsafe { instance.enumerate_device_extension_properties(physical) }.unwrap_or_default();
        let swapchain = presentable
            && device_exts
                .iter()
                .any(|e| e.extension_name_as_c_str() == Ok(ash::khr::swapchain::NAME));
        let dev_exts = if swapchain {
            vec![ash::khr::swapchain::NAME.as_ptr()]
        } else {
            vec![]
        };
        let mut v13 = vk::PhysicalDeviceVulkan13Features::default()
            .dynamic_rendering(true)
            .synchronization2(true);
        let info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queues)
            .enabled_features(&enabled)
            .enabled_extension_names(&dev_exts)
            .push_next(&mut v13);
        // SAFETY: valid create info; the guard destroys the device.
        let device = unsafe { instance.create_device(physical, &info, None) }
            .map_err(vk_err("vkCreateDevice"))?;
        Ok((DeviceGuard { device }, family as u32, swapchain))
    }

    /// The physical device: the one named, else the preferred kind (discrete, integrated,
    /// virtual, CPU), Vulkan 1.3 only.
    #[allow(clippy::type_complexity)]
    fn pick(
        instance: &ash::Instance,
        opts: &GpuOptions,
    ) -> Result<(vk::PhysicalDevice, String, DeviceKind, String, u32), GpuError> {
        // SAFETY: plain enumeration.
        let devices = unsafe { instance.enumerate_physical_devices() }
            .map_err(vk_err("vkEnumeratePhysicalDevices"))?;
        let mut found = Vec::new();
        for pd in devices {
            let mut drv = vk::PhysicalDeviceDriverProperties::default();
            let mut props2 = vk::PhysicalDeviceProperties2::default().push_next(&mut drv);
            // SAFETY: valid physical device and output structs.
            unsafe { instance.get_physical_device_properties2(pd, &mut props2) };
            let p = props2.properties;
            let name = p
                .device_name_as_c_str()
                .map(|c| c.to_string_lossy().into_owned())
                .unwrap_or_default();
            let driver = format!(
                "{} {}",
                drv.driver_name_as_c_str()
                    .map(|c| c.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                drv.driver_info_as_c_str()
                    .map(|c| c.to_string_lossy().into_owned())
                    .unwrap_or_default()
            );
            if p.api_version >= vk::API_VERSION_1_3 {
                found.push((
                    pd,
                    name,
                    DeviceKind::of(p.device_type),
                    driver,
                    p.limits.sub_pixel_precision_bits,
                ));
            }
        }
        if found.is_empty() {
            return Err(GpuError::NoDevice);
        }
        if let Some(asked) = &opts.device {
            let want = asked.to_lowercase();
            let list = found
                .iter()
                .map(|f| format!("{} ({})", f.1, f.2.name()))
                .collect::<Vec<_>>()
                .join(", ");
            return found
                .into_iter()
                .find(|f| f.1.to_lowercase().contains(&want))
                .ok_or(GpuError::NoSuchDevice {
                    asked: asked.clone(),
                    available: list,
                });
        }
        found.sort_by_key(|f| f.2);
        found.into_iter().next().ok_or(GpuError::NoDevice)
    }

    /// The device's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Its kind.
    pub fn kind(&self) -> DeviceKind {
        self.kind
    }

    /// How many uploads went through a staging buffer and a copy (none on lavapipe unless
    /// [`GpuOptions::staging_uploads`]).
    pub fn staged_uploads(&self) -> u64 {
        self.staged.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Bits of sub-pixel precision of its rasterizer (`subPixelPrecisionBits`, at least 4).
    pub fn subpixel_bits(&self) -> u32 {
        self.subpixel_bits
    }

    /// Its driver's name and version.
    pub fn driver(&self) -> &str {
        &self.driver
    }

    /// Whether windows can be shown through this device (it was opened for a display whose
    /// surface extensions the instance has, and the device has VK_KHR_swapchain).
    pub fn can_present(&self) -> bool {
        self.present.is_some()
    }

    /// Whether the validation layer is on.
    pub fn validating(&self) -> bool {
        self.instance.debug.is_some()
    }

    /// The validation layer's warnings and errors so far (empty when it is off).
    pub fn validation_messages(&self) -> Vec<String> {
        self.messages
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// A memory type allowed by `bits` with all of `flags`.
    pub(crate) fn memory_type(&self, bits: u32, flags: vk::MemoryPropertyFlags) -> Option<u32> {
        (0..self.mem.memory_type_count).find(|&i| {
            bits & (1 << i) != 0
                && self.mem.memory_types[i as usize]
                    .property_flags
                    .contains(flags)
        })
    }

    /// A buffer bound to fresh memory of the first of `prefs` the device has.
    pub(crate) fn buffer(
        &self,
        size: u64,
        usage: vk::BufferUsageFlags,
        prefs: &[vk::MemoryPropertyFlags],
    ) -> Result<(vk::Buffer, vk::DeviceMemory, vk::MemoryPropertyFlags), GpuError> {
        let d = &self.device;
        let info = vk::BufferCreateInfo::default()
            .size(size.max(4))
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid device and create info; the caller destroys what it gets.
        unsafe {
            let buf = d
                .create_buffer(&info, None)
                .map_err(vk_err("vkCreateBuffer"))?;
            let req = d.get_buffer_memory_requirements(buf);
            let Some((ty, flags)) = prefs
                .iter()
                .find_map(|&f| self.memory_type(req.memory_type_bits, f).map(|t| (t, f)))
            else {
                d.destroy_buffer(buf, None);
                return Err(GpuError::Missing {
                    device: self.name.clone(),
                    what: "a suitable memory type for a buffer",
                });
            };
            let alloc = vk::MemoryAllocateInfo::default()
                .allocation_size(req.size)
                .memory_type_index(ty);
            let mem = match d.allocate_memory(&alloc, None) {
                Ok(m) => m,
                Err(code) => {
                    d.destroy_buffer(buf, None);
                    return Err(GpuError::Vk {
                        what: "vkAllocateMemory",
                        code,
                    });
                }
            };
            if let Err(code) = d.bind_buffer_memory(buf, mem, 0) {
                d.destroy_buffer(buf, None);
                d.free_memory(mem, None);
                return Err(GpuError::Vk {
                    what: "vkBindBufferMemory",
                    code,
                });
            }
            Ok((buf, mem, flags))
        }
    }

    /// A device-local buffer holding `data`: written through a mapping where device-local
    /// memory is host-visible (lavapipe, resizable BAR), else through a staging buffer.
    pub(crate) fn upload(
        &self,
        data: &[u8],
        usage: vk::BufferUsageFlags,
    ) -> Result<(vk::Buffer, vk::DeviceMemory), GpuError> {
        use vk::MemoryPropertyFlags as M;
        let d = &self.device;
        let direct = M::DEVICE_LOCAL | M::HOST_VISIBLE | M::HOST_COHERENT;
        let prefs: &[M] = if self.staging_uploads {
            &[M::DEVICE_LOCAL]
        } else {
            &[direct, M::DEVICE_LOCAL]
        };
        let (buf, mem, flags) = self.buffer(
            data.len() as u64,
            usage | vk::BufferUsageFlags::TRANSFER_DST,
            prefs,
        )?;
        self.staged.fetch_add(
            u64::from(flags != direct),
            std::sync::atomic::Ordering::Relaxed,
        );
        if flags == direct {
            // SAFETY: host-visible, coherent memory of at least `data.len()` bytes.
            unsafe {
                let p = d
                    .map_memory(mem, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())
                    .map_err(vk_err("vkMapMemory"))?;
                std::ptr::copy_nonoverlapping(data.as_ptr(), p.cast::<u8>(), data.len());
                d.unmap_memory(mem);
            }
            return Ok((buf, mem));
        }
        let (staging, smem, _) = self.buffer(
            data.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            &[M::HOST_VISIBLE | M::HOST_COHERENT],
        )?;
        // SAFETY: as above; the copy completes before the staging buffer is destroyed.
        let r = unsafe {
            d.map_memory(smem, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())
                .map_err(vk_err("vkMapMemory"))
                .map(|p| {
                    std::ptr::copy_nonoverlapping(data.as_ptr(), p.cast::<u8>(), data.len());
                    d.unmap_memory(smem);
                })
                .and_then(|()| {
                    self.one_shot(|cb| {
                        let region = vk::BufferCopy::default().size(data.len() as u64);
                        d.cmd_copy_buffer(cb, staging, buf, &[region]);
                    })
                })
        };
        // SAFETY: idle after one_shot.
        unsafe {
            d.destroy_buffer(staging, None);
            d.free_memory(smem, None);
        }
        r.map(|()| (buf, mem))
    }

    /// Records `f` into a fresh command buffer, submits it and waits.
    pub(crate) fn one_shot(&self, f: impl FnOnce(vk::CommandBuffer)) -> Result<(), GpuError> {
        let d = &self.device;
        let info = vk::CommandBufferAllocateInfo::default()
            .command_pool(self.pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: valid pool; the buffer is freed after the wait.
        unsafe {
            let cb = d
                .allocate_command_buffers(&info)
                .map_err(vk_err("vkAllocateCommandBuffers"))?[0];
            let begin = vk::CommandBufferBeginInfo::default()
                .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
            let r = d
                .begin_command_buffer(cb, &begin)
                .map_err(vk_err("vkBeginCommandBuffer"))
                .and_then(|()| {
                    f(cb);
                    d.end_command_buffer(cb)
                        .map_err(vk_err("vkEndCommandBuffer"))
                })
                .and_then(|()| {
                    let cbs = [cb];
                    let submit = vk::SubmitInfo::default().command_buffers(&cbs);
                    d.queue_submit(self.queue, &[submit], vk::Fence::null())
                        .map_err(vk_err("vkQueueSubmit"))
                })
                .and_then(|()| {
                    d.queue_wait_idle(self.queue)
                        .map_err(vk_err("vkQueueWaitIdle"))
                });
            d.free_command_buffers(self.pool, &[cb]);
            r
        }
    }
}

impl Drop for Gpu {
    fn drop(&mut self) {
        // SAFETY: owners of device objects (the distance module) are dropped before the Gpu
        // (they hold it); wait, then destroy the pool. The fields' guards then destroy the
        // device, the messenger and the instance, in that order.
        unsafe {
            let _ = self.device.device_wait_idle();
            self.device.destroy_command_pool(self.pool, None);
        }
    }
}
