//! The objects' triangles in one BVH: obvhs' compressed wide BVH8 (`CwBvh`) over every placed
//! copy's triangles, transformed to world units (one BVH of instances' triangles; a two-level
//! BVH only where it measures to pay), and the ray test against it between a start and an end
//! distance — the start from the distance buffer, the end the terrain's hit when that is
//! nearer. `reference_hit` is the exact twin: every triangle tested in f64.
//!
//! World coordinates reach 10^5-10^6 m, where f32 keeps centimetres only, so the triangles are
//! stored relative to `origin` (the scene's lowest corner) and each ray is moved there in f64
//! before it is rounded to f32.

use std::time::Duration;

use glam::{DVec3, UVec2, Vec3, Vec3A};
use obvhs::{
    BvhBuildParams, cwbvh::CwBvh, cwbvh::builder::build_cwbvh_from_tris, ray::Ray, ray::RayHit,
    triangle::Triangle,
};

use crate::{Instance, Mesh};

/// Which triangle of which copy of which object.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TriRef {
    /// The object (the scene's `[[objects]]` entry, 0-based).
    pub object: u32,
    /// The copy of that object.
    pub instance: u32,
    /// The triangle in the object's mesh.
    pub triangle: u32,
}

/// A ray's nearest object hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectHit {
    /// Distance along the (unit) ray, world units.
    pub t: f64,
    /// The triangle hit.
    pub tri: TriRef,
    /// Barycentric coordinates of the hit: weight of the triangle's second and third corner.
    pub uv: [f32; 2],
}

/// Work a ray did in the BVH.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BvhStats {
    /// Nodes visited (each tests its up to eight children's boxes at once).
    pub nodes: u64,
    /// Triangle tests.
    pub tests: u64,
}

/// One object as the BVH builder sees it: its mesh and where its copies stand.
pub struct Placed<'a> {
    /// The object's mesh.
    pub mesh: &'a Mesh,
    /// Its copies.
    pub instances: &'a [Instance],
}

/// A CwBvh over triangles stored relative to `origin`.
struct TriBvh {
    origin: DVec3,
    bvh: CwBvh,
    /// The triangles relative to `origin`, in the BVH's primitive order (`tris[i]` is
    /// primitive `i`, what the traversal hands its callback).
    tris: Vec<Triangle>,
}

impl TriBvh {
    /// The ray `o + t d`, `t` in `[t_min, t_max]`, in the triangles' frame (relative to the
    /// scene's corner, then f32); `None` for an empty or NaN interval.
    fn local_ray(&self, o: DVec3, d: DVec3, t_min: f64, t_max: f64) -> Option<Ray> {
        (t_min <= t_max).then(|| {
            Ray::new(
                Vec3A::from((o - self.origin).as_vec3()),
                Vec3A::from(d.as_vec3()),
                t_min as f32,
                t_max as f32,
            )
        })
    }

    /// The BVH of `world` (f64 triangles), stored relative to their lowest corner; with the
    /// BVH's primitive order (indices into `world`).
    fn build(world: impl Iterator<Item = [DVec3; 3]> + Clone) -> (TriBvh, Vec<u32>) {
        let origin = world
            .clone()
            .flatten()
            .fold(DVec3::splat(f64::INFINITY), |lo, p| lo.min(p));
        let local = |p: DVec3| Vec3A::from((p - origin).as_vec3());
        let tris: Vec<Triangle> = world
            .map(|v| Triangle {
                v0: local(v[0]),
                v1: local(v[1]),
                v2: local(v[2]),
            })
            .collect();
        let bvh = build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let order = bvh.primitive_indices.clone();
        let tris = order.iter().map(|&i| tris[i as usize]).collect();
        (TriBvh { origin, bvh, tris }, order)
    }
}

/// The BVH over every placed triangle.
pub struct SceneBvh {
    inner: TriBvh,
    refs: Vec<TriRef>,
    /// The world box of every triangle: (min, max).
    bounds: (DVec3, DVec3),
}

