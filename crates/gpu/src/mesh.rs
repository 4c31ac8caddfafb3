//! Bounding meshes (paper section 6.3.2): a pyramid level as indexed triangles, closed by
//! skirts down to below the field's lowest point and a floor, so that the mesh bounds a
//! volume and rays entering through its sides or from below are not lost.
//!
//! Every triangle is wound so that its normal (by the right-hand rule, `(b - a) x (c - a)`)
//! points out of the volume: the rasterizer's facing test then says whether a pixel's first
//! surface is an entry (front) or an exit (back: the eye is inside).

use glam::Vec3;
use hc_field::Grid;

/// A closed bounding mesh: vertices relative to `origin` (f32 stays precise near it).
#[derive(Clone, Debug, PartialEq)]
pub struct BoundMesh {
    /// World position the vertices are relative to (the footprint's centre, at the floor).
    pub origin: glam::DVec3,
    /// Vertices, `world - origin`.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles, three indices each, wound outwards.
    pub indices: Vec<u32>,
    /// The pyramid level it was built from (a TIN's: its number, `tin[level]`; proxies: 0).
    pub level: usize,
}

impl BoundMesh {
    /// The mesh of pyramid level `level` (its grid `grid`, vertex spacing `2^level * cell`),
    /// with the floor below `h_min` (the field's lowest point) by the same slack the `cpu`
    /// source uses.
    pub fn from_level(grid: &Grid, level: usize, cell: f64, h_min: f32) -> BoundMesh {
        let (w, d) = (grid.width().max(1), grid.depth().max(1));
        let spacing = cell * f64::from(1u32 << level);
        let (_, top) = grid.min_max();
        let slack = hc_cast::y_slack(h_min, top);
        let floor = f64::from(h_min - 2.0 * slack);
        let origin = glam::DVec3::new(
            f64::from(w - 1) * spacing * 0.5,
            floor,
            f64::from(d - 1) * spacing * 0.5,
        );
        let at = |i: u32, j: u32, y: f64| {
            let p = glam::DVec3::new(f64::from(i) * spacing, y, f64::from(j) * spacing) - origin;
            [p.x as f32, p.y as f32, p.z as f32]
        };
        let mut vertices = Vec::with_capacity((w * d + 2 * (w + d)) as usize);
        for j in 0..d {
            for i in 0..w {
                vertices.push(at(i, j, f64::from(grid.get(i, j))));
            }
        }
        let top_index = |i: u32, j: u32| j * w + i;
        let mut mesh = BoundMesh {
            origin,
            vertices,
            indices: Vec::with_capacity(
                (6 * (w - 1).max(1) * (d - 1).max(1) + 18 * (w + d)) as usize,
            ),
            level,
        };
        // The surface: two triangles a cell, split on the (c, r)-(c+1, r+1) diagonal as the
        // `triangles` surface of hc-cast (paper section 5's reduction bounds those).
        for r in 0..d.saturating_sub(1) {
            for c in 0..w.saturating_sub(1) {
                let (p00, p10, p01, p11) = (
                    top_index(c, r),
                    top_index(c + 1, r),
                    top_index(c, r + 1),
                    top_index(c + 1, r + 1),
                );
                mesh.push_tri(p00, p11, p10, Vec3::Y);
                mesh.push_tri(p00, p01, p11, Vec3::Y);
            }
        }
        let mut ring: Vec<u32> = Vec::new();
        ring.extend((0..w).map(|i| top_index(i, 0)));
        ring.extend((1..d).map(|j| top_index(w - 1, j)));
        ring.extend((0..w.saturating_sub(1)).rev().map(|i| top_index(i, d - 1)));
        ring.extend((1..d.saturating_sub(1)).rev().map(|j| top_index(0, j)));
        mesh.close(&ring);
        mesh
    }

