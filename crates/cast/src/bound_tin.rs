//! The `cpu` source's bounding volume from a conservative TIN (issue 15): the region under the
//! TIN's triangles over the field's footprint, closed by vertical skirts at the borders and a
//! floor below the field's lowest point, as the GPU module's TIN mesh closes it. The TIN is on
//! or above the full-resolution surface everywhere (`hc_prep::build_tin` says why), so a ray
//! meets the volume at or before it meets the surface.
//!
//! **Finding the entry.** The footprint is cut into square buckets of `B x B` cells, `B`
//! chosen so that a bucket holds about two triangles where they are spread evenly. Each
//! bucket lists the triangles that overlap it (clipped exactly against it, so none is listed
//! for a corner it only touches from outside) and keeps the TIN's highest point over it (the
//! largest of its planes at the corners of those clipped polygons: a plane's maximum over a
//! convex polygon is at a corner). Above the buckets a max mipmap (2 x 2 maxima) lets the walk
//! skip whole regions, the integer-cell walk of `methods::quadtree` (`traverse::NodeWalk`)
//! with buckets as its cells. In a bucket the ray passes low enough for, every listed triangle
//! is tested in f64 with a slightly widened edge test: a ray through a shared edge is then
//! caught by both of its triangles, never by neither. [`BoundTin::entry_brute`], every
//! triangle of the TIN, is the exact twin a test holds the walk to.

use glam::{DVec3, Vec3};
use hc_field::{Tin, clip_convex};

use crate::distance::Bounding;
use crate::traverse::{GridRay, NodeWalk, clip_box, y_slack};

/// How far outside a triangle's edges (in barycentric units) a hit still counts: far below a
/// cell, far above f64 rounding.
const EDGE_SLACK: f64 = 1e-9;

/// A TIN as the `cpu` source's bounding volume.
pub struct BoundTin {
    /// Triangles as their three `[x, z, y]` corners (cell units, heights), f64.
    tris: Vec<[[f64; 3]; 3]>,
    /// Cells a bucket side.
    bucket: u32,
    /// Buckets along x and z.
    nx: u32,
    nz: u32,
    /// `first[b]..first[b + 1]` indexes `items` for bucket `b = j * nx + i`.
    first: Vec<u32>,
    items: Vec<u32>,
    /// The TIN's highest point over each bucket (level 0), then the 2 x 2 maxima above it.
    maxima: Vec<Level>,
    /// Samples of the field along x and z.
    width: u32,
    depth: u32,
    cell: f32,
    h_min: f32,
    top: f32,
}

struct Level {
    nx: u32,
    max: Vec<f32>,
}

impl Level {
    #[inline]
    fn at(&self, i: i64, j: i64) -> f32 {
        self.max[j as usize * self.nx as usize + i as usize]
    }
}

/// Barycentric weights of `(x, z)` in triangle `t` (corners `[x, z, _]`).
#[inline]
fn barycentric(t: &[[f64; 3]; 3], x: f64, z: f64) -> [f64; 3] {
    let (ax, az) = (t[0][0], t[0][1]);
    let (ux, uz) = (t[1][0] - ax, t[1][1] - az);
    let (vx, vz) = (t[2][0] - ax, t[2][1] - az);
    let det = ux * vz - uz * vx;
    let (px, pz) = (x - ax, z - az);
    let l1 = (px * vz - pz * vx) / det;
    let l2 = (ux * pz - uz * px) / det;
    [1.0 - l1 - l2, l1, l2]
}

/// The triangle's plane at `(x, z)`.
#[inline]
fn plane_at(t: &[[f64; 3]; 3], x: f64, z: f64) -> f64 {
    let l = barycentric(t, x, z);
    l[0] * t[0][2] + l[1] * t[1][2] + l[2] * t[2][2]
}

/// Where the ray (cell frame, `t` world) meets triangle `t` from `t_lo` on, edges widened by
/// [`EDGE_SLACK`] (Möller and Trumbore's test, in f64).
#[inline]
fn hit(g: &GridRay<f64>, t: &[[f64; 3]; 3], t_lo: f64) -> Option<f64> {
    // Points as (x, y, z).
    let p = |k: usize| [t[k][0], t[k][2], t[k][1]];
    let (p0, p1, p2) = (p(0), p(1), p(2));
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (e1, e2) = (sub(p1, p0), sub(p2, p0));
    let pv = cross(g.d, e2);
    let det = dot(e1, pv);
    if det == 0.0 || !det.is_finite() {
        return None; // parallel to the plane: its neighbours or the skirts take the ray
    }
    let inv = 1.0 / det;
    let tv = sub(g.o, p0);
    let u = dot(tv, pv) * inv;
    if !(-EDGE_SLACK..=1.0 + EDGE_SLACK).contains(&u) {
        return None;
    }
    let qv = cross(tv, e1);
    let v = dot(g.d, qv) * inv;
    if v < -EDGE_SLACK || u + v > 1.0 + EDGE_SLACK {
        return None;
    }
    let s = dot(e2, qv) * inv;
    (s >= t_lo).then_some(s)
}