/// Every placed triangle in world units, with its reference, in scene order.
pub fn world_triangles(objects: &[Placed<'_>]) -> Vec<([DVec3; 3], TriRef)> {
    let mut out = Vec::new();
    for (o, p) in objects.iter().enumerate() {
        for (c, inst) in p.instances.iter().enumerate() {
            let world: Vec<DVec3> = p.mesh.positions.iter().map(|&v| inst.world(v)).collect();
            for (t, tri) in p.mesh.triangles.iter().enumerate() {
                out.push((
                    tri.map(|i| world[i as usize]),
                    TriRef {
                        object: o as u32,
                        instance: c as u32,
                        triangle: t as u32,
                    },
                ));
            }
        }
    }
    out
}

impl SceneBvh {
    /// Builds the BVH over every copy of every object (`None` when there is no triangle).
    pub fn build(objects: &[Placed<'_>]) -> Option<SceneBvh> {
        let world = world_triangles(objects);
        if world.is_empty() {
            return None;
        }
        let (lo, hi) = world.iter().flat_map(|(v, _)| v.iter()).fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let (inner, order) = TriBvh::build(world.iter().map(|(v, _)| *v));
        let refs = order.iter().map(|&i| world[i as usize].1).collect();
        Some(SceneBvh {
            inner,
            refs,
            bounds: (lo, hi),
        })
    }

    /// Triangles in the BVH.
    pub fn triangles(&self) -> usize {
        self.inner.tris.len()
    }

    /// The world box of every triangle: (min, max).
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.bounds
    }

    /// The nearest hit of the ray `o + t d` (`d` of unit length) with `t` in
    /// `[t_min, t_max]`, tests counted in `stats`.
    pub fn intersect(
        &self,
        o: DVec3,
        d: DVec3,
        t_min: f64,
        t_max: f64,
        stats: &mut BvhStats,
    ) -> Option<ObjectHit> {
        let b = &self.inner;
        let ray = b.local_ray(o, d, t_min, t_max)?;
        let mut hit = RayHit::none();
        let mut best_uv = [0.0f32; 2];
        // obvhs' closest-hit traversal (its `ray_traverse`), with the nodes counted.
        let mut r = ray;
        let mut state = b.bvh.new_traversal(ray.direction);
        let mut node;
        obvhs::traverse!(
            b.bvh,
            node,
            state,
            {
                stats.nodes += 1;
                node.intersect_ray(&r, state.oct_inv4)
            },
            {
                stats.tests += 1;
                if let Some((t, uv)) = moller_trumbore(&b.tris[state.primitive_id as usize], &r)
                    && t >= r.tmin
                    && t < r.tmax
                {
                    hit.primitive_id = state.primitive_id;
                    hit.t = t;
                    r.tmax = t;
                    best_uv = uv;
                }
            }
        );
        (hit.t < ray.tmax).then(|| ObjectHit {
            t: f64::from(hit.t),
            tri: self.refs[hit.primitive_id as usize],
            uv: best_uv,
        })
    }

    /// Whether any triangle lies on the ray `o + t d` with `t` in `[t_min, t_max]` (shadow
    /// rays): the traversal stops at the first one found.
    pub fn occluded(
        &self,
        o: DVec3,
        d: DVec3,
        t_min: f64,
        t_max: f64,
        stats: &mut BvhStats,
    ) -> bool {
        let b = &self.inner;
        let Some(ray) = b.local_ray(o, d, t_min, t_max) else {
            return false;
        };
        let mut state = b.bvh.new_traversal(ray.direction);
        let mut node;
        let mut found = false;
        'walk: {
            obvhs::traverse!(
                b.bvh,
                node,
                state,
                {
                    stats.nodes += 1;
                    node.intersect_ray(&ray, state.oct_inv4)
                },
                {
                    stats.tests += 1;
                    if let Some((t, _)) =
                        moller_trumbore(&b.tris[state.primitive_id as usize], &ray)
                        && t >= ray.tmin
                        && t < ray.tmax
                    {
                        found = true;
                        break 'walk;
                    }
                }
            );
        }
        found
    }
}

/// A subtree of the BVH: an inner node, or a leaf's run of primitives.
#[derive(Clone, Copy)]
enum Subtree {
    Node(u32),
    Leaf { start: u32, count: u32 },
}

