//! Objects on the terrain (issue 14): a scene's placed meshes ([`hc_scene::Scene`]) cast in
//! the same frame as the field. Per pixel the terrain is cast first (any method, any kernel);
//! then the objects' BVH is traversed in `[t_from, t_terrain]` — the terrain's hit bounds the
//! search, so a ray that meets the ground early visits few nodes — and the nearer hit wins.
//! `t_from` is the distance buffer's `t_start` ([`ObjectStart::TStart`]: the buffer then holds
//! the objects' proxies as well as the terrain's bound, so it is at or before either hit) or
//! the eye ([`ObjectStart::Camera`], for methods without a distance buffer and for the
//! bench's comparison). Shadow rays see both.
//!
//! The paper's "Conclusion and future work": the method "may also accelerate ray tracing of
//! complex objects through the use of bounding triangle meshes".

use glam::{DVec3, Vec3};
use hc_scene::{BvhStats, ObjectHit, Scene};

use hc_field::srgb::to_linear;

use crate::shade::{Effects, FOG, Shading, fog_amount};

/// Where a pixel's object search begins.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ObjectStart {
    /// At the distance buffer's `t_start` (which covers the objects' proxies); the eye for
    /// methods without a buffer.
    #[default]
    TStart,
    /// Always at the eye.
    Camera,
}

impl ObjectStart {
    /// The option's name (`--objects-from`).
    pub fn name(self) -> &'static str {
        match self {
            ObjectStart::TStart => "t-start",
            ObjectStart::Camera => "camera",
        }
    }
}

impl std::str::FromStr for ObjectStart {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "t-start" => Ok(ObjectStart::TStart),
            "camera" => Ok(ObjectStart::Camera),
            _ => Err(format!("unknown object start '{s}' (t-start, camera)")),
        }
    }
}

/// The albedo (linear light) of an object without a texture: a light warm grey, apart from
/// every terrain colour of the ramp.
pub const OBJECT_ALBEDO: Vec3 = Vec3::new(0.62, 0.56, 0.50);

/// A frame's objects.
#[derive(Clone, Copy)]
pub struct Objects<'a> {
    /// The placed objects and their BVH.
    pub scene: &'a Scene,
    /// Where the search begins.
    pub from: ObjectStart,
    /// Where the objects may shadow the terrain, for this frame's sun (`None`: anywhere).
    pub shadows: Option<&'a ShadowBound>,
}

impl Objects<'_> {
    /// The nearest object hit of the world ray `o + t d` with `t` in `[t_from, t_max]`.
    #[inline]
    pub fn nearest(
        &self,
        o: DVec3,
        d: DVec3,
        t_from: f64,
        t_max: f64,
        stats: &mut BvhStats,
    ) -> Option<ObjectHit> {
        self.scene
            .bvh
            .as_ref()?
            .intersect(o, d, t_from, t_max, stats)
    }

    /// Whether an object lies on the ray `o + t d`, `t > 0` (any hit: the walk stops at the
    /// first triangle found).
    #[inline]
    pub fn occluded(&self, o: DVec3, d: DVec3, stats: &mut BvhStats) -> bool {
        self.scene
            .bvh
            .as_ref()
            .is_some_and(|b| b.occluded(o, d, 0.0, f64::INFINITY, stats))
    }

    /// The colour (linear light) of object hit `hit` of the ray `o + t d` with the frame's
    /// effects, as the terrain is shaded: the object's texel (its texture is part of the
    /// object, shown whatever the `texture` effect, which drapes the field) or
    /// [`OBJECT_ALBEDO`]; with `normals`, sun and ambient light from its normals, and with
    /// `traced-shadows` a shadow ray that `shadowed` answers (given the lifted point); fog.
    /// The baked shadow mask is the terrain's shadow on the terrain and is not applied.
    pub fn shade(
        &self,
        s: &Shading,
        fx: &Effects,
        o: DVec3,
        d: DVec3,
        hit: &ObjectHit,
        shadowed: impl FnOnce(DVec3) -> bool,
    ) -> Vec3 {
        let sp = self.scene.surface(hit, d);
        let albedo = sp.texel.map_or(OBJECT_ALBEDO, |t| {
            Vec3::new(to_linear(t[0]), to_linear(t[1]), to_linear(t[2]))
        });
        let mut colour = if fx.normals {
            let n = sp.normal.as_vec3();
            let mut diffuse = n.dot(s.sun).max(0.0);
            if fx.traced_shadows && diffuse > 0.0 {
                let p = o + d * hit.t;
                let lift = 1e-3 + 1e-6 * p.abs().max_element();
                if shadowed(p + sp.normal * lift) {
                    diffuse = 0.0;
                }
            }
            albedo * (s.ambient + (1.0 - s.ambient) * diffuse)
        } else {
            albedo
        };
        if let Some(fog) = fx.fog {
            colour = colour.lerp(FOG, fog_amount(hit.t as f32, fog));
        }
        colour
    }
}

