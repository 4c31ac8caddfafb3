//! A stored conservative TIN (issue 15): a triangulation of some of a field's samples whose
//! surface is on or above the full-resolution surface everywhere (built and lifted by
//! `hc_prep::build_tin`, which states why). The pack keeps one section a TIN: the vertices as
//! three f32 each (`x` = column, `z` = row, both whole numbers, exact in f32 for any side under
//! 2^24; `y` the lifted height, rounded up from the f64 the builder computed), then the
//! triangles as three u32 indices each, counter-clockwise in the `(x, z)` plane (a positive
//! `(b - a).x (c - a).z - (b - a).z (c - a).x`, as spade returns them).
//!
//! [`Tin::check`] is what a reader asks of a section before anything indexes it: indices in
//! range, finite heights, vertices on the field's sample lattice, every triangle of positive
//! area and counter-clockwise, and the triangles tiling the footprint exactly (every inner
//! edge shared by two triangles in opposite directions, every other edge on the footprint's
//! border, and their areas summing to the footprint's): a hole would let a ray through the
//! bounding volume.

use std::collections::HashMap;

/// A conservative TIN over a `W x D` field, in the field's cell units.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tin {
    /// `[x, z, y]`: column, row, lifted height.
    pub vertices: Vec<[f32; 3]>,
    /// Indices into `vertices`, counter-clockwise in the `(x, z)` plane (module text).
    pub triangles: Vec<[u32; 3]>,
    /// The largest distance of a sample from the TIN before lifting (height units).
    pub max_error: f32,
    /// The largest lift any vertex got (height units).
    pub max_lift: f32,
}

impl Tin {
    /// Bytes of the stored section: 12 a vertex, 12 a triangle.
    pub fn stored_len(vertices: usize, triangles: usize) -> u64 {
        12 * vertices as u64 + 12 * triangles as u64
    }

    /// The section's bytes (little-endian).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(
            Self::stored_len(self.vertices.len(), self.triangles.len()) as usize
        );
        for v in &self.vertices {
            for x in v {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        for t in &self.triangles {
            for i in t {
                b.extend_from_slice(&i.to_le_bytes());
            }
        }
        b
    }

    /// Reads a section of `vertices` and `triangles` (its length already checked against
    /// [`Tin::stored_len`]); nothing is checked here but the length: see [`Tin::check`].
    pub fn from_bytes(
        b: &[u8],
        vertices: usize,
        triangles: usize,
        max_error: f32,
        max_lift: f32,
    ) -> Option<Tin> {
        if b.len() as u64 != Self::stored_len(vertices, triangles) {
            return None;
        }
        let word = |k: usize| [b[4 * k], b[4 * k + 1], b[4 * k + 2], b[4 * k + 3]];
        let vs = (0..vertices)
            .map(|i| [0, 1, 2].map(|j| f32::from_le_bytes(word(3 * i + j))))
            .collect();
        let base = 3 * vertices;
        let ts = (0..triangles)
            .map(|i| [0, 1, 2].map(|j| u32::from_le_bytes(word(base + 3 * i + j))))
            .collect();
        Some(Tin {
            vertices: vs,
            triangles: ts,
            max_error,
            max_lift,
        })
    }

    /// Triangle count.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether it has no triangle (a field under 2 x 2 samples).
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Why this cannot be a TIN over a `width x depth` field, or `Ok` (module text).
    pub fn check(&self, width: u32, depth: u32) -> Result<(), TinError> {
        if width < 2 || depth < 2 {
            return if self.is_empty() {
                Ok(())
            } else {
                Err(TinError::NoArea { width, depth })
            };
        }
        let (xw, zd) = ((width - 1) as f32, (depth - 1) as f32);
        for (i, v) in self.vertices.iter().enumerate() {
            let [x, z, y] = *v;
            if !(y.is_finite()
                && x.fract() == 0.0
                && z.fract() == 0.0
                && (0.0..=xw).contains(&x)
                && (0.0..=zd).contains(&z))
            {
                return Err(TinError::Vertex { index: i, at: *v });
            }
        }
        let n = self.vertices.len();
        let mut edges: HashMap<(u32, u32), i32> =
            HashMap::with_capacity(3 * self.triangles.len() / 2 + 4);
        let mut area2 = 0.0f64;
        for (k, t) in self.triangles.iter().enumerate() {
            if t.iter().any(|&i| i as usize >= n) {
                return Err(TinError::Index {
                    triangle: k,
                    vertices: n,
                });
            }
            let p = t.map(|i| {
                let v = self.vertices[i as usize];
                (f64::from(v[0]), f64::from(v[1]))
            });
            let cross =
                (p[1].0 - p[0].0) * (p[2].1 - p[0].1) - (p[1].1 - p[0].1) * (p[2].0 - p[0].0);
            if cross <= 0.0 {
                return Err(TinError::Winding { triangle: k });
            }
            area2 += cross;
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
        }
        let full2 = 2.0 * f64::from(width - 1) * f64::from(depth - 1);
        if (area2 - full2).abs() > 1e-9 * full2 {
            return Err(TinError::Coverage {
                covered: area2 / 2.0,
                cells: full2 / 2.0,
            });
        }
        let on_border = |i: u32| {
            let v = self.vertices[i as usize];
            (v[0] == 0.0 || v[0] == xw, v[1] == 0.0 || v[1] == zd)
        };
        for (&(a, b), &count) in &edges {
            if count == 0 {
                continue;
            }
            // An edge used once: it must lie along the footprint's border.
            let (va, vb) = (self.vertices[a as usize], self.vertices[b as usize]);
            let along = (va[0] == vb[0] && on_border(a).0) || (va[1] == vb[1] && on_border(a).1);
            if count.abs() != 1 || !along {
                return Err(TinError::Edge { a, b });
            }
        }
        Ok(())
    }
}

