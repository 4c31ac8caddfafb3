//! Baked normals: per sample the height gradient `(dy/dx, dy/dz)` the casters' smooth normals
//! start from (central differences, one-sided at the edges: [`vertex_gradient`], the one place
//! that formula lives), each component rounded to the nearest IEEE half float, packed in one
//! little-endian `u32` (`dy/dx` in the low 16 bits), row-major. Written by `prep --normals`,
//! stored in the pack, read by the `baked` normal source: one fetch a corner instead of four
//! height fetches, and the same bilinear blend of the corners' gradients as `smooth`.
//!
//! Decoding clamps each component into the finite half range (a NaN to its low end), the same
//! arithmetic in every kernel, so that no value in a pack from elsewhere can carry a NaN or an
//! infinity into shading.

use std::sync::Arc;

use crate::grid::{Sample, Store, TypedView};

/// The largest finite half float: decoded gradients are clamped to `[-MAX_GRADIENT,
/// MAX_GRADIENT]`.
pub const MAX_GRADIENT: f32 = 65504.0;

/// Gradient `(dy/dx, dy/dz)` of `v` at sample `(c, r)` by central differences, one-sided at
/// the edges, for cells `cell` world units apart (what smooth shading normals blend).
#[inline]
pub fn vertex_gradient<S: Sample>(v: &TypedView<'_, S>, c: u32, r: u32, cell: f32) -> (f32, f32) {
    let (w, d) = (v.width(), v.depth());
    let (c0, c1) = (c.saturating_sub(1), (c + 1).min(w - 1));
    let (r0, r1) = (r.saturating_sub(1), (r + 1).min(d - 1));
    let gx = (v.get(c1, r) - v.get(c0, r)) / ((c1 - c0).max(1) as f32 * cell);
    let gz = (v.get(c, r1) - v.get(c, r0)) / ((r1 - r0).max(1) as f32 * cell);
    (gx, gz)
}

/// One gradient as stored: both components rounded to the nearest half float.
pub fn encode_gradient(gx: f32, gz: f32) -> u32 {
    let h = |x: f32| u32::from(half::f16::from_f32(x).to_bits());
    h(gx) | (h(gz) << 16)
}

/// One half float, widened exactly, clamped to the finite range (NaN to `-MAX_GRADIENT`: as
/// `max` then `min` do it with the value first, in every kernel).
#[inline]
#[allow(clippy::manual_clamp)] // `clamp` keeps a NaN; `max` then `min` make it the low end
pub fn decode_half(bits: u16) -> f32 {
    half::f16::from_bits(bits)
        .to_f32()
        .max(-MAX_GRADIENT)
        .min(MAX_GRADIENT)
}

/// A stored gradient, decoded: `(dy/dx, dy/dz)`.
#[inline]
pub fn decode_gradient(word: u32) -> (f32, f32) {
    (decode_half(word as u16), decode_half((word >> 16) as u16))
}

/// A `W x D` map of baked gradients, row-major.
#[derive(Clone)]
pub struct NormalMap {
    width: u32,
    depth: u32,
    words: Store<u32>,
}

impl NormalMap {
    /// A map from row-major words ([`encode_gradient`]).
    ///
    /// # Panics
    /// If `words.len() != width * depth`.
    pub fn new(width: u32, depth: u32, words: Vec<u32>) -> Self {
        assert_eq!(words.len(), width as usize * depth as usize);
        NormalMap {
            width,
            depth,
            words: Store::Owned(Arc::new(words)),
        }
    }
    pub(crate) fn from_store(width: u32, depth: u32, words: Store<u32>) -> Self {
        NormalMap {
            width,
            depth,
            words,
        }
    }
    /// Columns.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Rows.
    pub fn depth(&self) -> u32 {
        self.depth
    }
    /// The stored words, row-major (for kernels that gather them).
    pub fn words(&self) -> &[u32] {
        self.words.as_slice()
    }
    /// The stored bytes (little-endian words).
    pub fn as_bytes(&self) -> &[u8] {
        bytemuck::cast_slice(self.words())
    }
    /// The gradient at sample `(col, row)`, decoded.
    #[inline]
    pub fn gradient(&self, col: u32, row: u32) -> (f32, f32) {
        decode_gradient(self.words()[row as usize * self.width as usize + col as usize])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halves_round_to_nearest_and_decode_exactly() {
        for x in [
            0.0f32, 1.0, -1.0, 0.1, -3.5e-3, 1234.5, 65504.0, -65504.0, 6.0e-8,
        ] {
            let (a, b) = decode_gradient(encode_gradient(x, -x));
            let tol = (x.abs() * 2f32.powi(-11)).max(6.0e-8);
            assert!((a - x).abs() <= tol && (b + x).abs() <= tol, "{x}: {a} {b}");
        }
        // Out of range and not a number: clamped into the finite range.
        assert_eq!(
            decode_gradient(encode_gradient(1e6, -1e6)),
            (65504.0, -65504.0)
        );
        assert_eq!(decode_half(0x7e00), -MAX_GRADIENT, "NaN");
        assert_eq!(decode_half(0x7c00), MAX_GRADIENT, "+inf");
        assert_eq!(decode_half(0xfc00), -MAX_GRADIENT, "-inf");
        // Every finite half decodes to itself.
        for bits in 0..=u16::MAX {
            let h = half::f16::from_bits(bits);
            if h.is_finite() {
                assert_eq!(decode_half(bits), h.to_f32());
            }
        }
    }

    /// Written into a pack and mapped back word for word; a map of another size than the
    /// field is refused by the reader, naming the file.
    #[test]
    fn packs_keep_baked_normals_and_refuse_a_wrong_size() {
        use crate::{
            CellMipmap, Grid, HeightField, MaxPyramid, Pack, PackContents, Quant, write_pack,
        };
        let dir = tempfile::tempdir().unwrap();
        let q: Vec<u16> = (0..12).collect();
        let field = HeightField::new(Grid::from_row_major_u16(4, 3, &q, Quant::IDENTITY, 0), 2.0);
        let (pyramid, mipmap) = (MaxPyramid::default(), CellMipmap::default());
        let words: Vec<u32> = (0..12)
            .map(|i| encode_gradient(i as f32 * 0.5, -(i as f32)))
            .collect();
        let map = NormalMap::new(4, 3, words.clone());
        let path = dir.path().join("n.hcf");
        let contents = PackContents {
            field: &field,
            pyramid: &pyramid,
            mipmap: &mipmap,
            texture: None,
            shadows: None,
            normals: Some(&map),
            tins: &[],
            source: "test".into(),
        };
        write_pack(&path, &contents).unwrap();
        let pack = Pack::open(&path).unwrap();
        pack.verify().unwrap();
        assert_eq!(pack.normals().map(|m| m.words().to_vec()), Some(words));
        assert_eq!(pack.normals().unwrap().gradient(3, 2), (5.5, -11.0));
        let wrong = NormalMap::new(3, 4, vec![0; 12]);
        let bad = dir.path().join("bad.hcf");
        let contents = PackContents {
            normals: Some(&wrong),
            ..contents
        };
        write_pack(&bad, &contents).unwrap();
        let e = Pack::open(&bad).unwrap_err().to_string();
        assert!(
            e.contains("bad.hcf") && e.contains("normals section size"),
            "{e}"
        );
    }
}
