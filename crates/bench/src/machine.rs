//! The machine a run measured: recorded with every result.

use serde::Serialize;

/// CPU, memory and Vulkan device.
#[derive(Serialize, Clone)]
pub(crate) struct Machine {
    pub cpu: String,
    pub cores: usize,
    pub memory_bytes: u64,
    pub os: String,
    pub vulkan_device: String,
    pub vulkan_kind: String,
    pub vulkan_driver: String,
    pub host: String,
}

impl Machine {
    pub(crate) fn probe(gpu: Option<&hc_gpu::Gpu>) -> Machine {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let cpu = cpuinfo
            .lines()
            .find_map(|l| l.strip_prefix("model name"))
            .and_then(|l| l.split_once(':'))
            .map_or_else(
                || std::env::consts::ARCH.to_string(),
                |(_, v)| v.trim().to_string(),
            );
        let memory_bytes = crate::mem::total_memory().unwrap_or(0);
        let os = std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .map(|v| format!("{} {}", std::env::consts::OS, v.trim()))
            .unwrap_or_else(|_| std::env::consts::OS.to_string());
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|v| v.trim().to_string())
            .unwrap_or_default();
        let (vulkan_device, vulkan_kind, vulkan_driver) = match gpu {
            Some(g) => (
                g.name().to_string(),
                g.kind().name().to_string(),
                g.driver().to_string(),
            ),
            None => ("none".into(), "none".into(), "none".into()),
        };
        Machine {
            cpu,
            cores: hc_jobs::available_threads(),
            memory_bytes,
            os,
            vulkan_device,
            vulkan_kind,
            vulkan_driver,
            host,
        }
    }

    /// One line for reports.
    pub(crate) fn line(&self) -> String {
        format!(
            "{} ({} cores), {} RAM, {}; Vulkan: {} ({}, {})",
            self.cpu,
            self.cores,
            crate::mem::bytes(self.memory_bytes),
            self.os,
            self.vulkan_device,
            self.vulkan_kind,
            self.vulkan_driver
        )
    }
}
