//! Baking normals: per sample the gradient smooth shading starts from
//! ([`hc_field::vertex_gradient`] on the stored heights, so the same numbers the casters would
//! compute), rounded to half floats ([`hc_field::encode_gradient`]), rows in parallel.

use hc_field::{GridView, HeightField, NormalMap, TypedView, encode_gradient, vertex_gradient};
use rayon::prelude::*;

/// The baked normals of `field`.
pub fn bake_normals(field: &HeightField) -> NormalMap {
    let g = field.grid();
    let (w, d) = (g.width(), g.depth());
    let cell = field.cell() as f32;
    fn rows<S: hc_field::Sample>(v: &TypedView<'_, S>, w: u32, d: u32, cell: f32) -> Vec<u32> {
        let mut out = vec![0u32; w as usize * d as usize];
        out.par_chunks_mut(w as usize)
            .enumerate()
            .for_each(|(r, row)| {
                for (c, word) in row.iter_mut().enumerate() {
                    let (gx, gz) = vertex_gradient(v, c as u32, r as u32, cell);
                    *word = encode_gradient(gx, gz);
                }
            });
        out
    }
    let words = match g.view() {
        GridView::U16(v) => rows(&v, w, d, cell),
        GridView::F32(v) => rows(&v, w, d, cell),
    };
    NormalMap::new(w, d, words)
}

#[cfg(test)]
mod tests {
    use super::bake_normals;
    use hc_field::{Grid, HeightField, Quant, decode_gradient, vertex_gradient};

    /// Every baked gradient is the computed one rounded to half floats: within half a unit in
    /// the last place of a half (2^-11 relative) or the smallest half step.
    #[test]
    fn baked_gradients_are_the_computed_ones_rounded() {
        let (w, d) = (37u32, 23u32);
        let q: Vec<u16> = (0..w * d)
            .map(|i| ((i * 7919 + (i / w) * 131) % 4000) as u16)
            .collect();
        let f = HeightField::new(
            Grid::from_row_major_u16(
                w,
                d,
                &q,
                Quant {
                    scale: 0.25,
                    offset: -30.0,
                },
                2,
            ),
            3.0,
        );
        let m = bake_normals(&f);
        let hc_field::GridView::U16(v) = f.grid().view() else {
            panic!("u16 grid")
        };
        for r in 0..d {
            for c in 0..w {
                let (gx, gz) = vertex_gradient(&v, c, r, 3.0);
                let (bx, bz) = decode_gradient(m.words()[(r * w + c) as usize]);
                for (g, b) in [(gx, bx), (gz, bz)] {
                    let tol = (g.abs() * 2f32.powi(-11)).max(3.0e-8);
                    assert!((g - b).abs() <= tol, "({c}, {r}): {g} baked as {b}");
                }
                assert_eq!(m.gradient(c, r), (bx, bz));
            }
        }
    }
}
