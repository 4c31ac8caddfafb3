//! Display-stage sinks: nothing (benchmarks), the last frame in memory (the `render` command,
//! tests), a PNG sequence. The viewer's window is another sink, in its own crate.

use std::path::{Path, PathBuf};

use crate::stages::{Sink, StageError};
use crate::workspace::Workspace;

/// Discards frames: what a benchmark measures is the pipeline without output.
#[derive(Clone, Copy, Debug, Default)]
pub struct NullSink;

impl Sink for NullSink {
    fn show(&mut self, _ws: &Workspace) -> Result<(), StageError> {
        Ok(())
    }
}

/// Keeps the last frame shown, row-major, in buffers reused from frame to frame.
#[derive(Clone, Debug, Default)]
pub struct Capture {
    /// Frame number of the last frame (`None` before the first).
    pub frame: Option<u64>,
    /// Its size.
    pub size: (u32, u32),
    /// RGBA8, row-major, row 0 at the top.
    pub rgba: Vec<u8>,
    /// Hit distance per pixel, -1 for a miss.
    pub t_hit: Vec<f32>,
}

impl Sink for Capture {
    fn show(&mut self, ws: &Workspace) -> Result<(), StageError> {
        let (w, h) = (ws.color.width, ws.color.height);
        let n = w as usize * h as usize;
        self.rgba.resize(4 * n, 0);
        self.t_hit.resize(n, -1.0);
        ws.color.write_rgba(&mut self.rgba);
        ws.color.write_t_hit(&mut self.t_hit);
        self.size = (w, h);
        self.frame = Some(ws.frame);
        Ok(())
    }
}

/// A sink that cannot write.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    /// The output folder is missing or not a folder.
    #[error("{}: not a directory", .0.display())]
    NotADirectory(PathBuf),
    /// A frame's file could not be written.
    #[error("{}: cannot write: {cause}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
}

/// Writes every frame as `DIR/frame_NNNNN.png` (each file written whole, then renamed into
/// place), box-filtering `supersample x supersample` blocks in linear light first.
pub struct PngSequence {
    dir: PathBuf,
    supersample: u32,
    full: Vec<u8>,
    out: Vec<u8>,
}

impl PngSequence {
    /// A sequence into `dir`, which must exist.
    pub fn new(dir: &Path, supersample: u32) -> Result<Self, SinkError> {
        if !dir.is_dir() {
            return Err(SinkError::NotADirectory(dir.to_path_buf()));
        }
        Ok(PngSequence {
            dir: dir.to_path_buf(),
            supersample: supersample.max(1),
            full: Vec::new(),
            out: Vec::new(),
        })
    }

    /// The file frame `frame` is written to.
    pub fn path_of(&self, frame: u64) -> PathBuf {
        self.dir.join(format!("frame_{frame:05}.png"))
    }
}

impl Sink for PngSequence {
    fn show(&mut self, ws: &Workspace) -> Result<(), StageError> {
        let (w, h) = (ws.color.width, ws.color.height);
        self.full.resize(4 * w as usize * h as usize, 0);
        ws.color.write_rgba(&mut self.full);
        let n = self.supersample;
        let (ow, oh) = (w / n, h / n);
        let rgba = if n > 1 {
            downsample_into(&self.full, w, n, &mut self.out);
            &self.out
        } else {
            &self.full
        };
        let path = self.path_of(ws.frame);
        write_png_with(&path, ow, oh, rgba, png::Compression::Fast)
            .map_err(|cause| SinkError::Write { path, cause })?;
        Ok(())
    }
}

/// Writes an RGBA8 image as a PNG (RGB when every pixel is opaque; to a temporary beside
/// `path`, then renamed).
pub fn write_png(path: &Path, w: u32, h: u32, rgba: &[u8]) -> std::io::Result<()> {
    write_png_with(path, w, h, rgba, png::Compression::Balanced)
}

/// [`write_png`] at a chosen compression: the sequence sink takes `Fast`, since it runs on the
/// display stage's time (an 800x600 Puget Sound frame: 13 ms against 235 ms for `Balanced`,
/// on the 2-core development machine).
fn write_png_with(
    path: &Path,
    w: u32,
    h: u32,
    rgba: &[u8],
    compression: png::Compression,
) -> std::io::Result<()> {
    // An opaque image (every frame the casters shade) goes out as RGB: a quarter fewer bytes
    // to filter and compress. Measured on an 800x600 frame of the Puget Sound flight, `Fast`:
    // 9.8 ms and 404 kB as RGB against 21 ms and 480 kB as RGBA.
    let rgb = rgba
        .chunks_exact(4)
        .all(|p| p[3] == 255)
        .then(|| opaque_rgb(rgba));
    let (data, colour) = match &rgb {
        Some(rgb) => (rgb.as_slice(), png::ColorType::Rgb),
        None => (rgba, png::ColorType::Rgba),
    };
    hc_field::write_atomically(path, |out| {
        let mut enc = png::Encoder::new(out, w, h);
        enc.set_compression(compression);
        enc.set_color(colour);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(std::io::Error::other)?;
        wr.write_image_data(data).map_err(std::io::Error::other)?;
        wr.finish().map_err(std::io::Error::other)
    })
}

/// The RGB bytes of an RGBA8 image (its alpha dropped).
fn opaque_rgb(rgba: &[u8]) -> Vec<u8> {
    let mut rgb = vec![0u8; rgba.len() / 4 * 3];
    for (d, s) in rgb.chunks_exact_mut(3).zip(rgba.chunks_exact(4)) {
        d.copy_from_slice(&s[..3]);
    }
    rgb
}

/// Box filter of `n x n` blocks of an RGBA8 image `w` pixels wide, averaged in linear light,
/// into `out` (resized to the smaller image).
pub fn downsample_into(rgba: &[u8], w: u32, n: u32, out: &mut Vec<u8>) {
    let to_lin = hc_field::srgb::to_linear;
    let (w, n) = (w as usize, n.max(1) as usize);
    let h = rgba.len() / 4 / w.max(1);
    let (ow, oh) = (w / n, h / n);
    out.clear();
    out.resize(4 * ow * oh, 255);
    for y in 0..oh {
        for x in 0..ow {
            let mut acc = [0f32; 3];
            for dy in 0..n {
                for dx in 0..n {
                    let i = 4 * ((y * n + dy) * w + x * n + dx);
                    for k in 0..3 {
                        acc[k] += to_lin(rgba[i + k]);
                    }
                }
            }
            for k in 0..3 {
                out[4 * (y * ow + x) + k] = hc_cast::shade::to_srgb8(acc[k] / (n * n) as f32);
            }
        }
    }
}
