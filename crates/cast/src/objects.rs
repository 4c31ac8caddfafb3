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

use crate::shade::{Effects, FOG, Shading, fog_amount, srgb_to_linear};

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

    /// Whether an object lies on the ray `o + t d`, `t > 0`.
    #[inline]
    pub fn occluded(&self, o: DVec3, d: DVec3, stats: &mut BvhStats) -> bool {
        self.nearest(o, d, 0.0, f64::INFINITY, stats).is_some()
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
            Vec3::new(
                srgb_to_linear(t[0]),
                srgb_to_linear(t[1]),
                srgb_to_linear(t[2]),
            )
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

/// The `cpu` source's objects: folds the proxies' exact entries into a distance buffer that
/// holds the terrain's (each pixel the least of the two, INSIDE where the eye is in a proxy),
/// as the GPU module draws the proxies into the same depth pass as the terrain's bounding
/// mesh. Each proxy is "rasterized" on the CPU: the pixels of its corners' screen rectangle
/// (the whole screen when a corner is not in front of the eye) get the f64 ray's slab entry,
/// less the `cpu` margin times `margin_scale` (the object cast runs in f32 relative to the
/// BVH's origin). Exact: a pixel outside the rectangle cannot see the box (a box's projection
/// is the hull of its corners').
pub fn fold_proxies(
    out: &mut crate::DistanceBuffer,
    cam: &crate::Camera,
    proxies: &[hc_scene::OrientedBox],
    cell: f32,
    margin_scale: f32,
) {
    use crate::distance::{INSIDE, margin};
    debug_assert_eq!((out.width, out.height), (cam.width, cam.height));
    let (w, h) = (cam.width, cam.height);
    let rays = cam.rays();
    let (forward, right, up) = cam.basis();
    let tan_y = (cam.fov_y * 0.5).tan();
    let tan_x = tan_y * f64::from(w) / f64::from(h);
    let scale = margin_scale.max(1.0);
    for b in proxies {
        // The corners' pixel rectangle, or the whole screen.
        let mut rect = Some((
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ));
        for c in &b.corners {
            let v = *c - cam.eye;
            let z = v.dot(forward);
            if z <= 1e-9 * v.length() {
                rect = None;
                break;
            }
            let x = v.dot(right) / (z * tan_x);
            let y = v.dot(up) / (z * tan_y);
            let px = (x + 1.0) * 0.5 * f64::from(w) - 0.5;
            let py = (1.0 - y) * 0.5 * f64::from(h) - 0.5;
            if let Some(r) = &mut rect {
                *r = (r.0.min(px), r.1.min(py), r.2.max(px), r.3.max(py));
            }
        }
        let (x0, y0, x1, y1) = match rect {
            Some((a, b, c, d)) => {
                if c < -1.0 || d < -1.0 || a > f64::from(w) || b > f64::from(h) {
                    continue;
                }
                let lo = |v: f64, n: u32| (v.floor() - 1.0).clamp(0.0, f64::from(n - 1)) as u32;
                let hi = |v: f64, n: u32| (v.ceil() + 1.0).clamp(0.0, f64::from(n - 1)) as u32;
                (lo(a, w), lo(b, h), hi(c, w), hi(d, h))
            }
            None => (0, 0, w - 1, h - 1),
        };
        for py in y0..=y1 {
            for px in x0..=x1 {
                let r = rays.ray_f64(px, py);
                let Some(t) = b.entry(r.o, r.d) else {
                    continue;
                };
                let v = if t <= 0.0 {
                    INSIDE
                } else {
                    let t = t as f32;
                    (t - scale * margin(t, cell)).max(0.0)
                };
                // INSIDE (-1) below every start, BYPASS (+inf) above: the least is the answer.
                let i = (py * w + px) as usize;
                out.t[i] = out.t[i].min(v);
            }
        }
    }
}
