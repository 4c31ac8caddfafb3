//! Cameras without roll (paper section 4): eye, yaw, pitch, vertical field of view, viewport.
//!
//! `yaw = 0, pitch = 0` looks along +z; positive yaw turns towards +x, positive pitch up. The
//! basis is built from yaw and pitch directly, never from a cross product with the world up
//! vector, so looking straight down or up is as well defined as looking ahead. The basis and
//! ray directions are computed in f64; the fast casters take them rounded to f32, the
//! reference caster as they are, so both cast the same rays.

use glam::{DVec3, Vec3};

/// A pinhole camera. Row 0 of the image is the top; rays go through pixel centres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position (world units).
    pub eye: DVec3,
    /// Heading in radians about +y (0 looks along +z, pi/2 along +x).
    pub yaw: f64,
    /// Elevation in radians, in [-pi/2, pi/2] (negative looks down).
    pub pitch: f64,
    /// Vertical field of view in radians, in (0, pi).
    pub fov_y: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// A ray for the f32 casters: unit direction in f32, origin kept in f64 (the eye exactly), so
/// that [`crate::GridRay::new`] can place it relative to the cell it starts in before anything
/// is rounded to f32 (world-scale coordinates: at 1e7 m an f32 origin is off by up to 0.5 m);
/// `t` is distance along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin (exact).
    pub o: DVec3,
    /// Unit direction.
    pub d: Vec3,
}

/// A ray in f64, for the reference caster.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayD {
    /// Origin.
    pub o: DVec3,
    /// Unit direction.
    pub d: DVec3,
}

impl Camera {
    /// A camera at `eye` looking at `target` (up = +y). `None` when they coincide.
    pub fn look_at(
        eye: DVec3,
        target: DVec3,
        fov_y_deg: f64,
        width: u32,
        height: u32,
    ) -> Option<Camera> {
        let v = target - eye;
        let len = v.length();
        if !(len > 0.0 && len.is_finite()) {
            return None;
        }
        let yaw = v.x.atan2(v.z);
        let pitch = (v.y / len).clamp(-1.0, 1.0).asin();
        Some(Camera {
            eye,
            yaw,
            pitch,
            fov_y: fov_y_deg.to_radians(),
            width,
            height,
        })
    }

    /// `(forward, right, up)`, orthonormal, in world space (`world_from_view` columns).
    pub fn basis(&self) -> (DVec3, DVec3, DVec3) {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let forward = DVec3::new(sy * cp, sp, cy * cp);
        // Right-handed, Y up: looking along +z, right is -x.
        let right = DVec3::new(-cy, 0.0, sy);
        let up = DVec3::new(-sy * sp, cp, -cy * sp);
        (forward, right, up)
    }

    /// Unit direction through the centre of pixel `(px, py)`, row 0 at the top.
    pub fn dir_f64(&self, px: f64, py: f64) -> DVec3 {
        self.rays().dir_f64(px, py)
    }

    /// The f64 ray through pixel `(px, py)`.
    pub fn ray_f64(&self, px: u32, py: u32) -> RayD {
        self.rays().ray_f64(px, py)
    }

    /// The ray through pixel `(px, py)` for the f32 casters (the f64 direction rounded and
    /// renormalised, the eye as it is).
    pub fn ray(&self, px: u32, py: u32) -> Ray {
        self.rays().ray(px, py)
    }

    /// The camera's basis and pixel scales, computed once for a frame of rays.
    pub fn rays(&self) -> RayGen {
        let (forward, right, up) = self.basis();
        let t = (self.fov_y * 0.5).tan();
        let aspect = f64::from(self.width) / f64::from(self.height);
        RayGen {
            eye: self.eye,
            forward,
            right: right * (t * aspect),
            up: up * t,
            inv_w: 1.0 / f64::from(self.width),
            inv_h: 1.0 / f64::from(self.height),
        }
    }
}