/// The `cpu` source's objects: the proxies' exact entries into the buffer's `objects`
/// plane (each pixel the least over the proxies its ray enters, INSIDE where the eye is in
/// one, BYPASS where it enters none; the terrain's `t` is left as it is). Each proxy is
/// "rasterized" on the CPU: the pixels of its corners' screen rectangle get the f64 ray's slab
/// entry in the box's frame, less the `cpu` margin times `margin_scale` (the object cast runs
/// in f32 relative to the BVH's origin). Exact: every ray goes forward, so only the box's part
/// in front of the eye can be met, and that part's projection is the hull of its corners
/// there and of the points where its edges cross a plane just in front of the eye (1e-9 of
/// the box's distance: a ray could miss only a sliver that close to the eye).
pub fn fold_proxies(
    out: &mut crate::DistanceBuffer,
    cam: &crate::Camera,
    proxies: &[hc_scene::OrientedBox],
    cell: f32,
    margin_scale: f32,
) {
    use crate::distance::{BYPASS, INSIDE, margin};
    debug_assert_eq!((out.width, out.height), (cam.width, cam.height));
    let (w, h) = (cam.width, cam.height);
    out.objects.clear();
    out.objects.resize(w as usize * h as usize, BYPASS);
    let rays = cam.rays();
    let (forward, right, up) = cam.basis();
    let tan_y = (cam.fov_y * 0.5).tan();
    let tan_x = tan_y * f64::from(w) / f64::from(h);
    let scale = margin_scale.max(1.0);
    let unit = (DVec3::ZERO, DVec3::ONE);
    // Where a point lands on the screen (pixel units), given its view depth `z > 0`.
    let project = |v: DVec3, z: f64| {
        let x = v.dot(right) / (z * tan_x);
        let y = v.dot(up) / (z * tan_y);
        glam::DVec2::new(
            (x + 1.0) * 0.5 * f64::from(w) - 0.5,
            (1.0 - y) * 0.5 * f64::from(h) - 0.5,
        )
    };
    for b in proxies {
        // The screen rectangle of the box's part in front of the eye: its corners there and
        // where its edges cross a plane just in front of the eye (the part is convex, so the
        // hull of those points is its projection).
        let v: [DVec3; 8] = b.corners.map(|c| c - cam.eye);
        let z: [f64; 8] = v.map(|v| v.dot(forward));
        let near = 1e-9 * v.iter().map(|v| v.length()).fold(0.0, f64::max);
        if z.iter().all(|&z| z <= near) {
            continue;
        }
        let (mut lo, mut hi) = (glam::DVec2::INFINITY, glam::DVec2::NEG_INFINITY);
        let mut take = |p: glam::DVec2| (lo, hi) = (lo.min(p), hi.max(p));
        for i in 0..8 {
            if z[i] > near {
                take(project(v[i], z[i]));
            }
            // The three edges from corner i to a corner with one more bit set.
            for bit in [1, 2, 4] {
                let j = i | bit;
                if j != i && (z[i] > near) != (z[j] > near) {
                    let s = (near - z[i]) / (z[j] - z[i]);
                    take(project(v[i] + (v[j] - v[i]) * s, near));
                }
            }
        }
        if !(hi.x >= -1.0 && hi.y >= -1.0 && lo.x <= f64::from(w) && lo.y <= f64::from(h)) {
            continue;
        }
        let first = |v: f64, n: u32| (v.floor() - 1.0).clamp(0.0, f64::from(n - 1)) as u32;
        let last = |v: f64, n: u32| (v.ceil() + 1.0).clamp(0.0, f64::from(n - 1)) as u32;
        let (x0, y0, x1, y1) = (first(lo.x, w), first(lo.y, h), last(hi.x, w), last(hi.y, h));
        let frame = b.frame();
        let o = frame.point(cam.eye);
        for py in y0..=y1 {
            let row = &mut out.objects[(py * w) as usize..((py + 1) * w) as usize];
            for px in x0..=x1 {
                let d = frame.dir(rays.dir_f64(f64::from(px), f64::from(py)));
                let Some(t) = hc_scene::box_entry(o, d, unit) else {
                    continue;
                };
                let v = if t <= 0.0 {
                    INSIDE
                } else {
                    let t = t as f32;
                    (t - scale * margin(t, cell)).max(0.0)
                };
                // INSIDE (-1) below every start, BYPASS (+inf) above: the least is the answer.
                let e = &mut row[px as usize];
                *e = e.min(v);
            }
        }
    }
}

