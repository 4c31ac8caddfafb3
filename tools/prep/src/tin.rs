//! A conservative TIN over a height field (issue 15, item 1): a Delaunay triangulation of some
//! of the field's samples, chosen by greedy insertion, then lifted so that every point of the
//! full-resolution surface, bilinear or triangles (`--surface`), lies on or below it. The paper (section 5) leaves the
//! bounding mesh's trade of approximation against triangle count open and says it "can be
//! combined" with triangle reduction: this is that reduction, kept conservative.
//!
//! Coordinates are the field's cell units: x = column, z = row, y = height.
//!
//! **Insertion** (Garland and Heckbert's greedy scheme): start from the field's four corners;
//! score every face by its worst sample (the sample inside it farthest from its plane, either
//! way); insert the worst sample of the worst face; re-score only the faces around the new
//! vertex, since a Delaunay insertion replaces exactly the faces whose circumcircle held the
//! point and every face it makes has the new vertex as a corner. Stale queue entries are
//! recognised by a per-face generation.
//!
//! **Lifting, and why it is sound.** Inside one cell the bilinear surface minus a plane is
//! again bilinear (`a + b x + c z + e x z`): along any line it is a quadratic, along an axis a
//! linear function, and it has no interior maximum in two dimensions unless it is constant
//! (its Hessian is indefinite, or zero). So over the convex polygon `P = cell ∩ face` its
//! maximum is at a vertex of `P` or at the peak of the quadratic along one of `P`'s sides
//! ([`shortfall`] checks exactly those points). The face's shortfall `s_f` is the largest
//! excess of the surface over its plane on any such polygon: the exact maximum over the face.
//! Each vertex is then lifted by `L_v = max s_f` over its faces. Inside a face its plane is a
//! convex combination of its three vertices' heights (barycentric weights `>= 0`, summing to
//! 1), so the lifted plane rises everywhere inside the face by at least the least of its three
//! lifts, which is at least `s_f`: the surface is on or below it. The triangles surface (each
//! cell split on its `(c, r)-(c+1, r+1)` diagonal) minus a plane is linear on each half of `P`
//! cut by that diagonal, so its maximum is at a vertex of `P` or where the diagonal crosses a
//! side of `P`; `s_f` takes the larger of the two surfaces' maxima, so one TIN bounds both. Points are only ever
//! compared inside the face that covers them, so the check never needs the plane's extension.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use hc_field::{HeightField, Tin, clip_convex};

use crate::pyramid::f32_up;
use spade::handles::{FixedFaceHandle, InnerTag};
use spade::{DelaunayTriangulation, Point2, Triangulation};

/// When the greedy insertion stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TinLimit {
    /// At most this many triangles (at least 2).
    Triangles(usize),
    /// When no sample is farther than this from the TIN (height units).
    Error(f64),
}

/// A face's plane `y = a + b x + c z` through three points.
fn plane(p: [[f64; 3]; 3]) -> [f64; 3] {
    let (ux, uz, uy) = (p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]);
    let (vx, vz, vy) = (p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]);
    let det = ux * vz - uz * vx;
    let b = (uy * vz - uz * vy) / det;
    let c = (ux * vy - uy * vx) / det;
    [p[0][2] - b * p[0][0] - c * p[0][1], b, c]
}

/// The field's heights, decoded once into a row-major copy (4 bytes a sample while the TIN is
/// built): the insertion reads every sample of every face it re-scores, and the tiled grid's
/// per-sample decoding was most of its time.
struct Heights<'a> {
    f: &'a HeightField,
    rows: Vec<f32>,
    width: usize,
}

