//! CPU twins of the shaders in `shaders/`, one function per shader, named after it, doing the
//! same f32 arithmetic in the same order; the tests compare them with what the device
//! computes (on lavapipe in CI).

use glam::{DMat4, DVec3, DVec4, Mat4, Vec3, Vec4};
use hc_cast::Camera;

/// How depth is stored (the paper's Eq. 1 with a finite far plane, or reverse-Z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DepthMode {
    /// Reverse-Z with an infinite far plane: `depth = near / z` (the default).
    ReverseZ {
        /// Near plane distance (world units).
        near: f64,
    },
    /// Standard depth `far (z - near) / (z (far - near))` in [0, 1], inverted by paper Eq. 1.
    Eq1 {
        /// Near plane distance.
        near: f64,
        /// Far plane distance.
        far: f64,
    },
}

impl DepthMode {
    /// The near plane.
    pub fn near(self) -> f64 {
        match self {
            DepthMode::ReverseZ { near } | DepthMode::Eq1 { near, .. } => near,
        }
    }
}

/// `clip_from_mesh`: world-minus-`origin` positions to Vulkan clip space for `cam` (row 0 of
/// the image at the top, so clip y points down), built in f64 and rounded once.
pub fn clip_from_mesh(cam: &Camera, origin: DVec3, mode: DepthMode) -> Mat4 {
    let (forward, right, up) = cam.basis();
    let t = (cam.fov_y * 0.5).tan();
    let aspect = f64::from(cam.width) / f64::from(cam.height);
    // view_from_mesh: rows are the camera basis; translation by the eye relative to origin.
    let e = cam.eye - origin;
    let view = DMat4::from_cols(
        DVec4::new(right.x, up.x, forward.x, 0.0),
        DVec4::new(right.y, up.y, forward.y, 0.0),
        DVec4::new(right.z, up.z, forward.z, 0.0),
        DVec4::new(-right.dot(e), -up.dot(e), -forward.dot(e), 1.0),
    );
    // The camera's ray through NDC (x, y) is forward + right * x * t * aspect + up * y * t, with
    // y = +1 at the top; Vulkan's clip y is +1 at the bottom, hence the sign.
    let (a, b) = match mode {
        // z_clip = near, w = z: depth = near / z.
        DepthMode::ReverseZ { near } => (0.0, near),
        // z_clip = far / (far - near) * (z - near): depth = far (z - near) / (z (far - near)).
        DepthMode::Eq1 { near, far } => (far / (far - near), -far * near / (far - near)),
    };
    let proj = DMat4::from_cols(
        DVec4::new(1.0 / (t * aspect), 0.0, 0.0, 0.0),
        DVec4::new(0.0, -1.0 / t, 0.0, 0.0),
        DVec4::new(0.0, 0.0, a, 1.0),
        DVec4::new(0.0, 0.0, b, 0.0),
    );
    (proj * view).as_mat4()
}

/// `bound.vert`: a mesh vertex to clip space, and its view depth (clip `w`).
pub fn bound_vert(pos: Vec3, clip_from_mesh: &Mat4) -> (Vec4, f32) {
    let c = *clip_from_mesh * pos.extend(1.0);
    (c, c.w)
}

/// `bound.frag`: the surface image's texel — 1 where the frontmost surface is a front face, 2
/// a back face (the eye is inside the volume; the image is cleared to 0, "not covered"), the
/// screen-space gradient of the view depth, and the fragment's depth `frag_z` as the depth
/// buffer stores it (clamped to [0, 1]).
pub fn bound_frag(front_facing: bool, dz_dx: f32, dz_dy: f32, frag_z: f32) -> [f32; 4] {
    [
        if front_facing { 1.0 } else { 2.0 },
        dz_dx,
        dz_dy,
        frag_z.clamp(0.0, 1.0),
    ]
}

/// `fullscreen.vert`: vertex `i` (0..3) of the triangle covering the viewport.
pub fn fullscreen_vert(i: u32) -> Vec4 {
    let p = glam::Vec2::new(((i << 1) & 2) as f32, (i & 2) as f32);
    (p * 2.0 - 1.0).extend(0.0).extend(1.0)
}

