//! The GPU module's view-dependent chunks (issue 15; `hc_cast::BoundChunks` says what a frame
//! draws and why the union of its columns bounds the surface): one vertex buffer holding the
//! chunk levels' grids and the floor vertices under the chunk borders, resident; per frame an
//! index list written from the plan.
//!
//! A drawn chunk contributes its window of its level's triangles (split as every level is, on
//! the `(c, r)-(c+1, r+1)` diagonal), a wall down to the floor on each side whose neighbour
//! draws another level, is culled or is past the field (there the two columns' tops differ
//! along the border, and the wall closes the higher one; between neighbours of one level the
//! tops share their border vertices and no wall is needed), and, when the eye is below the
//! floor, its floor (a fan from the chunk's centre to the floor vertices under its border, so
//! that the floor's edges are its walls' bottom edges). Every triangle is wound outwards, as
//! `BoundMesh`'s are: a ray's first surface faces it exactly when the ray enters the volume
//! there. A point at one place is computed once from its whole level-0 coordinates, whatever
//! level names it, so the positions two meshes share are equal bit for bit.

use glam::DVec3;
use hc_cast::{BoundChunks, ChunkGrid};

/// Where each part of a chunk level lives in the vertex buffer.
#[derive(Clone, Copy, Debug)]
struct LevelLayout {
    /// Vertices along x and z.
    w: u32,
    d: u32,
    /// The grid, row-major.
    top: u32,
    /// Floor vertices under the vertical chunk borders: line `a` (x = `min(a * m, w - 1)`),
    /// vertex `j` at `vertical + a * d + j`.
    vertical: u32,
    /// Under the horizontal borders: line `b`, vertex `i` at `horizontal + b * w + i`.
    horizontal: u32,
}

/// The chunks' resident vertices and the layout that indexes them.
#[derive(Clone, Debug)]
pub struct ChunkMesh {
    /// World position the vertices are relative to (the footprint's centre, at the floor).
    pub origin: DVec3,
    /// Vertices, `world - origin`.
    pub vertices: Vec<[f32; 3]>,
    layouts: Vec<LevelLayout>,
    lmin: usize,
    nx: u32,
    nz: u32,
    /// The chunks' centres at the floor: vertex `centres + k`.
    centres: u32,
}

impl ChunkMesh {
    /// The vertices of every level `grid` draws.
    pub fn new(grid: &ChunkGrid<'_>) -> ChunkMesh {
        let (lmin, lmax) = grid.levels();
        let (nx, nz) = grid.chunks();
        let cell = f64::from(grid.cell());
        let floor = f64::from(grid.floor());
        let side = 1u64 << grid.shift();
        let origin = DVec3::new(
            f64::from(nx) * side as f64 * cell * 0.5,
            floor,
            f64::from(nz) * side as f64 * cell * 0.5,
        );
        // Level-0 cell coordinates to a vertex: one formula for every level.
        let at = |x0: u64, z0: u64, y: f64| {
            let p = DVec3::new(x0 as f64 * cell, y, z0 as f64 * cell) - origin;
            [p.x as f32, p.y as f32, p.z as f32]
        };
        let mut vertices = Vec::new();
        let mut layouts = Vec::new();
        for l in lmin..=lmax {
            let g = grid.level_grid(l);
            let (w, d) = (g.width(), g.depth());
            let m = 1u32 << (grid.shift() - l as u32);
            let top = vertices.len() as u32;
            for j in 0..d {
                for i in 0..w {
                    vertices.push(at(
                        u64::from(i) << l,
                        u64::from(j) << l,
                        f64::from(g.get(i, j)),
                    ));
                }
            }
            let vertical = vertices.len() as u32;
            for a in 0..=nx {
                let i = (a * m).min(w - 1);
                for j in 0..d {
                    vertices.push(at(u64::from(i) << l, u64::from(j) << l, floor));
                }
            }
            let horizontal = vertices.len() as u32;
            for b in 0..=nz {
                let j = (b * m).min(d - 1);
                for i in 0..w {
                    vertices.push(at(u64::from(i) << l, u64::from(j) << l, floor));
                }
            }
            layouts.push(LevelLayout {
                w,
                d,
                top,
                vertical,
                horizontal,
            });
        }
        let centres = vertices.len() as u32;
        for k in 0..nx * nz {
            // The middle of the finest window: inside every level's window (they all start at
            // the chunk's corner and reach at least as far).
            let [i0, j0, i1, j1] = grid.window(k, lmin);
            vertices.push(at(
                (u64::from(i0) + u64::from(i1)) << lmin >> 1,
                (u64::from(j0) + u64::from(j1)) << lmin >> 1,
                floor,
            ));
        }
        ChunkMesh {
            origin,
            vertices,
            layouts,
            lmin,
            nx,
            nz,
            centres,
        }
    }

