//! This process's memory and the machine's: resident size and its peak, the RAM, and the
//! sizes users write (`--memory 2GiB`).

/// Resident memory now and its high-water mark (bytes), from `/proc/self/status`.
pub fn rss() -> Option<(u64, u64)> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let kib = |key: &str| -> Option<u64> {
        s.lines()
            .find_map(|l| l.strip_prefix(key))?
            .split_whitespace()
            .next()?
            .parse::<u64>()
            .ok()
            .map(|k| k * 1024)
    };
    Some((kib("VmRSS:")?, kib("VmHWM:")?))
}

/// Resets the high-water mark to the current resident size; false where the kernel cannot.
/// Freed heap memory is handed back to the kernel first: glibc keeps it resident (its mmap
/// threshold grows after large frees), and a prep that reused it would look nearly free.
pub fn reset_peak() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        unsafe extern "C" {
            fn malloc_trim(pad: usize) -> i32;
        }
        // SAFETY: glibc's malloc_trim only returns free memory to the kernel; no pointer is
        // passed and no live allocation is touched.
        unsafe {
            malloc_trim(0);
        }
    }
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The machine's RAM in bytes (`MemTotal`), if the kernel says.
pub fn total_memory() -> Option<u64> {
    std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        m.lines()
            .find_map(|l| l.strip_prefix("MemTotal:"))
            .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
            .map(|kib| kib * 1024)
    })
}

/// What `prep` may use when `--memory` is not given: half the machine's RAM (4 GiB where it
/// cannot be read).
pub fn default_budget() -> u64 {
    total_memory().map_or(4 << 30, |m| m / 2)
}

/// `"2GiB"`, `"512M"`, `"1.5G"`, `"4096"` (bytes) -> bytes.
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let times: u64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1,
        "k" | "kb" | "kib" => 1 << 10,
        "m" | "mb" | "mib" => 1 << 20,
        "g" | "gb" | "gib" => 1 << 30,
        "t" | "tb" | "tib" => 1 << 40,
        _ => {
            return Err(format!(
                "bad size '{s}': expected e.g. 2GiB, 512MiB or 1.5G"
            ));
        }
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("bad size '{s}': expected e.g. 2GiB, 512MiB or 1.5G"))?;
    let bytes = v * times as f64;
    if !(bytes.is_finite() && bytes >= 1.0) {
        return Err(format!("bad size '{s}': expected a positive size"));
    }
    Ok(bytes as u64)
}

/// `1536` -> `"1.5 KiB"`.
pub fn bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{n} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn sizes_parse() {
        assert_eq!(super::parse_size("2GiB"), Ok(2 << 30));
        assert_eq!(super::parse_size("512M"), Ok(512 << 20));
        assert_eq!(super::parse_size("1.5g"), Ok(3 << 29));
        assert_eq!(super::parse_size("4096"), Ok(4096));
        assert!(super::parse_size("lots").is_err());
        assert!(super::parse_size("0").is_err());
        assert!(super::parse_size("2 parsecs").is_err());
    }
}