/// `distance.frag`'s push constants, as the shader lays them out (four `vec4`s).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DistancePush {
    /// `tan(fov/2) * aspect`, `tan(fov/2)`, near, 1 for Eq. 1.
    pub lens: [f32; 4],
    /// Relative margin, absolute margin, far (Eq. 1), quadratic margin (Eq. 1).
    pub margin: [f32; 4],
    /// `2 / width`, `2 / height`, `width - 1`, `height - 1`.
    pub pixel: [f32; 4],
    /// The snapping guard in pixels (`2^-subPixelPrecisionBits`: twice the largest vertex
    /// snap of the device's sub-pixel grid), unused, unused, unused.
    pub snap: [f32; 4],
}

impl DistancePush {
    /// The constants for `cam` in `mode` with margin `rel * t + abs`, on a device with
    /// `subpixel_bits` bits of sub-pixel precision.
    pub fn new(cam: &Camera, mode: DepthMode, rel: f32, abs: f32, subpixel_bits: u32) -> Self {
        let t = (cam.fov_y * 0.5).tan();
        let aspect = f64::from(cam.width) / f64::from(cam.height);
        let (eq1, far) = match mode {
            DepthMode::ReverseZ { .. } => (0.0, 0.0),
            DepthMode::Eq1 { far, .. } => (1.0, far as f32),
        };
        DistancePush {
            lens: [(t * aspect) as f32, t as f32, mode.near() as f32, eq1],
            margin: [rel, abs, far, 0.0],
            pixel: [
                2.0 / cam.width as f32,
                2.0 / cam.height as f32,
                (cam.width - 1) as f32,
                (cam.height - 1) as f32,
            ],
            snap: [(-(subpixel_bits.min(30) as f32)).exp2(), 0.0, 0.0, 0.0],
        }
    }

    /// The bytes pushed.
    pub fn bytes(&self) -> [u8; 64] {
        let mut b = [0u8; 64];
        for (k, v) in self
            .lens
            .iter()
            .chain(&self.margin)
            .chain(&self.pixel)
            .chain(&self.snap)
            .enumerate()
        {
            b[4 * k..4 * k + 4].copy_from_slice(&v.to_le_bytes());
        }
        b
    }
}

/// `distance.frag`: the start distance of pixel `(px, py)` from pass 1's surface image (RGBA:
/// coverage and facing, dz/dx, dz/dy, depth; [`bound_frag`]), row-major, `width` wide.
pub fn distance_frag(surface: &[[f32; 4]], width: u32, px: u32, py: u32, pc: &DistancePush) -> f32 {
    let near = pc.lens[2];
    let far = pc.margin[2];
    let eq1 = pc.lens[3] > 0.5;
    let at = |x: i32, y: i32| {
        let (x, y) = (
            x.clamp(0, pc.pixel[2] as i32) as usize,
            y.clamp(0, pc.pixel[3] as i32) as usize,
        );
        y * width as usize + x
    };
    let (x0, y0) = (px as i32, py as i32);
    let s0 = surface[at(x0, y0)];
    if s0[0] > 1.5 {
        return -1.0;
    }
    let (mut z_lo, mut any, mut clamped) = (f32::INFINITY, false, false);
    for dy in -1..=1 {
        for dx in -1..=1 {
            let i = at(x0 + dx, y0 + dy);
            let s = surface[i];
            if s[0] > 0.5 {
                let d = s[3];
                any = true;
                clamped = clamped || if eq1 { d <= 0.0 } else { d >= 1.0 };
                let z = if eq1 {
                    near * far / (far - d * (far - near))
                } else {
                    near / d
                };
                // The clamped neighbour coordinates, as the shader's `clamp`.
                let (qx, qy) = ((i % width as usize) as i32, (i / width as usize) as i32);
                let off = ((x0 - qx) as f32, (y0 - qy) as f32);
                let z_here = z + s[1] * off.0 + s[2] * off.1;
                let snap = (s[1].abs() + s[2].abs()) * pc.snap[0];
                z_lo = z_lo.min(z_here - snap);
            }
        }
    }
    if !any {
        f32::INFINITY
    } else if clamped || s0[0] < 0.5 {
        // Uncovered next to a covered neighbour: just outside a silhouette against nothing,
        // where the face the exact ray may enter can be seen by no neighbour (`distance.frag`).
        0.0
    } else {
        let x = (px as f32 + 0.5) * pc.pixel[0] - 1.0;
        let y = (py as f32 + 0.5) * pc.pixel[1] - 1.0;
        let dir = Vec3::new(x * pc.lens[0], y * pc.lens[1], 1.0);
        let t = z_lo * dir.length();
        (t - (pc.margin[0] * t + pc.margin[1] + pc.margin[3] * t * t)).max(0.0)
    }
}