impl SceneBvh {
    /// Conservative proxies of the objects for the distance stage: the boxes of a cut through
    /// the BVH, at most `budget` triangles of them (12 a box, at least one box). Starting from
    /// the root, the box of largest surface area is replaced by its children's while the
    /// budget allows; each box is the exact extent of its subtree's triangles, widened by
    /// their f32 rounding, so every placed triangle lies inside some box. World units,
    /// (min, max) each.
    pub fn proxy_boxes(&self, budget: usize) -> Vec<(DVec3, DVec3)> {
        self.inner.cut((budget / 12).max(1))
    }
}

impl TriBvh {
    /// The boxes of a cut of at most `max_boxes` (at least one): see
    /// [`SceneBvh::proxy_boxes`].
    fn cut(&self, max_boxes: usize) -> Vec<(DVec3, DVec3)> {
        let max_boxes = max_boxes.max(1);
        let mut cut: Vec<(Subtree, f64, (DVec3, DVec3))> = Vec::new();
        let root = Subtree::Node(0);
        cut.push((root, 0.0, self.subtree_box(root)));
        cut[0].1 = area(cut[0].2);
        loop {
            // The widest inner node of the cut that still fits the budget when split.
            let pick = cut
                .iter()
                .enumerate()
                .filter(|(_, (s, _, _))| matches!(s, Subtree::Node(_)))
                .filter_map(|(i, (s, a, _))| {
                    let Subtree::Node(n) = *s else { return None };
                    let k = self.children(n).len();
                    (cut.len() - 1 + k <= max_boxes && k > 0).then_some((i, *a))
                })
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let Some((i, _)) = pick else { break };
            let Subtree::Node(n) = cut[i].0 else { break };
            cut.swap_remove(i);
            for c in self.children(n) {
                let b = self.subtree_box(c);
                cut.push((c, area(b), b));
            }
        }
        // No node's children fit what is left of the budget (the BVH is eight wide, so a
        // budget of a few boxes would stop at the root): the widest inner node is split into
        // as many boxes as are left, its children grouped along its longest side, each group
        // the union of its children's boxes (which holds their triangles).
        let room = max_boxes + 1 - cut.len();
        let widest = cut
            .iter()
            .enumerate()
            .filter(|(_, (s, _, _))| matches!(s, Subtree::Node(_)))
            .max_by(|a, b| a.1.1.total_cmp(&b.1.1))
            .map(|(i, (s, _, b))| (i, *s, *b));
        let Some((i, Subtree::Node(n), (lo, hi))) = widest.filter(|_| room >= 2) else {
            return cut.into_iter().map(|(_, _, b)| b).collect();
        };
        cut.swap_remove(i);
        let mut boxes: Vec<(DVec3, DVec3)> = cut.into_iter().map(|(_, _, b)| b).collect();
        let ext = hi - lo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let mut kids: Vec<(DVec3, DVec3)> = self
            .children(n)
            .into_iter()
            .map(|c| self.subtree_box(c))
            .collect();
        kids.sort_by(|a, b| (a.0[axis] + a.1[axis]).total_cmp(&(b.0[axis] + b.1[axis])));
        let groups = room.min(kids.len());
        for g in 0..groups {
            let part = &kids[g * kids.len() / groups..(g + 1) * kids.len() / groups];
            boxes.push(part.iter().fold(
                (DVec3::INFINITY, DVec3::NEG_INFINITY),
                |(lo, hi), (l, h)| (lo.min(*l), hi.max(*h)),
            ));
        }
        boxes
    }

    /// The non-empty children of inner node `n`.
    fn children(&self, n: u32) -> Vec<Subtree> {
        let node = &self.bvh.nodes[n as usize];
        (0..8)
            .filter(|&c| !node.is_child_empty(c))
            .map(|c| {
                if node.is_leaf(c) {
                    let (start, count) = node.child_primitives(c);
                    Subtree::Leaf { start, count }
                } else {
                    Subtree::Node(node.child_node_index(c))
                }
            })
            .collect()
    }

