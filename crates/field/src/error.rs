//! The one error type of this crate: every variant names the file it is about.

use std::path::PathBuf;

/// Why a height field, texture or pack could not be read or written.
///
/// Each variant carries the path of the file concerned, so the message printed by a tool is
/// one line that says which file and what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum FieldError {
    /// The operating system refused to open, read, write or rename a file.
    #[error("{}: {what}: {cause}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// What was being done (`"cannot open"`, `"cannot write"`, ...).
        what: &'static str,
        /// The underlying error (part of the message, so not also reported as a source: the
        /// tools print one line).
        cause: std::io::Error,
    },
    /// The file ends before the data its header promises.
    #[error("{}: truncated: {detail}", path.display())]
    Truncated {
        /// The file concerned.
        path: PathBuf,
        /// Expected against actual sizes.
        detail: String,
    },
    /// The file does not start with the magic bytes of the expected format.
    #[error("{}: not a {format} file (wrong magic bytes)", path.display())]
    BadMagic {
        /// The file concerned.
        path: PathBuf,
        /// The format that was expected.
        format: &'static str,
    },
    /// The pack was written by a version of the format this build cannot read.
    #[error("{}: pack format version {found} is not supported (this build reads version {supported})", path.display())]
    UnsupportedVersion {
        /// The file concerned.
        path: PathBuf,
        /// The version in the file.
        found: u32,
        /// The version this build reads and writes.
        supported: u32,
    },
    /// Width or depth is zero, or their product (in bytes) does not fit in memory addresses.
    #[error("{}: bad dimensions {width} x {depth}: {why}", path.display())]
    BadDimensions {
        /// The file concerned.
        path: PathBuf,
        /// Columns as stated by the file or the command line.
        width: u64,
        /// Rows as stated by the file or the command line.
        depth: u64,
        /// Why they are rejected.
        why: &'static str,
    },
    /// The data decodes but is not something this crate can use (colour where heights were
    /// expected, an unsupported sample type, inconsistent metadata...).
    #[error("{}: {detail}", path.display())]
    Unsupported {
        /// The file concerned.
        path: PathBuf,
        /// What is unsupported.
        detail: String,
    },
    /// The file is malformed: a parse error, a short row, a bad header value.
    #[error("{}: {detail}", path.display())]
    Malformed {
        /// The file concerned.
        path: PathBuf,
        /// What is malformed, with its position when known.
        detail: String,
    },
    /// Heights that cannot be used: NaN or infinite samples, or no-data samples under the
    /// `reject` policy, or a field with no valid sample at all.
    #[error("{}: {detail}", path.display())]
    BadHeights {
        /// The file concerned.
        path: PathBuf,
        /// How many samples and where the first one is.
        detail: String,
    },
    /// A section's checksum does not match its contents.
    #[error("{}: section {section} is corrupt (crc32 {found:08x}, header says {expected:08x})", path.display())]
    Checksum {
        /// The file concerned.
        path: PathBuf,
        /// Name of the section.
        section: String,
        /// Checksum computed from the file.
        found: u32,
        /// Checksum recorded in the header.
        expected: u32,
    },
    /// A section that bounds the surface (a max-pyramid or cell-mipmap level) does not match
    /// its checksum: every method that trusts the bound could skip real hits, so the pack is
    /// refused for rendering.
    #[error("{}: section {section} is corrupt (crc32 {found:08x}, header says {expected:08x}); a damaged bound can hide real hits, so the pack is not used: make it again with `heightcast prep`", path.display())]
    DamagedBound {
        /// The file concerned.
        path: PathBuf,
        /// Name of the section.
        section: String,
        /// Checksum computed from the file.
        found: u32,
        /// Checksum recorded in the header.
        expected: u32,
    },
    /// An image (height map or texture) could not be decoded.
    #[error("{}: cannot decode image: {detail}", path.display())]
    Decode {
        /// The file concerned.
        path: PathBuf,
        /// The decoder's message.
        detail: String,
    },
}

impl FieldError {
    /// A [`FieldError::Io`] about `path`: what was being done, and the system's error.
    pub fn io(path: impl Into<PathBuf>, what: &'static str, source: std::io::Error) -> Self {
        FieldError::Io {
            path: path.into(),
            what,
            cause: source,
        }
    }
    /// A [`FieldError::Malformed`] about `path`.
    pub fn malformed(path: impl Into<PathBuf>, detail: impl Into<String>) -> Self {
        FieldError::Malformed {
            path: path.into(),
            detail: detail.into(),
        }
    }
    /// A [`FieldError::Unsupported`] about `path`.
    pub fn unsupported(path: impl Into<PathBuf>, detail: impl Into<String>) -> Self {
        FieldError::Unsupported {
            path: path.into(),
            detail: detail.into(),
        }
    }
}

/// Result with [`FieldError`].
pub type Result<T, E = FieldError> = std::result::Result<T, E>;