/// Why a TIN cannot be one over its field ([`Tin::check`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TinError {
    /// Triangles over a field without cells.
    #[error("a {width} x {depth} field has no area to triangulate")]
    NoArea {
        /// Columns.
        width: u32,
        /// Rows.
        depth: u32,
    },
    /// A vertex off the samples, or of no finite height.
    #[error("vertex {index} at {at:?} is not a sample of the field with a finite height")]
    Vertex {
        /// Which.
        index: usize,
        /// Where (x, z, height).
        at: [f32; 3],
    },
    /// A vertex index past the vertices.
    #[error("triangle {triangle} indexes past the {vertices} vertices")]
    Index {
        /// Which triangle.
        triangle: usize,
        /// How many vertices there are.
        vertices: usize,
    },
    /// A triangle of no area or wound clockwise.
    #[error("triangle {triangle} has no area or the wrong winding")]
    Winding {
        /// Which.
        triangle: usize,
    },
    /// The triangles' area is not the field's.
    #[error("the triangles cover {covered} cells of the {cells} the field has")]
    Coverage {
        /// Cells' worth of area covered.
        covered: f64,
        /// The field's cells.
        cells: f64,
    },
    /// An edge of one triangle (or of three) inside the footprint.
    #[error(
        "edge {a}-{b} is not shared by two triangles and not on the border: a hole or an overlap"
    )]
    Edge {
        /// One end's vertex.
        a: u32,
        /// The other's.
        b: u32,
    },
}

/// Clips a convex polygon (points `[x, z]`) to `lo <= p[axis] <= hi` (Sutherland and
/// Hodgman's two half-planes): the TIN builder's cell-face polygons and the `cpu` source's
/// bucket lists both cut triangles this way.
pub fn clip_convex(poly: &[[f64; 2]], axis: usize, lo: f64, hi: f64) -> Vec<[f64; 2]> {
    let mut cur = poly.to_vec();
    for (bound, keep_above) in [(lo, true), (hi, false)] {
        let inside = |p: &[f64; 2]| {
            if keep_above {
                p[axis] >= bound
            } else {
                p[axis] <= bound
            }
        };
        let mut out = Vec::with_capacity(cur.len() + 2);
        for k in 0..cur.len() {
            let (a, b) = (cur[k], cur[(k + 1) % cur.len()]);
            if inside(&a) {
                out.push(a);
            }
            if inside(&a) != inside(&b) {
                let s = (bound - a[axis]) / (b[axis] - a[axis]);
                let mut p = [a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s];
                p[axis] = bound;
                out.push(p);
            }
        }
        cur = out;
        if cur.is_empty() {
            break;
        }
    }
    cur
}

#[cfg(test)]
mod tests {
    use super::{Tin, TinError};

    fn square() -> Tin {
        // A 3 x 3 field, 4 triangles around the centre sample.
        Tin {
            vertices: vec![
                [0.0, 0.0, 1.0],
                [2.0, 0.0, 1.0],
                [2.0, 2.0, 1.0],
                [0.0, 2.0, 1.0],
                [1.0, 1.0, 2.0],
            ],
            triangles: vec![[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]],
            max_error: 0.5,
            max_lift: 0.25,
        }
    }

    #[test]
    fn a_tiling_passes_and_round_trips() {
        let t = square();
        assert_eq!(t.check(3, 3), Ok(()));
        let b = t.to_bytes();
        assert_eq!(b.len() as u64, Tin::stored_len(5, 4));
        assert_eq!(Tin::from_bytes(&b, 5, 4, 0.5, 0.25), Some(t));
    }

    #[test]
    fn holes_overlaps_and_bad_vertices_are_refused() {
        let mut hole = square();
        hole.triangles.pop();
        assert!(matches!(hole.check(3, 3), Err(TinError::Coverage { .. })));
        let mut overlap = square();
        overlap.triangles[3] = [0, 1, 4];
        assert!(overlap.check(3, 3).is_err());
        let mut flipped = square();
        flipped.triangles[0] = [0, 4, 1];
        assert_eq!(flipped.check(3, 3), Err(TinError::Winding { triangle: 0 }));
        let mut past = square();
        past.triangles[0][1] = 9;
        assert!(matches!(
            past.check(3, 3),
            Err(TinError::Index { triangle: 0, .. })
        ));
        let mut nan = square();
        nan.vertices[4][2] = f32::NAN;
        assert!(matches!(
            nan.check(3, 3),
            Err(TinError::Vertex { index: 4, .. })
        ));
        let mut off = square();
        off.vertices[4][0] = 1.5;
        assert!(matches!(
            off.check(3, 3),
            Err(TinError::Vertex { index: 4, .. })
        ));
        assert!(
            square().check(4, 3).is_err(),
            "a TIN of another field's size"
        );
        // A vertex on the border splits the border edge: still a tiling.
        let mut split = square();
        split.vertices.push([1.0, 0.0, 1.0]);
        split.triangles[0] = [0, 5, 4];
        split.triangles.push([5, 1, 4]);
        assert_eq!(split.check(3, 3), Ok(()));
        // A T-junction inside: a vertex on an inner edge used by one side only leaves the
        // other side's edge unpaired.
        // Here the diagonal (0,0)-(2,2) below, and the centre on it above: areas and windings
        // are right, only the edges are not.
        let mut t_junction = square();
        t_junction.triangles = vec![[0, 1, 2], [0, 4, 3], [4, 2, 3]];
        let e = t_junction.check(3, 3).unwrap_err();
        assert!(matches!(e, TinError::Edge { .. }), "{e}");
        assert!(e.to_string().contains("hole or an overlap"));
    }
}