/// Primary rays of one camera: the basis, scaled by the field of view, precomputed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayGen {
    eye: DVec3,
    forward: DVec3,
    right: DVec3,
    up: DVec3,
    inv_w: f64,
    inv_h: f64,
}

impl RayGen {
    /// The unnormalised direction through pixel `(px, py)`'s centre as a linear function of
    /// the pixel: `d0 + dx px + dy py` (the same `forward + right x + up y` the rays are).
    pub fn linear(&self) -> (DVec3, DVec3, DVec3) {
        let (dx, dy) = (
            self.right * (2.0 * self.inv_w),
            self.up * (-2.0 * self.inv_h),
        );
        let d0 = self.forward + self.right * (self.inv_w - 1.0) + self.up * (1.0 - self.inv_h);
        (d0, dx, dy)
    }

    /// Forward (unit), right and up (scaled by the field of view), as [`RayGen::linear`]
    /// combines them.
    pub fn basis(&self) -> (DVec3, DVec3, DVec3) {
        (self.forward, self.right, self.up)
    }

    /// Unit direction through image point `(px, py)` (pixel centres are at `+0.5`).
    #[inline]
    pub fn dir_f64(&self, px: f64, py: f64) -> DVec3 {
        let x = 2.0 * (px + 0.5) * self.inv_w - 1.0;
        let y = 1.0 - 2.0 * (py + 0.5) * self.inv_h;
        (self.forward + self.right * x + self.up * y).normalize()
    }

    /// The f64 ray through pixel `(px, py)`.
    #[inline]
    pub fn ray_f64(&self, px: u32, py: u32) -> RayD {
        RayD {
            o: self.eye,
            d: self.dir_f64(f64::from(px), f64::from(py)),
        }
    }

    /// The ray through pixel `(px, py)` for the f32 casters (the f64 direction rounded and
    /// renormalised, the eye as it is).
    #[inline]
    pub fn ray(&self, px: u32, py: u32) -> Ray {
        let r = self.ray_f64(px, py);
        Ray {
            o: r.o,
            d: r.d.as_vec3().normalize(),
        }
    }
}

impl RayGen {
    /// The same rays computed in f32 (see [`RayGen32`]).
    pub fn f32(&self) -> RayGen32 {
        RayGen32 {
            eye: self.eye,
            forward: self.forward.as_vec3().to_array(),
            right: self.right.as_vec3().to_array(),
            up: self.up.as_vec3().to_array(),
            two_inv_w: (2.0 * self.inv_w) as f32,
            two_inv_h: (2.0 * self.inv_h) as f32,
        }
    }
}

/// Primary rays in f32: what the casters cast. The basis is the f64 one rounded once per frame;
/// each direction is `forward + right x + up y` evaluated and normalised in f32 — a handful of
/// operations and no f64 a pixel. The SIMD packet kernels evaluate exactly these operations in
/// this order, lane by lane, so a scalar and a packet cast of one pixel see the same bits.
/// Within a few units of 2^-24 of the f64 ray rounded (a test keeps it so). The eye stays f64:
/// the casters' grid frames start at its cell ([`crate::GridRay::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayGen32 {
    /// Eye (exact).
    pub eye: DVec3,
    /// Forward unit vector.
    pub forward: [f32; 3],
    /// Right, scaled by `tan(fov/2) * aspect`.
    pub right: [f32; 3],
    /// Up, scaled by `tan(fov/2)`.
    pub up: [f32; 3],
    /// `2 / width`.
    pub two_inv_w: f32,
    /// `2 / height`.
    pub two_inv_h: f32,
}

