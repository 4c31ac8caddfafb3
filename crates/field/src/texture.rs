//! Colour textures draped over a field: RGBA8 (sRGB) with a full mip chain.

use std::sync::Arc;

use crate::grid::Store;
use crate::srgb;

/// Default largest side kept at import; larger textures lose their top mip levels.
pub const DEFAULT_MAX_TEXTURE_SIDE: u32 = 16384;

/// One mip level: `width x height` RGBA8 texels, row-major, row 0 at the field's row 0.
#[derive(Clone)]
pub struct MipLevel {
    width: u32,
    height: u32,
    texels: Store<u8>,
}

impl MipLevel {
    pub(crate) fn new(width: u32, height: u32, texels: Store<u8>) -> Self {
        MipLevel {
            width,
            height,
            texels,
        }
    }
    /// Texels per row.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Rows.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// RGBA8 bytes, `4 * width * height` of them.
    pub fn as_bytes(&self) -> &[u8] {
        self.texels.as_slice()
    }
    /// Texel `(x, y)` as RGBA.
    pub fn texel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = 4 * (y as usize * self.width as usize + x as usize);
        let b = &self.as_bytes()[i..i + 4];
        [b[0], b[1], b[2], b[3]]
    }
}

/// A texture with its mip chain, level 0 the finest, down to 1 x 1.
#[derive(Clone)]
pub struct Texture {
    levels: Vec<MipLevel>,
}

/// What texture import did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TextureReport {
    /// Size of the source image.
    pub source_size: (u32, u32),
    /// Size of level 0 as stored.
    pub stored_size: (u32, u32),
    /// `"kept at WxH"` or how it was reduced.
    pub action: String,
}

impl Texture {
    pub(crate) fn from_levels(levels: Vec<MipLevel>) -> Self {
        Texture { levels }
    }
    /// Mip levels, finest first.
    pub fn levels(&self) -> &[MipLevel] {
        &self.levels
    }
    /// Total bytes of all levels.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(|l| l.as_bytes().len()).sum()
    }

    /// A texture from RGBA8 texels, with its mip chain built (2x2 box filter in linear light,
    /// odd sides clamped), keeping only levels whose larger side is at most `max_side`.
    ///
    /// # Panics
    /// If `rgba.len() != 4 * width * height` or a side is zero.
    pub fn from_rgba8(width: u32, height: u32, rgba: Vec<u8>, max_side: u32) -> Self {
        assert!(width > 0 && height > 0);
        assert_eq!(rgba.len(), 4 * width as usize * height as usize);
        let mut levels = Vec::new();
        let (mut w, mut h, mut cur) = (width, height, rgba);
        loop {
            let next = (w > 1 || h > 1).then(|| downsample(w, h, &cur));
            if w.max(h) <= max_side.max(1) {
                levels.push(MipLevel::new(
                    w,
                    h,
                    Store::Owned(Arc::new(std::mem::take(&mut cur))),
                ));
            }
            match next {
                Some((nw, nh, v)) => (w, h, cur) = (nw, nh, v),
                None => break,
            }
        }
        Texture { levels }
    }
}

/// One 2x2 box-filter step (colour in linear light, alpha linear), odd sides clamped.
fn downsample(w: u32, h: u32, src: &[u8]) -> (u32, u32, Vec<u8>) {
    use rayon::prelude::{IndexedParallelIterator, ParallelIterator, ParallelSliceMut};
    let (nw, nh) = (w.div_ceil(2), h.div_ceil(2));
    let mut out = vec![0u8; 4 * nw as usize * nh as usize];
    out.par_chunks_mut(4 * nw as usize)
        .enumerate()
        .for_each(|(y, row)| {
            let y0 = (2 * y as u32).min(h - 1) as usize;
            let y1 = (2 * y as u32 + 1).min(h - 1) as usize;
            for x in 0..nw as usize {
                let x0 = (2 * x as u32).min(w - 1) as usize;
                let x1 = (2 * x as u32 + 1).min(w - 1) as usize;
                let px = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
                    .map(|(xx, yy)| 4 * (yy * w as usize + xx));
                for ch in 0..4 {
                    if ch < 3 {
                        let s: f32 = px.iter().map(|&i| srgb::to_linear(src[i + ch])).sum();
                        row[4 * x + ch] = srgb::from_linear(s / 4.0);
                    } else {
                        let s: u32 = px.iter().map(|&i| u32::from(src[i + 3])).sum();
                        row[4 * x + 3] = ((s + 2) / 4) as u8;
                    }
                }
            }
        });
    (nw, nh, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mip_chain_goes_to_one_texel_and_averages_in_linear_light() {
        // 3 x 2: black and white checker.
        let mut rgba = Vec::new();
        for i in 0..6 {
            let v = if i % 2 == 0 { 0 } else { 255 };
            rgba.extend([v, v, v, 255]);
        }
        let t = Texture::from_rgba8(3, 2, rgba, 1 << 20);
        let dims: Vec<_> = t.levels().iter().map(|l| (l.width(), l.height())).collect();
        assert_eq!(dims, vec![(3, 2), (2, 1), (1, 1)]);
        // Half black, half white in linear light is sRGB 188, not 128.
        let c = t.levels()[1].texel(0, 0)[0];
        assert!((186..=190).contains(&c), "{c}");
    }

    #[test]
    fn large_textures_lose_top_levels() {
        let t = Texture::from_rgba8(8, 4, vec![7; 4 * 32], 2);
        assert_eq!((t.levels()[0].width(), t.levels()[0].height()), (2, 1));
    }
}