    /// Bytes of the resident vertices.
    pub fn bytes(&self) -> usize {
        self.vertices.len() * 12
    }

    /// The largest distance of a vertex from `origin` along any axis (the margin's scale).
    pub fn radius(&self) -> f64 {
        f64::from(
            self.vertices
                .iter()
                .map(|v| v.iter().fold(0.0f32, |a, c| a.max(c.abs())))
                .fold(0.0f32, f32::max),
        )
    }

    /// The triangles `chunks`' plan draws (three indices each, wound outwards), into `out`
    /// (cleared first).
    pub fn indices(&self, chunks: &BoundChunks<'_>, out: &mut Vec<u32>) {
        out.clear();
        let grid = chunks.grid();
        let plan = chunks.plan();
        let level_of = |cx: i64, cz: i64| -> u8 {
            if cx < 0 || cz < 0 || cx >= i64::from(self.nx) || cz >= i64::from(self.nz) {
                return 0;
            }
            plan.levels
                .get((cz * i64::from(self.nx) + cx) as usize)
                .copied()
                .unwrap_or(0)
        };
        for (k, level) in chunks.drawn() {
            let l = level as u8;
            let lay = self.layouts[level - self.lmin];
            let (cx, cz) = (k % self.nx, k / self.nx);
            let [i0, j0, i1, j1] = grid.window(k, level);
            let top = |i: u32, j: u32| lay.top + j * lay.w + i;
            for r in j0..j1 {
                for c in i0..i1 {
                    let (p00, p10, p01, p11) =
                        (top(c, r), top(c + 1, r), top(c, r + 1), top(c + 1, r + 1));
                    out.extend_from_slice(&[p00, p11, p10, p00, p01, p11]);
                }
            }
            let (x, z) = (i64::from(cx), i64::from(cz));
            let horizontal = |b: u32, i: u32| lay.horizontal + b * lay.w + i;
            let vertical = |a: u32, j: u32| lay.vertical + a * lay.d + j;
            if level_of(x, z - 1) != l {
                // North, z = j0, facing -z.
                for i in i0..i1 {
                    let (ta, tb) = (top(i, j0), top(i + 1, j0));
                    let (ba, bb) = (horizontal(cz, i), horizontal(cz, i + 1));
                    out.extend_from_slice(&[ta, tb, ba, tb, bb, ba]);
                }
            }
            if level_of(x, z + 1) != l {
                // South, z = j1, facing +z.
                for i in i0..i1 {
                    let (ta, tb) = (top(i, j1), top(i + 1, j1));
                    let (ba, bb) = (horizontal(cz + 1, i), horizontal(cz + 1, i + 1));
                    out.extend_from_slice(&[ta, ba, tb, tb, ba, bb]);
                }
            }
            if level_of(x - 1, z) != l {
                // West, x = i0, facing -x.
                for j in j0..j1 {
                    let (ta, tb) = (top(i0, j), top(i0, j + 1));
                    let (ba, bb) = (vertical(cx, j), vertical(cx, j + 1));
                    out.extend_from_slice(&[ta, ba, tb, tb, ba, bb]);
                }
            }
            if level_of(x + 1, z) != l {
                // East, x = i1, facing +x.
                for j in j0..j1 {
                    let (ta, tb) = (top(i1, j), top(i1, j + 1));
                    let (ba, bb) = (vertical(cx + 1, j), vertical(cx + 1, j + 1));
                    out.extend_from_slice(&[ta, tb, ba, tb, bb, ba]);
                }
            }
            if plan.below_floor {
                // The floor, facing -y: a fan from the centre around the border, north by
                // x rising, east by z rising, south by x falling, west by z falling.
                let centre = self.centres + k;
                let ring = (i0..i1)
                    .map(|i| horizontal(cz, i))
                    .chain((j0..j1).map(|j| vertical(cx + 1, j)))
                    .chain((i0 + 1..=i1).rev().map(|i| horizontal(cz + 1, i)))
                    .chain((j0 + 1..=j1).rev().map(|j| vertical(cx, j)));
                let ring: Vec<u32> = ring.collect();
                for e in 0..ring.len() {
                    out.extend_from_slice(&[centre, ring[e], ring[(e + 1) % ring.len()]]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::ChunkMesh;
    use glam::{DVec3, Vec3};
    use hc_cast::{BoundChunks, Camera, ChunkGrid};
    use hc_field::{HeightField, MaxPyramid, Quant};
    use std::collections::HashMap;

    fn pyramid(w: u32, d: u32) -> (HeightField, MaxPyramid) {
        let t = hc_gen::generate(hc_gen::Kind::Cliffs, w, d, 7);
        let q = Quant {
            scale: 0.1,
            offset: 0.0,
        };
        let f = HeightField::new(
            hc_field::Grid::from_row_major_u16(w, d, &t.decimetres, q, 0),
            10.0,
        );
        let p = hc_prep::build_max_pyramid(&f, &indicatif::ProgressBar::hidden());
        (f, p)
    }

    /// Edges by position (the chunks' meshes share places, not always indices), each with
    /// its count in one direction less the other.
    fn open_edges(m: &ChunkMesh, idx: &[u32]) -> usize {
        let key = |i: u32| m.vertices[i as usize].map(f32::to_bits);
        let mut edges: HashMap<([u32; 3], [u32; 3]), i32> = HashMap::new();
        for t in idx.chunks_exact(3) {
            for e in 0..3 {
                let (a, b) = (key(t[e]), key(t[(e + 1) % 3]));
                if a == b {
                    continue;
                }
                let s = if a < b { 1 } else { -1 };
                *edges.entry((a.min(b), a.max(b))).or_default() += s;
            }
        }
        edges.values().filter(|&&v| v != 0).count()
    }

    fn signed_volume(m: &ChunkMesh, idx: &[u32]) -> f64 {
        idx.chunks_exact(3)
            .map(|t| {
                let p = |i: u32| Vec3::from(m.vertices[i as usize]).as_dvec3();
                p(t[0]).dot(p(t[1]).cross(p(t[2]))) / 6.0
            })
            .sum()
    }

    /// One level for every chunk, the eye below the floor: the mesh is the level's closed mesh
    /// (no wall inside, every edge paired in opposite directions, positive volume), whatever the
    /// level and the field's odd size.
    #[test]
    fn one_level_everywhere_is_closed_and_wound_outwards() {
        for (w, d, shift) in [(33u32, 33u32, 3u32), (40, 21, 3), (70, 9, 4), (17, 17, 2)] {
            let (f, p) = pyramid(w, d);
            let (h_min, _) = f.grid().min_max();
            let grid = ChunkGrid::with_shift(&p, 10.0, h_min, Some(shift)).unwrap();
            let (lmin, lmax) = grid.levels();
            let mesh = ChunkMesh::new(&grid);
            let mut chunks = BoundChunks::new(grid);
            let below = Camera::look_at(
                DVec3::new(-50.0, -1e4, -50.0),
                DVec3::new(200.0, 0.0, 200.0),
                40.0,
                8,
                8,
            )
            .unwrap();
            chunks.replan(&below, 1);
            assert!(chunks.plan().below_floor);
            for l in lmin..=lmax {
                let mut plan = chunks.plan().clone();
                plan.levels.iter_mut().for_each(|v| *v = l as u8);
                let mut c2 =
                    BoundChunks::new(ChunkGrid::with_shift(&p, 10.0, h_min, Some(shift)).unwrap());
                c2.set_plan(plan);
                let mut idx = Vec::new();
                mesh.indices(&c2, &mut idx);
                let what = format!("{w}x{d}, chunks of 2^{shift}, level {l}");
                assert_eq!(open_edges(&mesh, &idx), 0, "{what}: not closed");
                assert!(signed_volume(&mesh, &idx) > 0.0, "{what}: wound inwards");
            }
        }
    }

    /// Mixed levels and culled chunks: every chunk's own triangles (its top, its walls, its
    /// floor, with walls on all four sides as a lone chunk has them) form a closed mesh wound
    /// outwards; and where neighbours share a level the wall between them is left out.
    #[test]
    fn every_column_is_closed_where_levels_mix() {
        let (w, d, shift) = (65u32, 49u32, 4u32);
        let (f, p) = pyramid(w, d);
        let (h_min, _) = f.grid().min_max();
        let grid = ChunkGrid::with_shift(&p, 10.0, h_min, Some(shift)).unwrap();
        let (lmin, lmax) = grid.levels();
        let (nx, nz) = grid.chunks();
        let mesh = ChunkMesh::new(&grid);
        let mut chunks = BoundChunks::new(grid);
        let plan = hc_cast::ChunkPlan {
            step: 1,
            levels: (0..nx * nz)
                .map(|k| ((k * 7 + k / 3) % (lmax - lmin + 2) as u32) as u8)
                .map(|l| if l == 0 { 0 } else { l - 1 + lmin as u8 })
                .collect(),
            below_floor: true,
        };
        chunks.set_plan(plan.clone());
        let mut all = Vec::new();
        mesh.indices(&chunks, &mut all);
        let mut total = 0usize;
        for k in 0..(nx * nz) as usize {
            if plan.levels[k] == 0 {
                continue;
            }
            let mut lone = plan.clone();
            lone.levels.iter_mut().enumerate().for_each(|(j, v)| {
                if j != k {
                    *v = 0;
                }
            });
            chunks.set_plan(lone);
            let mut idx = Vec::new();
            mesh.indices(&chunks, &mut idx);
            assert_eq!(open_edges(&mesh, &idx), 0, "chunk {k}: not closed");
            assert!(signed_volume(&mesh, &idx) > 0.0, "chunk {k}: wound inwards");
            total += idx.len();
        }
        // Each border between neighbours of one level drops its two walls (two triangles a
        // level cell along it, each): exactly those fewer than the lone columns together.
        let grid = chunks.grid();
        let mut dropped = 0usize;
        for k in 0..nx * nz {
            let l = plan.levels[k as usize];
            if l == 0 {
                continue;
            }
            let [i0, j0, i1, j1] = grid.window(k, usize::from(l));
            if k % nx + 1 < nx && plan.levels[k as usize + 1] == l {
                dropped += 2 * 6 * (j1 - j0) as usize;
            }
            if k / nx + 1 < nz && plan.levels[(k + nx) as usize] == l {
                dropped += 2 * 6 * (i1 - i0) as usize;
            }
        }
        assert!(
            dropped > 0,
            "the plan has no equal neighbours: {:?}",
            plan.levels
        );
        assert_eq!(all.len() + dropped, total);
    }
}
