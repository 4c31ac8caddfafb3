//! Writing a file so that readers see either the old file or the complete new one, never a
//! partial output: into a temporary file beside the target, synced, then renamed over it.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Removes the temporary file unless the write completed (also when `write` panics).
struct TempGuard {
    path: PathBuf,
    done: bool,
}

impl Drop for TempGuard {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Runs `write` on a buffered temporary file in `path`'s directory, then syncs it and renames
/// it to `path`. On any error (or panic) the temporary file is removed and an existing `path`
/// is left as it was.
pub fn write_atomically<T>(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<T>,
) -> std::io::Result<T> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let mut guard = TempGuard {
        path: tmp.clone(),
        done: false,
    };
    let mut w = BufWriter::with_capacity(1 << 20, File::create(&tmp)?);
    let value = write(&mut w)?;
    let file = w.into_inner().map_err(|e| e.into_error())?;
    file.sync_all()?;
    drop(file);
    std::fs::rename(&tmp, path)?;
    guard.done = true;
    Ok(value)
}