impl RayGen32 {
    /// Unit direction through the centre of pixel `(px, py)`.
    #[inline(always)]
    pub fn dir(&self, px: u32, py: u32) -> [f32; 3] {
        let x = (px as f32 + 0.5) * self.two_inv_w - 1.0;
        let y = 1.0 - (py as f32 + 0.5) * self.two_inv_h;
        let (f, r, u) = (self.forward, self.right, self.up);
        let d = [
            f[0] + r[0] * x + u[0] * y,
            f[1] + r[1] * x + u[1] * y,
            f[2] + r[2] * x + u[2] * y,
        ];
        let inv = 1.0 / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        [d[0] * inv, d[1] * inv, d[2] * inv]
    }

    /// The ray through the centre of pixel `(px, py)`.
    #[inline(always)]
    pub fn ray(&self, px: u32, py: u32) -> Ray {
        Ray {
            o: self.eye,
            d: Vec3::from_array(self.dir(px, py)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_everywhere_including_straight_down() {
        for &(yaw, pitch) in &[
            (0.0, 0.0),
            (1.0, -0.3),
            (-2.0, 1.2),
            (0.7, -std::f64::consts::FRAC_PI_2),
            (3.0, std::f64::consts::FRAC_PI_2),
        ] {
            let c = Camera {
                eye: DVec3::ZERO,
                yaw,
                pitch,
                fov_y: 1.0,
                width: 4,
                height: 3,
            };
            let (f, r, u) = c.basis();
            for v in [f, r, u] {
                assert!((v.length() - 1.0).abs() < 1e-12);
            }
            assert!(f.dot(r).abs() < 1e-12 && f.dot(u).abs() < 1e-12 && r.dot(u).abs() < 1e-12);
            // Right-handed: right x up = -forward (looking along +z, right is -x).
            assert!((r.cross(u) + f).length() < 1e-12);
            assert!(r.y.abs() < 1e-12, "no roll");
        }
    }

    #[test]
    fn f32_rays_are_the_f64_rays_rounded() {
        // Wide, narrow, tilted and straight-down cameras; every pixel of a small image and the
        // corners of a large one.
        for &(yaw, pitch, fov, w, h) in &[
            (0.3, -0.4, 1.0, 64, 48),
            (2.5, -std::f64::consts::FRAC_PI_2, 1.6, 33, 17),
            (-1.0, 0.2, 0.05, 40, 40),
            (0.0, -0.01, 1.2, 3840, 2160),
        ] {
            let cam = Camera {
                eye: DVec3::new(1e4, 2e3, -3e3),
                yaw,
                pitch,
                fov_y: fov,
                width: w,
                height: h,
            };
            let (g, g32) = (cam.rays(), cam.rays().f32());
            let step = if w > 100 { w - 1 } else { 1 };
            for py in (0..h).step_by(if h > 100 { (h - 1) as usize } else { 1 }) {
                for px in (0..w).step_by(step as usize) {
                    let want = g.ray_f64(px, py).d;
                    let got = g32.ray(px, py);
                    let err = (got.d.as_dvec3() - want).length();
                    assert!(
                        err < 4e-7,
                        "pixel ({px}, {py}) of {cam:?}: direction off by {err}"
                    );
                    assert_eq!(got.o, cam.eye);
                }
            }
        }
    }

    #[test]
    fn look_at_points_the_centre_ray_at_the_target() {
        let eye = DVec3::new(10.0, 50.0, -3.0);
        let target = DVec3::new(-20.0, 0.0, 40.0);
        let c = Camera::look_at(eye, target, 60.0, 101, 51).unwrap();
        let d = c.dir_f64(50.0, 25.0);
        assert!((d - (target - eye).normalize()).length() < 1e-12);
        // Row 0 is the top: its rays point higher than the bottom row's.
        assert!(c.dir_f64(50.0, 0.0).y > c.dir_f64(50.0, 50.0).y);
        assert!(Camera::look_at(eye, eye, 60.0, 1, 1).is_none());
        // Straight down.
        let down = Camera::look_at(eye, eye - DVec3::Y, 60.0, 3, 3).unwrap();
        assert!((down.dir_f64(1.0, 1.0) + DVec3::Y).length() < 1e-12);
    }
}