/// `bound_distance.frag` (the single-pass variant): the start distance a front- or
/// back-facing fragment at pixel `(px, py)` writes, from its depth `frag_z`, view depth
/// `view_z` and that depth's screen-space gradient.
#[allow(clippy::too_many_arguments)]
pub fn bound_distance_frag(
    front_facing: bool,
    frag_z: f32,
    view_z: f32,
    dz_dx: f32,
    dz_dy: f32,
    px: u32,
    py: u32,
    pc: &DistancePush,
) -> f32 {
    let eq1 = pc.lens[3] > 0.5;
    let clamped = if eq1 { frag_z <= 0.0 } else { frag_z >= 1.0 };
    if !front_facing {
        -1.0
    } else if clamped {
        0.0
    } else {
        let z = view_z - (dz_dx.abs() + dz_dy.abs()) * pc.snap[0];
        let x = (px as f32 + 0.5) * pc.pixel[0] - 1.0;
        let y = (py as f32 + 0.5) * pc.pixel[1] - 1.0;
        let dir = Vec3::new(x * pc.lens[0], y * pc.lens[1], 1.0);
        let t = z * dir.length();
        (t - (pc.margin[0] * t + pc.margin[1] + pc.margin[3] * t * t)).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::{DepthMode, clip_from_mesh};
    use glam::DVec3;
    use hc_cast::Camera;

    /// A point on a pixel's ray projects to that pixel's centre, at the depth of its mode.
    #[test]
    fn projection_matches_the_camera_rays() {
        let cam = Camera::look_at(
            DVec3::new(100.0, 50.0, -30.0),
            DVec3::new(40.0, 0.0, 60.0),
            50.0,
            64,
            48,
        )
        .unwrap();
        let origin = DVec3::new(30.0, -5.0, 20.0);
        for mode in [
            DepthMode::ReverseZ { near: 0.1 },
            DepthMode::Eq1 {
                near: 0.5,
                far: 5000.0,
            },
        ] {
            let m = clip_from_mesh(&cam, origin, mode);
            for (px, py) in [(0u32, 0u32), (63, 0), (10, 40), (32, 24)] {
                let ray = cam.ray_f64(px, py);
                let p = ray.o + ray.d * 200.0 - origin;
                let c = m * p.as_vec3().extend(1.0);
                let (sx, sy) = ((c.x / c.w + 1.0) * 32.0, (c.y / c.w + 1.0) * 24.0);
                assert!(
                    (sx - (px as f32 + 0.5)).abs() < 1e-3 && (sy - (py as f32 + 0.5)).abs() < 1e-3,
                    "{mode:?} pixel ({px}, {py}) -> ({sx}, {sy})"
                );
                let z = ray.d.dot(cam.basis().0) * 200.0;
                let want = match mode {
                    DepthMode::ReverseZ { near } => near / z,
                    DepthMode::Eq1 { near, far } => far * (z - near) / (z * (far - near)),
                };
                assert!(
                    (f64::from(c.z / c.w) - want).abs() < 1e-6 * want.abs().max(1e-3),
                    "{mode:?}"
                );
            }
        }
    }
}
