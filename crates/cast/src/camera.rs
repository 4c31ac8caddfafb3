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

/// A ray in f32: origin and unit direction; `t` is distance along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub o: Vec3,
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

    /// The f32 ray through pixel `(px, py)` (the f64 ray rounded, direction renormalised).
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

    /// The f32 ray through pixel `(px, py)` (the f64 ray rounded, direction renormalised).
    #[inline]
    pub fn ray(&self, px: u32, py: u32) -> Ray {
        let r = self.ray_f64(px, py);
        Ray {
            o: r.o.as_vec3(),
            d: r.d.as_vec3().normalize(),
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
