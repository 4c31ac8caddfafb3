//! Baking shadows for one sun direction: a sweep of horizon heights across the field, away
//! from the sun, line by line (O(samples), no ray per sample).
//!
//! Lines run across the axis closer to the sun's horizontal direction. Moving one line away
//! from the sun moves the view back towards it by `(dx, 1)` (or `(1, dz)`) samples; the
//! horizon height there — the height a sun ray must clear — is interpolated linearly on the
//! previous line and drops by `tan(elevation)` times the step's length. A sample is shadowed
//! when that horizon is above it; its own line's horizon is the higher of the two.

use hc_field::{HeightField, ShadowMask, Sun};

/// The shadow mask of `field` for `sun` (255 lit, 0 shadowed).
///
/// # Panics
/// If the sun is not above the horizon (callers validate the option first).
pub fn bake_shadows(field: &HeightField, sun: Sun) -> ShadowMask {
    assert!(sun.elevation_deg > 0.0 && sun.elevation_deg <= 90.0);
    let g = field.grid();
    let (w, d) = (g.width() as usize, g.depth() as usize);
    let [sx, _, sz] = sun.dir();
    let tan_e = sun.elevation_deg.to_radians().tan();
    let cell = field.cell() as f32;
    let mut lit = vec![255u8; w * d];
    // Rows (lines of constant z) when the sun is more north or south than east or west.
    let along_z = sz.abs() >= sx.abs();
    let (n_lines, n_across) = if along_z { (d, w) } else { (w, d) };
    let (main, other) = if along_z { (sz, sx) } else { (sx, sz) };
    if main.abs() < 1e-6 {
        return ShadowMask::new(w as u32, d as u32, sun, lit); // sun overhead
    }
    // Towards the sun: the line index changes by `toward`, the position across by `shift`.
    let toward: isize = if main > 0.0 { 1 } else { -1 };
    let shift = other / main.abs();
    let drop = tan_e * cell * (1.0 + shift * shift).sqrt();
    let height = |line: usize, k: usize| {
        if along_z {
            g.get(k as u32, line as u32)
        } else {
            g.get(line as u32, k as u32)
        }
    };
    let mut prev = vec![f32::NEG_INFINITY; n_across];
    let mut cur = vec![0f32; n_across];
    // Start at the line nearest the sun.
    let lines: Vec<usize> = if toward > 0 {
        (0..n_lines).rev().collect()
    } else {
        (0..n_lines).collect()
    };
    for (i, &line) in lines.iter().enumerate() {
        for (k, c) in cur.iter_mut().enumerate() {
            let h = height(line, k);
            let horizon = if i == 0 {
                f32::NEG_INFINITY
            } else {
                let x = k as f32 + shift;
                if x < 0.0 || x > (n_across - 1) as f32 {
                    f32::NEG_INFINITY
                } else {
                    let k0 = (x.floor() as usize).min(n_across - 1);
                    let k1 = (k0 + 1).min(n_across - 1);
                    let f = x - k0 as f32;
                    (prev[k0] + (prev[k1] - prev[k0]) * f) - drop
                }
            };
            if horizon > h {
                let idx = if along_z { line * w + k } else { k * w + line };
                lit[idx] = 0;
            }
            *c = h.max(horizon);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    ShadowMask::new(w as u32, d as u32, sun, lit)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hc_field::{Grid, Quant};

    #[test]
    fn a_wall_shadows_the_side_away_from_the_sun() {
        // A 10 m wall along column 10 of flat ground; sun in the east (+x) at 45 degrees: the
        // wall hides the samples less than 10 m west of it (at 10 m the ray just grazes the
        // ground), and none east of it.
        let (w, d) = (30u32, 5u32);
        let q: Vec<u16> = (0..w * d)
            .map(|i| if i % w == 10 { 10 } else { 0 })
            .collect();
        let field = HeightField::new(Grid::from_row_major_u16(w, d, &q, Quant::IDENTITY, 0), 1.0);
        let m = bake_shadows(
            &field,
            Sun {
                azimuth_deg: 90.0,
                elevation_deg: 45.0,
            },
        );
        for c in 0..w {
            let shadowed = m.at(c, 2) == 0;
            assert_eq!(shadowed, (1..10).contains(&c), "col {c}");
        }
        // Sun in the west: the other side.
        let m = bake_shadows(
            &field,
            Sun {
                azimuth_deg: 270.0,
                elevation_deg: 45.0,
            },
        );
        assert!(m.at(15, 2) == 0 && m.at(5, 2) == 255 && m.at(21, 2) == 255);
        // Sun from the north over a wall along row 2: rows south of it are shadowed.
        let q: Vec<u16> = (0..w * d).map(|i| if i / w == 1 { 3 } else { 0 }).collect();
        let field = HeightField::new(Grid::from_row_major_u16(w, d, &q, Quant::IDENTITY, 0), 1.0);
        let m = bake_shadows(
            &field,
            Sun {
                azimuth_deg: 0.0,
                elevation_deg: 60.0,
            },
        );
        assert!(m.at(5, 2) == 0 && m.at(5, 0) == 255);
    }
}