/// Where the objects may shadow the terrain: their proxies projected along the sun onto a
/// grid across it, each cell keeping the highest a proxy over it reaches towards the sun. A
/// point whose cell no proxy reaches above cannot have an object on its shadow ray (its ray
/// towards the sun would have to enter a proxy, whose shadow along the sun covers the point
/// and which lies further along the sun than the point), so the packets' terrain shading
/// stands there and only the other points ask the BVH. Conservative: each proxy marks every
/// cell its projected corners' rectangle touches (grown by far more than rounding), and a
/// point looks up the cell it falls in; `slack` covers the shadow ray's lift off the surface.
#[derive(Clone, Debug)]
pub struct ShadowBound {
    sun: DVec3,
    u: DVec3,
    v: DVec3,
    lo: glam::DVec2,
    cell: f64,
    n: [usize; 2],
    /// Per cell, the largest `corner . sun` of a proxy over it (-inf: none).
    top: Vec<f64>,
}

impl ShadowBound {
    /// The bound of `proxies` for light from `sun` (unit, towards the sun); `None` without
    /// proxies.
    pub fn new(proxies: &[hc_scene::OrientedBox], sun: Vec3) -> Option<ShadowBound> {
        let sun = sun.as_dvec3().normalize_or_zero();
        if proxies.is_empty() || sun == DVec3::ZERO {
            return None;
        }
        let u = sun.any_orthonormal_vector();
        let v = sun.cross(u);
        let rects: Vec<(glam::DVec2, glam::DVec2, f64)> = proxies
            .iter()
            .map(|b| {
                let (mut lo, mut hi, mut top) = (
                    glam::DVec2::INFINITY,
                    glam::DVec2::NEG_INFINITY,
                    f64::NEG_INFINITY,
                );
                for c in &b.corners {
                    let q = glam::DVec2::new(c.dot(u), c.dot(v));
                    (lo, hi, top) = (lo.min(q), hi.max(q), top.max(c.dot(sun)));
                }
                (lo, hi, top)
            })
            .collect();
        let (lo, hi) = rects.iter().fold(
            (glam::DVec2::INFINITY, glam::DVec2::NEG_INFINITY),
            |(a, b), r| (a.min(r.0), b.max(r.1)),
        );
        // Cells half the median proxy's shadow across (so a proxy marks a few cells, not a
        // wide square around it), at most 1024 a side.
        let mut sizes: Vec<f64> = rects.iter().map(|r| (r.1 - r.0).max_element()).collect();
        sizes.sort_by(f64::total_cmp);
        let extent = (hi - lo).max_element().max(1e-9);
        let cell = (0.5 * sizes[sizes.len() / 2]).max(extent / 1024.0);
        let n = [
            ((hi.x - lo.x) / cell).floor() as usize + 1,
            ((hi.y - lo.y) / cell).floor() as usize + 1,
        ];
        let mut top = vec![f64::NEG_INFINITY; n[0] * n[1]];
        // Each rectangle grown by far more than the rounding of the dot products.
        let grow = glam::DVec2::splat(1e-9 * (lo.abs().max(hi.abs()).max_element() + extent));
        for (a, b, t) in rects {
            let at = |x: f64, k: usize| ((x / cell).floor().max(0.0) as usize).min(n[k] - 1);
            let (a, b) = (a - lo - grow, b - lo + grow);
            for j in at(a.y, 1)..=at(b.y, 1) {
                for i in at(a.x, 0)..=at(b.x, 0) {
                    let e = &mut top[j * n[0] + i];
                    *e = e.max(t);
                }
            }
        }
        Some(ShadowBound {
            sun,
            u,
            v,
            lo,
            cell,
            n,
            top,
        })
    }

    /// The sun it was made for.
    pub fn sun(&self) -> DVec3 {
        self.sun
    }

    /// Whether an object may lie on the ray from world point `p` towards the sun (`false`:
    /// certainly not, within `slack` world units of `p`).
    #[inline]
    pub fn may_shadow(&self, p: DVec3, slack: f64) -> bool {
        let q = (glam::DVec2::new(p.dot(self.u), p.dot(self.v)) - self.lo) / self.cell;
        // Within half a cell below the grid: cell 0 (a point on its edge may round below).
        if !(q.x >= -0.5 && q.y >= -0.5) {
            return false;
        }
        let (i, j) = (q.x.max(0.0) as usize, q.y.max(0.0) as usize);
        if i >= self.n[0] || j >= self.n[1] {
            return false;
        }
        self.top[j * self.n[0] + i] >= p.dot(self.sun) - slack
    }
}