    /// The mesh of a conservative TIN (issue 15; checked by `hc_field::Tin::check`, so its
    /// triangles tile the footprint and its border vertices, in order around it, are joined by
    /// its border edges) over a field of cell size `cell` whose lowest height is `h_min`,
    /// closed as [`BoundMesh::from_level`] closes a level. `level` is the TIN's number in the
    /// pack (`tin[level]`).
    pub fn from_tin(tin: &hc_field::Tin, level: usize, cell: f64, h_min: f32) -> BoundMesh {
        let (xw, zd) = tin
            .vertices
            .iter()
            .fold((0.0f32, 0.0f32), |(x, z), v| (x.max(v[0]), z.max(v[1])));
        let top = tin.vertices.iter().map(|v| v[2]).fold(h_min, f32::max);
        let slack = hc_cast::y_slack(h_min, top);
        let floor = f64::from(h_min - 2.0 * slack);
        let origin = glam::DVec3::new(
            f64::from(xw) * cell * 0.5,
            floor,
            f64::from(zd) * cell * 0.5,
        );
        let vertices = tin
            .vertices
            .iter()
            .map(|v| {
                let p = glam::DVec3::new(
                    f64::from(v[0]) * cell,
                    f64::from(v[2]),
                    f64::from(v[1]) * cell,
                ) - origin;
                [p.x as f32, p.y as f32, p.z as f32]
            })
            .collect();
        let mut mesh = BoundMesh {
            origin,
            vertices,
            indices: Vec::with_capacity(3 * tin.triangles.len() + 64),
            level,
        };
        for t in &tin.triangles {
            mesh.push_tri(t[0], t[1], t[2], Vec3::Y);
        }
        // The border vertices in order around the footprint: along z = 0 by x, x = xw by z,
        // z = zd by x falling, x = 0 by z falling (each corner once).
        let side = |v: &[f32; 3]| -> Option<(u8, f32)> {
            let [x, z, _] = *v;
            if z == 0.0 && x < xw {
                Some((0, x))
            } else if x == xw && z < zd {
                Some((1, z))
            } else if z == zd && x > 0.0 {
                Some((2, -x))
            } else if x == 0.0 && z > 0.0 {
                Some((3, -z))
            } else {
                None
            }
        };
        let mut ring: Vec<(u8, f32, u32)> = tin
            .vertices
            .iter()
            .enumerate()
            .filter_map(|(i, v)| side(v).map(|(s, k)| (s, k, i as u32)))
            .collect();
        ring.sort_by(|a, b| {
            (a.0, a.1)
                .partial_cmp(&(b.0, b.1))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let ring: Vec<u32> = ring.into_iter().map(|(_, _, i)| i).collect();
        mesh.close(&ring);
        mesh
    }

    /// Closes a surface whose border vertices (indices into `vertices`) go once around the
    /// footprint in `ring`: skirts from each border edge down to the floor (`y = 0` relative
    /// to `origin`), facing out of the footprint, and the floor.
    fn close(&mut self, ring: &[u32]) {
        let mut bottom_of = Vec::with_capacity(ring.len());
        for &top in ring {
            bottom_of.push(self.vertices.len() as u32);
            let [x, _, z] = self.vertices[top as usize];
            self.vertices.push([x, 0.0, z]);
        }
        let n = ring.len();
        if n >= 2 {
            for k in 0..n {
                let (ta, tb) = (ring[k], ring[(k + 1) % n]);
                if ta == tb {
                    continue;
                }
                let (ba, bb) = (bottom_of[k], bottom_of[(k + 1) % n]);
                // Outward: from the footprint's centre towards the edge's midpoint, level
                // (vertices are relative to the footprint's centre).
                let mid = (Vec3::from(self.vertices[ta as usize])
                    + Vec3::from(self.vertices[tb as usize]))
                    * 0.5;
                let out = Vec3::new(mid.x, 0.0, mid.z);
                self.push_tri(ta, tb, ba, out);
                self.push_tri(tb, bb, ba, out);
            }
        }
        // The floor: a fan from a vertex at the footprint's centre to every bottom edge of the
        // skirts (so its edges are theirs and the mesh stays closed, with no zero-area
        // triangle: a fan from a corner would put slivers along the borders, whose facing the
        // rasterizer may get either way).
        if n >= 3 {
            let centre = self.vertices.len() as u32;
            self.vertices.push([0.0, 0.0, 0.0]);
            for k in 0..n {
                self.push_tri(centre, bottom_of[k], bottom_of[(k + 1) % n], -Vec3::Y);
            }
        }
    }

    /// The closed mesh of a scene's proxies (issue 14): each box's 8 corners and 12
    /// triangles, wound out of the box, relative to the middle of all corners (f32 stays
    /// precise near it). A box with a vanishing side keeps its degenerate triangles, which
    /// cover no pixel; its other faces still bound it. `level` is 0: no pyramid level.
    pub fn from_boxes(boxes: &[hc_scene::OrientedBox]) -> BoundMesh {
        let (lo, hi) = boxes.iter().flat_map(|b| b.corners).fold(
            (glam::DVec3::INFINITY, glam::DVec3::NEG_INFINITY),
            |(lo, hi), c| (lo.min(c), hi.max(c)),
        );
        let origin = if boxes.is_empty() {
            glam::DVec3::ZERO
        } else {
            (lo + hi) * 0.5
        };
        let mut mesh = BoundMesh {
            origin,
            vertices: Vec::with_capacity(8 * boxes.len()),
            indices: Vec::with_capacity(36 * boxes.len()),
            level: 0,
        };
        for b in boxes {
            let first = mesh.vertices.len() as u32;
            mesh.vertices.extend(b.corners.map(|c| {
                let p = c - origin;
                [p.x as f32, p.y as f32, p.z as f32]
            }));
            let mid = b.corners.iter().sum::<glam::DVec3>() / 8.0;
            // Face `axis = side`: the corners whose bit `axis` is `side`, in a ring.
            for axis in [1u32, 2, 4] {
                let (u, v) = match axis {
                    1 => (2, 4),
                    2 => (4, 1),
                    _ => (1, 2),
                };
                for side in [0, axis] {
                    let q = [side, side | u, side | u | v, side | v];
                    let centre = q
                        .iter()
                        .map(|&i| b.corners[i as usize])
                        .sum::<glam::DVec3>()
                        / 4.0;
                    let out = (centre - mid).as_vec3();
                    let [a, b1, c, d] = q.map(|i| first + i);
                    mesh.push_tri(a, b1, c, out);
                    mesh.push_tri(a, c, d, out);
                }
            }
        }
        mesh
    }

    /// Appends triangle `(a, b, c)`, swapping two corners if needed so that its normal points
    /// along `outward` (degenerate triangles are kept as they are: they cover no pixel).
    fn push_tri(&mut self, a: u32, b: u32, c: u32, outward: Vec3) {
        let (pa, pb, pc) = (
            Vec3::from(self.vertices[a as usize]),
            Vec3::from(self.vertices[b as usize]),
            Vec3::from(self.vertices[c as usize]),
        );
        if (pb - pa).cross(pc - pa).dot(outward) < 0.0 {
            self.indices.extend_from_slice(&[a, c, b]);
        } else {
            self.indices.extend_from_slice(&[a, b, c]);
        }
    }

    /// Triangle count.
    pub fn triangles(&self) -> usize {
        self.indices.len() / 3
    }

    /// Bytes of vertices and indices (what the device holds).
    pub fn bytes(&self) -> usize {
        self.vertices.len() * 12 + self.indices.len() * 4
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::BoundMesh;
    use glam::Vec3;
    use hc_field::{Grid, Quant};
    use std::collections::HashMap;

    /// Closed and consistently wound: every edge is used exactly twice, once in each
    /// direction; and the signed volume is positive (normals point out).
    fn assert_closed(m: &BoundMesh, what: &str) {
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for t in m.indices.chunks_exact(3) {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
        }
        assert!(
            edges.values().all(|&v| v == 0),
            "{what}: an edge is not shared in opposite directions"
        );
        let vol: f32 = m
            .indices
            .chunks_exact(3)
            .map(|t| {
                let p = |i: u32| Vec3::from(m.vertices[i as usize]);
                p(t[0]).dot(p(t[1]).cross(p(t[2]))) / 6.0
            })
            .sum();
        assert!(vol > 0.0, "{what}: volume {vol}");
    }

    #[test]
    fn meshes_are_closed_and_wound_outwards() {
        for (w, d) in [(2u32, 2u32), (3, 2), (5, 4), (9, 9), (2, 7)] {
            let q: Vec<u16> = (0..w * d).map(|i| (i * 37 % 11) as u16 * 10).collect();
            let g = Grid::from_row_major_u16(w, d, &q, Quant::IDENTITY, 0);
            let m = BoundMesh::from_level(&g, 1, 10.0, 0.0);
            assert_closed(&m, &format!("{w}x{d}"));
            let ring = 2 * (w - 1) + 2 * (d - 1);
            assert_eq!(m.triangles(), (2 * (w - 1) * (d - 1) + 3 * ring) as usize);
        }
    }

    /// TINs of every budget over fields of odd sizes: closed, wound outwards, one skirt pair
    /// and one floor triangle a border edge, and the surface's triangles as the TIN's.
    #[test]
    fn tin_meshes_are_closed_and_wound_outwards() {
        for (w, d, budget) in [
            (2u32, 2u32, 2usize),
            (3, 2, 4),
            (17, 9, 30),
            (33, 33, 200),
            (40, 7, 9),
        ] {
            let t = hc_gen::generate(hc_gen::Kind::Cliffs, w, d, 5);
            let q = Quant {
                scale: 0.1,
                offset: 0.0,
            };
            let f = hc_field::HeightField::new(
                Grid::from_row_major_u16(w, d, &t.decimetres, q, 0),
                10.0,
            );
            let tin = hc_prep::build_tin(&f, hc_prep::TinLimit::Triangles(budget));
            let m = BoundMesh::from_tin(&tin, 1, 10.0, 0.0);
            let what = format!("{w}x{d}, {} triangles", tin.len());
            assert_closed(&m, &what);
            let border = tin
                .vertices
                .iter()
                .filter(|v| {
                    v[0] == 0.0 || v[1] == 0.0 || v[0] == (w - 1) as f32 || v[1] == (d - 1) as f32
                })
                .count();
            assert_eq!(m.triangles(), tin.len() + 3 * border, "{what}");
        }
    }
}

#[cfg(test)]
mod box_tests {
    #![allow(clippy::unwrap_used)]
    use super::BoundMesh;
    use glam::{DVec3, Vec3};
    use hc_scene::OrientedBox;
    use std::collections::HashMap;

    /// Turned, stretched and flat boxes: every box closed, wound outwards (positive volume,
    /// its own), its corners where they were.
    #[test]
    fn proxy_meshes_are_closed_and_wound_outwards() {
        let turn = |a: f64, p: DVec3| {
            DVec3::new(
                a.cos() * p.x + a.sin() * p.z,
                p.y,
                -a.sin() * p.x + a.cos() * p.z,
            )
        };
        let boxes: Vec<OrientedBox> = [
            (0.3, DVec3::new(2.0, 1.0, 5.0)),
            (-2.0, DVec3::new(0.5, 3.0, 0.1)),
            (0.0, DVec3::new(4.0, 1e-3, 4.0)),
        ]
        .iter()
        .enumerate()
        .map(|(k, &(a, size))| {
            let at = DVec3::new(1000.0 * k as f64, 50.0, -300.0);
            let mut b = OrientedBox::from_aabb((DVec3::ZERO, size));
            for c in &mut b.corners {
                *c = at + turn(a, *c);
            }
            b
        })
        .collect();
        let m = BoundMesh::from_boxes(&boxes);
        assert_eq!(m.triangles(), 12 * boxes.len());
        for (k, b) in boxes.iter().enumerate() {
            let tris = &m.indices[36 * k..36 * (k + 1)];
            let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
            for t in tris.chunks_exact(3) {
                for e in 0..3 {
                    let (a, c) = (t[e], t[(e + 1) % 3]);
                    *edges.entry((a.min(c), a.max(c))).or_default() += if a < c { 1 } else { -1 };
                }
            }
            assert!(edges.values().all(|&v| v == 0), "box {k}: not closed");
            let p = |i: u32| Vec3::from(m.vertices[i as usize]) - Vec3::from(m.vertices[8 * k]);
            let vol: f32 = tris
                .chunks_exact(3)
                .map(|t| p(t[0]).dot(p(t[1]).cross(p(t[2]))) / 6.0)
                .sum();
            let c = &b.corners;
            let want = (c[1] - c[0]).cross(c[2] - c[0]).dot(c[4] - c[0]).abs();
            assert!(
                (f64::from(vol) - want).abs() <= 1e-3 * want.max(1e-9) + 1e-4,
                "box {k}: volume {vol}, want {want}"
            );
            for (i, &c) in c.iter().enumerate() {
                let got = m.origin + Vec3::from(m.vertices[8 * k + i]).as_dvec3();
                assert!(
                    (got - c).length() < 1e-3,
                    "box {k} corner {i}: {got} against {c}"
                );
            }
        }
    }
}

#[cfg(test)]
mod floor_tests {
    #![allow(clippy::unwrap_used)]
    use super::BoundMesh;
    use glam::Vec3;
    use hc_field::{Grid, Quant};

    #[test]
    fn floor_faces_down_and_top_faces_up() {
        let (w, d) = (17u32, 17u32);
        let q: Vec<u16> = (0..w * d)
            .map(|i| (i * 37 % 11) as u16 * 10 + 100)
            .collect();
        let g = Grid::from_row_major_u16(w, d, &q, Quant::IDENTITY, 0);
        let m = BoundMesh::from_level(&g, 2, 10.0, 100.0);
        let (mut up, mut down, mut side, mut zero) = (0, 0, 0, 0);
        for t in m.indices.chunks_exact(3) {
            let p = |i: u32| Vec3::from(m.vertices[i as usize]);
            let n = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0]));
            let ys: Vec<f32> = t.iter().map(|&i| p(i).y).collect();
            let on_floor = ys.iter().all(|&y| y.abs() < 1e-3);
            if n.length() < 1e-6 {
                zero += 1;
                continue;
            }
            if on_floor {
                assert!(n.y < 0.0, "floor triangle {t:?} normal {n}");
                down += 1;
            } else if n.y.abs() < 1e-6 * n.length() {
                side += 1;
            } else {
                assert!(n.y > 0.0, "top triangle {t:?} normal {n}");
                up += 1;
            }
        }
        println!("up {up} down {down} side {side} degenerate {zero}");
    }
}