impl BoundTin {
    /// The bounding volume of `tin` (checked by `hc_field::Tin::check`, so it covers the
    /// field's footprint, whose size it gives) over a field of cell size `cell` whose lowest
    /// height is `h_min`.
    pub fn new(tin: &Tin, cell: f32, h_min: f32) -> BoundTin {
        let side = |k: usize| {
            tin.vertices
                .iter()
                .map(|v| v[k] as u32 + 1)
                .max()
                .unwrap_or(1)
        };
        let (width, depth) = (side(0), side(1));
        let tris: Vec<[[f64; 3]; 3]> = tin
            .triangles
            .iter()
            .map(|t| t.map(|i| tin.vertices[i as usize].map(f64::from)))
            .collect();
        let top = tin.vertices.iter().map(|v| v[2]).fold(h_min, f32::max);
        let (cx, cz) = (
            width.saturating_sub(1).max(1),
            depth.saturating_sub(1).max(1),
        );
        let per = (f64::from(cx) * f64::from(cz) / (tris.len().max(1) as f64 / 2.0)).sqrt();
        let bucket = (per.round() as u32).clamp(1, cx.max(cz));
        let (nx, nz) = (cx.div_ceil(bucket), cz.div_ceil(bucket));
        let nb = (nx * nz) as usize;
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); nb];
        let mut max0 = vec![f32::NEG_INFINITY; nb];
        let b = f64::from(bucket);
        for (k, t) in tris.iter().enumerate() {
            let lo = |a: usize| t.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min);
            let hi = |a: usize| t.iter().map(|p| p[a]).fold(f64::NEG_INFINITY, f64::max);
            let (i0, i1) = (
                (lo(0) / b).floor() as u32,
                ((hi(0) / b).ceil() as u32).min(nx),
            );
            let (j0, j1) = (
                (lo(1) / b).floor() as u32,
                ((hi(1) / b).ceil() as u32).min(nz),
            );
            let poly = [[t[0][0], t[0][1]], [t[1][0], t[1][1]], [t[2][0], t[2][1]]];
            for j in j0..j1.max(j0 + 1).min(nz) {
                let band = clip_convex(&poly, 1, f64::from(j) * b, f64::from(j + 1) * b);
                if band.len() < 3 {
                    continue;
                }
                for i in i0..i1.max(i0 + 1).min(nx) {
                    let part = clip_convex(&band, 0, f64::from(i) * b, f64::from(i + 1) * b);
                    if part.len() < 3 {
                        continue; // touches the bucket at an edge or corner only
                    }
                    let at = (j * nx + i) as usize;
                    lists[at].push(k as u32);
                    let high = part
                        .iter()
                        .map(|q| plane_at(t, q[0], q[1]))
                        .fold(f64::NEG_INFINITY, f64::max);
                    max0[at] = max0[at].max(up(high));
                }
            }
        }
        let mut first = Vec::with_capacity(nb + 1);
        let mut items = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        first.push(0);
        for l in &lists {
            items.extend_from_slice(l);
            first.push(items.len() as u32);
        }
        // A bucket no triangle overlaps (only where the TIN is empty): nothing to bound.
        let mut maxima = vec![Level { nx, max: max0 }];
        let (mut w, mut d) = (nx, nz);
        while w > 1 || d > 1 {
            let (w2, d2) = (w.div_ceil(2), d.div_ceil(2));
            let below = &maxima[maxima.len() - 1];
            let mut max = vec![f32::NEG_INFINITY; (w2 * d2) as usize];
            for j in 0..d {
                for i in 0..w {
                    let m = &mut max[((j / 2) * w2 + i / 2) as usize];
                    *m = m.max(below.at(i64::from(i), i64::from(j)));
                }
            }
            maxima.push(Level { nx: w2, max });
            (w, d) = (w2, d2);
        }
        BoundTin {
            tris,
            bucket,
            nx,
            nz,
            first,
            items,
            maxima,
            width,
            depth,
            cell,
            h_min,
            top,
        }
    }

    /// Triangles of the TIN.
    pub fn triangles(&self) -> usize {
        self.tris.len()
    }

    /// Cells a bucket side.
    pub fn bucket(&self) -> u32 {
        self.bucket
    }

    /// The volume's box in the cell frame and the ray's span in it; `Err` holds the answer
    /// when there is no walk to do.
    fn clip(&self, eye: &GridRay<f32>, d: Vec3) -> Result<(GridRay<f64>, f64, f64), Option<f32>> {
        let g = eye.absolute_f64(d, self.cell);
        let slack = y_slack(f64::from(self.h_min), f64::from(self.top));
        let lo = [0.0, f64::from(self.h_min) - 2.0 * slack, 0.0];
        let hi = [
            f64::from(self.width.max(2) - 1),
            f64::from(self.top) + slack,
            f64::from(self.depth.max(2) - 1),
        ];
        let (t0, t1) = clip_box(&g, lo, hi, 0.0).ok_or(None)?;
        if self.width < 2 || self.depth < 2 || self.tris.is_empty() {
            return Err(Some(t0 as f32)); // no area: the box is the volume
        }
        Ok((g, t0, t1))
    }

    /// The TIN's height at `(x, z)` (cell frame) from the triangles of its bucket, the highest
    /// where edges meet; the bucket's maximum if rounding leaves the point in none of them.
    fn height_at(&self, x: f64, z: f64) -> f64 {
        let b = f64::from(self.bucket);
        let i = ((x / b).floor() as i64).clamp(0, i64::from(self.nx) - 1);
        let j = ((z / b).floor() as i64).clamp(0, i64::from(self.nz) - 1);
        let at = (j * i64::from(self.nx) + i) as usize;
        let mut best = f64::NEG_INFINITY;
        for &k in &self.items[self.first[at] as usize..self.first[at + 1] as usize] {
            let t = &self.tris[k as usize];
            let l = barycentric(t, x, z);
            if l.iter().all(|&w| w >= -EDGE_SLACK) {
                best = best.max(l[0] * t[0][2] + l[1] * t[1][2] + l[2] * t[2][2]);
            }
        }
        if best == f64::NEG_INFINITY {
            f64::from(self.maxima[0].at(i, j))
        } else {
            best
        }
    }

    /// Whether the ray is inside the volume where it enters the box: below the TIN there (it
    /// came in through a skirt or the floor, or the eye is inside).
    fn starts_inside(&self, g: &GridRay<f64>, t0: f64) -> bool {
        let p = g.at(t0);
        p[1] <= self.height_at(p[0], p[2])
    }

    /// [`Bounding::entry`] testing every triangle: the slow exact twin of the walk.
    pub fn entry_brute(&self, o: DVec3, d: Vec3) -> Option<f32> {
        let (g, t0, t1) = match self.clip(&GridRay::eye(o, self.cell), d) {
            Ok(x) => x,
            Err(answer) => return answer,
        };
        if self.starts_inside(&g, t0) {
            return Some(t0 as f32);
        }
        let first = self
            .tris
            .iter()
            .filter_map(|t| hit(&g, t, t0))
            .fold(f64::INFINITY, f64::min);
        (first <= t1).then_some(first as f32)
    }

    /// The bucket walk (module text).
    fn entry_walk(&self, eye: &GridRay<f32>, d: Vec3) -> Option<f32> {
        let (g, t0, t_end) = match self.clip(eye, d) {
            Ok(x) => x,
            Err(answer) => return answer,
        };
        if self.starts_inside(&g, t0) {
            return Some(t0 as f32);
        }
        // The walk's frame: buckets as cells, `t` still world distance.
        let gb = eye
            .coarser(self.bucket)
            .toward(d, self.cell * self.bucket as f32);
        let (t0f, t_endf) = (t0 as f32, t_end as f32);
        let mut walk = NodeWalk::new(
            &gb,
            t0f,
            i64::from(self.nx),
            i64::from(self.nz),
            self.maxima.len() - 1,
        );
        loop {
            if walk.done(t_endf) {
                return None;
            }
            let node = walk.node(&gb, t_endf);
            let (m, t, t_exit) = (walk.m, walk.t, node.t_exit);
            let node_max = self.maxima[m].at(node.nc, node.nr);
            let y_low = (gb.o[1] + gb.d[1] * t).min(gb.o[1] + gb.d[1] * t_exit);
            // A little room for the f32 walk's rounding of `y` (the hit tests are f64).
            if y_low <= node_max + 1e-5 * (1.0 + node_max.abs()) {
                if m > 0 {
                    walk.m -= 1;
                    continue;
                }
                let at = (walk.r * i64::from(self.nx) + walk.c) as usize;
                let first = self.items[self.first[at] as usize..self.first[at + 1] as usize]
                    .iter()
                    .filter_map(|&k| hit(&g, &self.tris[k as usize], t0))
                    .fold(f64::INFINITY, f64::min);
                // A hit past the bucket's exit may not be the first: a later bucket finds it.
                // The f32 exit is widened by far less than the margin taken off the result.
                let exit = f64::from(t_exit);
                if first <= exit + 2e-6 * exit.abs() + 1e-3 {
                    return Some(first as f32);
                }
            }
            if t_exit >= t_endf {
                return None;
            }
            walk.skip(&gb, &node);
        }
    }
}

/// `v` rounded up to an f32 at or above it.
fn up(v: f64) -> f32 {
    let x = v as f32;
    if f64::from(x) < v { x.next_up() } else { x }
}

impl Bounding for BoundTin {
    fn entry_from(&self, eye: &GridRay<f32>, d: Vec3) -> Option<f32> {
        self.entry_walk(eye, d)
    }
    fn cell(&self) -> f32 {
        self.cell
    }
}