    /// The world box of every triangle under `s`, widened by the triangles' f32 rounding.
    fn subtree_box(&self, s: Subtree) -> (DVec3, DVec3) {
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        let mut stack = vec![s];
        while let Some(s) = stack.pop() {
            match s {
                Subtree::Node(n) => stack.extend(self.children(n)),
                Subtree::Leaf { start, count } => {
                    for t in &self.tris[start as usize..(start + count) as usize] {
                        for v in [t.v0, t.v1, t.v2] {
                            lo = lo.min(v.into());
                            hi = hi.max(v.into());
                        }
                    }
                }
            }
        }
        // A local coordinate is the world one rounded to f32: at most half an ulp off.
        let pad = |v: Vec3| v.abs().as_dvec3() * f64::from(f32::EPSILON) + 1e-9;
        (
            self.origin + lo.as_dvec3() - pad(lo),
            self.origin + hi.as_dvec3() + pad(hi),
        )
    }
}

/// An oriented box's frame ([`OrientedBox::frame`]): a point `p` is at
/// `((p - origin) . axes[k])_k` there, a direction `d` at `(d . axes[k])_k` (each axis divided
/// by its squared length, so the box is the unit cube and `t` is kept).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxFrame {
    origin: DVec3,
    axes: [DVec3; 3],
}

impl BoxFrame {
    /// A world point in the frame.
    #[inline]
    pub fn point(&self, p: DVec3) -> DVec3 {
        let v = p - self.origin;
        DVec3::new(
            v.dot(self.axes[0]),
            v.dot(self.axes[1]),
            v.dot(self.axes[2]),
        )
    }
    /// A world direction in the frame.
    #[inline]
    pub fn dir(&self, d: DVec3) -> DVec3 {
        DVec3::new(
            d.dot(self.axes[0]),
            d.dot(self.axes[1]),
            d.dot(self.axes[2]),
        )
    }
}

/// A box in one copy's own frame (the model's axes turned by the copy's yaw and scaled): its
/// eight corners in world units, corner `i` at the low or high end of x, y, z by bits 0, 1, 2
/// of `i`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientedBox {
    /// The corners.
    pub corners: [DVec3; 8],
}

impl OrientedBox {
    /// The axis-aligned box `(lo, hi)` as an oriented one.
    pub fn from_aabb((lo, hi): (DVec3, DVec3)) -> OrientedBox {
        OrientedBox {
            corners: std::array::from_fn(|i| {
                DVec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                )
            }),
        }
    }

    /// Where the ray `o + t d` enters the box (`t >= 0`; 0 when `o` is inside), or `None`:
    /// the ray taken into the box's frame, where the box is the unit cube (an affine map
    /// keeps `t`), then the slab test.
    pub fn entry(&self, o: DVec3, d: DVec3) -> Option<f64> {
        let f = self.frame();
        box_entry(f.point(o), f.dir(d), (DVec3::ZERO, DVec3::ONE))
    }

    /// The box's frame, where it is the unit cube: for many rays from one eye, take the eye
    /// there once and each direction with [`BoxFrame::dir`], then [`box_entry`] against
    /// `(0, 1)^3` — what [`OrientedBox::entry`] does for one ray.
    pub fn frame(&self) -> BoxFrame {
        let c = &self.corners;
        let axes = [c[1] - c[0], c[2] - c[0], c[4] - c[0]].map(|a| {
            let l2 = a.length_squared();
            if l2 > 0.0 { a / l2 } else { DVec3::ZERO }
        });
        BoxFrame { origin: c[0], axes }
    }

    /// The box's surface as 12 triangles (outward faces counter-clockwise seen from outside
    /// when the frame is right-handed).
    pub fn triangles(&self) -> [[DVec3; 3]; 12] {
        const FACES: [[usize; 4]; 6] = [
            [0, 2, 6, 4],
            [1, 5, 7, 3],
            [0, 4, 5, 1],
            [2, 3, 7, 6],
            [0, 1, 3, 2],
            [4, 6, 7, 5],
        ];
        let c = &self.corners;
        let mut out = [[DVec3::ZERO; 3]; 12];
        for (f, q) in FACES.iter().enumerate() {
            out[2 * f] = [c[q[0]], c[q[1]], c[q[2]]];
            out[2 * f + 1] = [c[q[0]], c[q[2]], c[q[3]]];
        }
        out
    }
}

