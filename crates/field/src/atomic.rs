//! Writing a file so that readers see either the old file or the complete new one, never a
//! partial output: into a temporary file beside the target, synced, then renamed over it.
//!
//! [`AtomicFile`] is the one mechanism; [`write_atomically`] wraps it for writers that stream
//! from the start, and the pack writer uses it directly for positioned writes.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A temporary file beside `target`, renamed over it by [`AtomicFile::commit`]; dropped
/// without committing (an error, a panic) it is removed and `target` is left as it was.
pub struct AtomicFile {
    tmp: PathBuf,
    target: PathBuf,
    file: Option<File>,
}

impl AtomicFile {
    /// Creates the temporary file in `target`'s directory (readable and writable, so that a
    /// writer can read back what it wrote).
    pub fn create(target: &Path) -> std::io::Result<AtomicFile> {
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "output".into());
        let dir = target
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)?;
        Ok(AtomicFile {
            tmp,
            target: target.to_path_buf(),
            file: Some(file),
        })
    }

    /// The temporary file.
    pub fn file(&self) -> &File {
        self.file
            .as_ref()
            .unwrap_or_else(|| unreachable!("the file is only taken by commit"))
    }

    /// Syncs the file and renames it over the target.
    pub fn commit(mut self) -> std::io::Result<()> {
        if let Some(f) = self.file.take() {
            f.sync_all()?;
        }
        std::fs::rename(&self.tmp, &self.target)?;
        // Renamed: nothing left to remove.
        self.tmp = PathBuf::new();
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        self.file.take();
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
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
    let out = AtomicFile::create(path)?;
    let mut w = BufWriter::with_capacity(1 << 20, out.file().try_clone()?);
    let value = write(&mut w)?;
    drop(w.into_inner().map_err(|e| e.into_error())?);
    out.commit()?;
    Ok(value)
}