impl<'a> Heights<'a> {
    fn new(f: &'a HeightField) -> Self {
        Heights {
            f,
            rows: f.grid().to_row_major_f32(),
            width: f.width() as usize,
        }
    }
    #[inline]
    fn at(&self, c: u32, r: u32) -> f64 {
        f64::from(self.rows[r as usize * self.width + c as usize])
    }
    /// The triangles surface (the cell split on its `(c, r)-(c+1, r+1)` diagonal, as
    /// `hc_cast::surface::hit_triangles` splits it) at `(x, z)` inside cell `(c, r)`.
    fn triangles(&self, c: u32, r: u32, x: f64, z: f64) -> f64 {
        let (u, v) = (x - f64::from(c), z - f64::from(r));
        let h = |dc, dr| self.at(c + dc, r + dr);
        if u >= v {
            h(0, 0) + (h(1, 0) - h(0, 0)) * u + (h(1, 1) - h(1, 0)) * v
        } else {
            h(0, 0) + (h(1, 1) - h(0, 1)) * u + (h(0, 1) - h(0, 0)) * v
        }
    }
    /// The bilinear surface at `(x, z)` inside cell `(c, r)`.
    fn bilinear(&self, c: u32, r: u32, x: f64, z: f64) -> f64 {
        let (u, v) = (x - f64::from(c), z - f64::from(r));
        let h = |dc, dr| self.at(c + dc, r + dr);
        h(0, 0) * (1.0 - u) * (1.0 - v)
            + h(1, 0) * u * (1.0 - v)
            + h(0, 1) * (1.0 - u) * v
            + h(1, 1) * u * v
    }
}