/// The tighter proxies: each object's mesh gets a BVH of its own in model units (built once
/// for all its copies), cut to the copies' share of `budget` (12 triangles a box, at least
/// one box a copy), and every copy places those boxes in its own frame — boxes that turn with
/// the copy instead of the world-axis boxes of its turned triangles. Conservative as
/// [`SceneBvh::proxy_boxes`]: each model box holds its triangles' model coordinates exactly,
/// and a copy maps box corners and vertices by the same affine map (widened by its f64
/// rounding).
pub fn oriented_proxies(objects: &[Placed<'_>], budget: usize) -> Vec<OrientedBox> {
    let copies: usize = objects.iter().map(|p| p.instances.len()).sum();
    if copies == 0 {
        return Vec::new();
    }
    let per_copy = (budget / 12 / copies).max(1);
    let mut out = Vec::new();
    for p in objects {
        if p.instances.is_empty() || p.mesh.triangles.is_empty() {
            continue;
        }
        let model = p
            .mesh
            .triangles
            .iter()
            .map(|t| t.map(|i| p.mesh.positions[i as usize].as_dvec3()));
        let (bvh, _) = TriBvh::build(model);
        let boxes = bvh.cut(per_copy);
        for inst in p.instances {
            for (lo, hi) in &boxes {
                // The model box's corners are f64 (exact model coordinates, widened); the
                // copy's map rounds in f64, far below the widening.
                let corners = std::array::from_fn(|i| {
                    let m = DVec3::new(
                        if i & 1 == 0 { lo.x } else { hi.x },
                        if i & 2 == 0 { lo.y } else { hi.y },
                        if i & 4 == 0 { lo.z } else { hi.z },
                    );
                    inst.world_f64(m)
                });
                out.push(OrientedBox { corners });
            }
        }
    }
    out
}

/// Half the surface area of a box.
fn area((lo, hi): (DVec3, DVec3)) -> f64 {
    let e = (hi - lo).max(DVec3::ZERO);
    e.x * e.y + e.y * e.z + e.z * e.x
}

/// Where the ray `o + t d` enters the box (`t >= 0`; 0 when `o` is inside), or `None` when it
/// misses: the slab test in f64.
pub fn box_entry(o: DVec3, d: DVec3, (lo, hi): (DVec3, DVec3)) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for i in 0..3 {
        if d[i] == 0.0 {
            if o[i] < lo[i] || o[i] > hi[i] {
                return None;
            }
            continue;
        }
        let (a, b) = ((lo[i] - o[i]) / d[i], (hi[i] - o[i]) / d[i]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1).then_some(t0)
}

/// The ray's crossing of a triangle (both faces), Möller and Trumbore's test in f32: `(t, (u,
/// v))`, or `None` when it misses or runs parallel.
fn moller_trumbore(tri: &Triangle, r: &Ray) -> Option<(f32, [f32; 2])> {
    let (v0, v1, v2) = (Vec3::from(tri.v0), Vec3::from(tri.v1), Vec3::from(tri.v2));
    let (o, d) = (Vec3::from(r.origin), Vec3::from(r.direction));
    let (e1, e2) = (v1 - v0, v2 - v0);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - v0;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some((e2.dot(q) * inv, [u, v]))
}

/// The exact twin of [`SceneBvh::intersect`]: every triangle of `world` tested in f64, the
/// nearest hit with `t` in `[t_min, t_max]` (ties to the first in scene order).
pub fn reference_hit(
    world: &[([DVec3; 3], TriRef)],
    o: DVec3,
    d: DVec3,
    t_min: f64,
    t_max: f64,
) -> Option<(f64, TriRef)> {
    let mut best: Option<(f64, TriRef)> = None;
    for (v, r) in world {
        let (e1, e2) = (v[1] - v[0], v[2] - v[0]);
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det == 0.0 {
            continue;
        }
        let inv = 1.0 / det;
        let s = o - v[0];
        let u = s.dot(p) * inv;
        if !(0.0..=1.0).contains(&u) {
            continue;
        }
        let q = s.cross(e1);
        let w = d.dot(q) * inv;
        if w < 0.0 || u + w > 1.0 {
            continue;
        }
        let t = e2.dot(q) * inv;
        if t >= t_min && t <= t_max && best.is_none_or(|(b, _)| t < b) {
            best = Some((t, *r));
        }
    }
    best
}