/// The x-range of triangle `t` (points `[x, z]`) within the strip `z0 <= z <= z1`, if any.
fn strip_range(t: &[[f64; 2]; 3], z0: f64, z1: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..3 {
        let (a, b) = (t[i], t[(i + 1) % 3]);
        // Clip the edge a-b to the strip.
        let (mut s0, mut s1) = (0.0f64, 1.0f64);
        let dz = b[1] - a[1];
        if dz.abs() < 1e-300 {
            if a[1] < z0 || a[1] > z1 {
                continue;
            }
        } else {
            let (t0, t1) = ((z0 - a[1]) / dz, (z1 - a[1]) / dz);
            let (t0, t1) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
            s0 = s0.max(t0);
            s1 = s1.min(t1);
            if s0 > s1 {
                continue;
            }
        }
        for s in [s0, s1] {
            let x = a[0] + (b[0] - a[0]) * s;
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The sample inside triangle `t` (or on its edges) farthest from `plane`, with its signed
/// excess (sample minus plane); `None` when no sample lies in it.
fn worst_sample(hs: &Heights<'_>, t: &[[f64; 2]; 3], pl: [f64; 3]) -> Option<(u32, u32, f64)> {
    const EPS: f64 = 1e-9;
    let zmin = t.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    let zmax = t.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
    let mut best: Option<(u32, u32, f64)> = None;
    for r in (zmin - EPS).ceil().max(0.0) as u32..=(zmax + EPS).floor() as u32 {
        let z = f64::from(r);
        let Some((x0, x1)) = strip_range(t, z, z) else {
            continue;
        };
        for c in (x0 - EPS).ceil().max(0.0) as u32..=(x1 + EPS).floor() as u32 {
            let x = f64::from(c);
            let e = hs.at(c, r) - (pl[0] + pl[1] * x + pl[2] * z);
            if best.is_none_or(|b| e.abs() > b.2.abs()) {
                best = Some((c, r, e));
            }
        }
    }
    best
}

/// The largest excess of the bilinear or the triangles surface over `pl` anywhere inside
/// triangle `t` (negative
/// when the plane is above it everywhere): exact, by the argument in the module's text.
fn shortfall(hs: &Heights<'_>, t: &[[f64; 2]; 3], pl: [f64; 3]) -> f64 {
    let (w, d) = (hs.f.width(), hs.f.depth());
    let zmin = t.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    let zmax = t.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
    let mut worst = f64::NEG_INFINITY;
    let r0 = (zmin.floor().max(0.0) as u32).min(d - 2);
    let r1 = (zmax.ceil() as u32).clamp(r0 + 1, d - 1);
    for r in r0..r1 {
        let (z0, z1) = (f64::from(r), f64::from(r + 1));
        let Some((x0, x1)) = strip_range(t, z0, z1) else {
            continue;
        };
        let band = clip_convex(t, 1, z0, z1);
        let c0 = (x0.floor().max(0.0) as u32).min(w - 2);
        let c1 = (x1.ceil() as u32).clamp(c0 + 1, w - 1);
        for c in c0..c1 {
            let poly = clip_convex(&band, 0, f64::from(c), f64::from(c + 1));
            let plane_at = |p: [f64; 2]| pl[0] + pl[1] * p[0] + pl[2] * p[1];
            let excess = |p: [f64; 2]| hs.bilinear(c, r, p[0], p[1]) - plane_at(p);
            let tri_excess = |p: [f64; 2]| hs.triangles(c, r, p[0], p[1]) - plane_at(p);
            // Which side of the cell's diagonal: the triangles surface is linear on each side.
            let side = |p: [f64; 2]| (p[0] - f64::from(c)) - (p[1] - f64::from(r));
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                let (fa, fb) = (excess(a), excess(b));
                worst = worst.max(fa).max(tri_excess(a));
                let (ga, gb) = (side(a), side(b));
                if (ga < 0.0 && gb > 0.0) || (ga > 0.0 && gb < 0.0) {
                    let s = ga / (ga - gb);
                    worst = worst.max(tri_excess([
                        a[0] + (b[0] - a[0]) * s,
                        a[1] + (b[1] - a[1]) * s,
                    ]));
                }
                // Along a side the excess is quadratic: its peak, where it has one inside.
                let m = excess([(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]);
                let a2 = 2.0 * (fa - 2.0 * m + fb);
                if a2 < 0.0 {
                    let a1 = fb - fa - a2;
                    let s = -a1 / (2.0 * a2);
                    if s > 0.0 && s < 1.0 {
                        worst =
                            worst.max(excess([a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s]));
                    }
                }
            }
        }
    }
    worst
}

/// Queue entry: a face's worst sample.
struct Entry {
    error: f64,
    face: FixedFaceHandle<InnerTag>,
    generation: u32,
    sample: (u32, u32),
}

impl PartialEq for Entry {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        self.error
            .total_cmp(&o.error)
            .then_with(|| o.sample.cmp(&self.sample))
    }
}

type Dt = DelaunayTriangulation<Point2<f64>>;

fn face_points(dt: &Dt, hs: &Heights<'_>, f: FixedFaceHandle<InnerTag>) -> [[f64; 3]; 3] {
    dt.face(f).vertices().map(|v| {
        let p = v.position();
        [p.x, p.y, hs.at(p.x as u32, p.y as u32)]
    })
}

/// Builds the conservative TIN of `field` down to `limit`. Fields under 2 x 2 samples have no
/// area to triangulate: their TIN is empty.
pub fn build_tin(field: &HeightField, limit: TinLimit) -> Tin {
    let (w, d) = (field.width(), field.depth());
    if w < 2 || d < 2 {
        return Tin::default();
    }
    let hs = Heights::new(field);
    let mut dt = Dt::new();
    let (xw, zd) = (f64::from(w - 1), f64::from(d - 1));
    for (x, z) in [(0.0, 0.0), (xw, 0.0), (0.0, zd), (xw, zd)] {
        // Four distinct, not collinear points: insertion cannot fail.
        let _ = dt.insert(Point2::new(x, z));
    }
    let mut generation: Vec<u32> = Vec::new();
    let mut heap = BinaryHeap::new();
    let score = |dt: &Dt,
                 f: FixedFaceHandle<InnerTag>,
                 generation: &mut Vec<u32>,
                 heap: &mut BinaryHeap<Entry>| {
        let i = f.index();
        if generation.len() <= i {
            generation.resize(i + 1, 0);
        }
        generation[i] += 1;
        let p = face_points(dt, &hs, f);
        let t = p.map(|q| [q[0], q[1]]);
        if let Some((c, r, e)) = worst_sample(&hs, &t, plane(p)) {
            heap.push(Entry {
                error: e.abs(),
                face: f,
                generation: generation[i],
                sample: (c, r),
            });
        }
    };
    let faces: Vec<_> = dt.fixed_inner_faces().collect();
    for f in faces {
        score(&dt, f, &mut generation, &mut heap);
    }
    let mut max_error = 0.0f64;
    while let Some(top) = heap.pop() {
        if generation.get(top.face.index()) != Some(&top.generation) {
            continue;
        }
        let done = match limit {
            TinLimit::Triangles(n) => dt.num_inner_faces() + 2 > n.max(2),
            TinLimit::Error(e) => top.error <= e,
        };
        if done || top.error == 0.0 {
            max_error = top.error;
            break;
        }
        let (c, r) = top.sample;
        let Ok(v) = dt.insert(Point2::new(f64::from(c), f64::from(r))) else {
            break;
        };
        let around: Vec<_> = dt
            .vertex(v)
            .out_edges()
            .filter_map(|e| e.face().as_inner().map(|f| f.fix()))
            .collect();
        for f in around {
            score(&dt, f, &mut generation, &mut heap);
        }
    }
    lift(&dt, &hs, max_error)
}

/// The lifted TIN (module text): every vertex raised by the largest shortfall of its faces;
/// the faces' shortfalls computed on every core. The triangles are stored in Morton order of
/// their centroids and the vertices in order of first use, so that neighbours in the field
/// are neighbours in memory (the rasterizer's bins and the `cpu` source's buckets read them
/// together).
fn lift(dt: &Dt, hs: &Heights<'_>, max_error: f64) -> Tin {
    let mut vertices: Vec<[f64; 3]> = dt
        .vertices()
        .map(|v| {
            let p = v.position();
            [p.x, p.y, hs.at(p.x as u32, p.y as u32)]
        })
        .collect();
    let mut faces: Vec<[usize; 3]> = dt
        .inner_faces()
        .map(|f| f.vertices().map(|v| v.fix().index()))
        .collect();
    let centroid = |f: &[usize; 3]| {
        let c = |k: usize| f.iter().map(|&v| vertices[v][k]).sum::<f64>() / 3.0;
        hc_field::morton(c(0) as u32, c(1) as u32)
    };
    faces.sort_by_cached_key(centroid);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = faces.len().div_ceil(threads).max(1);
    let shortfalls: Vec<f64> = std::thread::scope(|s| {
        let parts: Vec<_> = faces
            .chunks(chunk)
            .map(|part| {
                let vertices = &vertices;
                s.spawn(move || {
                    part.iter()
                        .map(|f| {
                            let p = f.map(|v| vertices[v]);
                            shortfall(hs, &p.map(|q| [q[0], q[1]]), plane(p)).max(0.0)
                        })
                        .collect::<Vec<f64>>()
                })
            })
            .collect();
        parts
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let mut lifts = vec![0.0f64; vertices.len()];
    for (f, &s) in faces.iter().zip(&shortfalls) {
        for &v in f {
            lifts[v] = lifts[v].max(s);
        }
    }
    let mut max_lift = 0.0f64;
    for (v, l) in vertices.iter_mut().zip(&lifts) {
        // Outward rounding: the lifted plane must not fall under the surface by an ulp (in
        // f64 here, and again when the height is rounded up to the stored f32).
        let l = if *l > 0.0 {
            l * (1.0 + 1e-12) + 1e-9
        } else {
            0.0
        };
        v[2] += l;
        max_lift = max_lift.max(l);
    }
    // Vertices renumbered in order of first use by the sorted triangles.
    let mut new_index = vec![u32::MAX; vertices.len()];
    let mut stored = Vec::with_capacity(vertices.len());
    let triangles = faces
        .iter()
        .map(|f| {
            f.map(|v| {
                if new_index[v] == u32::MAX {
                    new_index[v] = stored.len() as u32;
                    let p = vertices[v];
                    stored.push([p[0] as f32, p[1] as f32, f32_up(p[2])]);
                }
                new_index[v]
            })
        })
        .collect();
    Tin {
        vertices: stored,
        triangles,
        max_error: f32_up(max_error),
        max_lift: f32_up(max_lift),
    }
}

#[cfg(test)]
mod tests {
    use super::{Heights, shortfall};
    use hc_field::{Grid, HeightField};

    /// A cell whose triangles surface has a ridge along its diagonal (height 1) where the
    /// bilinear surface dips to 0.5: over a face inside that cell, under a plane at 0.8, only
    /// the diagonal's crossing of the face's side finds the triangles 0.2 above the plane.
    #[test]
    fn the_shortfall_sees_the_triangles_ridge_inside_a_cell() {
        let g = Grid::from_row_major_f32(2, 2, &[1.0, 0.0, 0.0, 1.0], 0);
        let f = HeightField::new(g, 1.0);
        let hs = Heights::new(&f);
        let face = [[0.5, 0.0], [1.0, 0.5], [0.0, 0.5]];
        let s = shortfall(&hs, &face, [0.8, 0.0, 0.0]);
        assert!((s - 0.2).abs() < 1e-12, "shortfall {s}");
    }
}
