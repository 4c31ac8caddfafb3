//! The viewer's camera (paper section 4: no roll, the up vector always perpendicular to the
//! field's base plane): fly mode (move along the view, strafe, rise and sink, mouse look),
//! orbit mode around a pivot, terrain following, a floor above the surface, speeds scaled to
//! the field's extent, motion integrated over real time so it does not depend on the frame
//! rate.

use glam::DVec3;
use hc_cast::Camera;
use hc_field::HeightField;

/// The surface height under a point, for following the terrain and keeping the eye above it.
pub trait Ground {
    /// Height of the surface at world `(x, z)`, or `None` outside the field.
    fn height_at(&self, x: f64, z: f64) -> Option<f64>;
}

impl Ground for HeightField {
    /// The caster's bilinear surface ([`HeightField::height_at`]).
    fn height_at(&self, x: f64, z: f64) -> Option<f64> {
        HeightField::height_at(self, x, z)
    }
}

/// A movement key of the fly mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Move {
    /// Along the view (W).
    Forward,
    /// Against the view (S).
    Back,
    /// Strafe left (A).
    Left,
    /// Strafe right (D).
    Right,
    /// Straight up (E or Space).
    Up,
    /// Straight down (Q or Ctrl).
    Down,
}

impl Move {
    fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// How the camera moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// Free flight.
    Fly,
    /// Around `pivot`: mouse motion turns the view about it, movement keys change the
    /// distance (forward/back) and turn (left/right).
    Orbit {
        /// The point orbited.
        pivot: DVec3,
    },
}

/// The viewer's camera state and its response to input.
#[derive(Clone, Debug)]
pub struct Controller {
    eye: DVec3,
    yaw: f64,
    pitch: f64,
    fov_y: f64,
    mode: Mode,
    held: u8,
    fast: bool,
    /// Base speed, world units per second (from the field's extent).
    base_speed: f64,
    /// Speed multiplier from the scroll wheel.
    speed_scale: f64,
    /// Keep the eye this far above the ground (terrain following), when set.
    follow: Option<f64>,
    /// Lowest height above the ground the eye may take, unless `allow_below`.
    clearance: f64,
    allow_below: bool,
    home: (DVec3, f64, f64),
}

/// Radians of turn per pixel of mouse motion.
const LOOK_PER_PX: f64 = 0.003;
/// Pitch stays inside (-89, 89) degrees: straight up or down has no heading.
const PITCH_LIMIT: f64 = 89.0 * std::f64::consts::PI / 180.0;
/// Shift multiplies the speed by this.
const FAST: f64 = 5.0;
/// One scroll step multiplies the speed by this.
const SCROLL_STEP: f64 = 1.25;

impl Controller {
    /// A controller starting at `camera` over a field whose larger side is `extent` world
    /// units and whose cell is `cell`: the base speed crosses the field in 20 s, and the eye
    /// stays at least two cells above the ground.
    pub fn new(camera: &Camera, extent: f64, cell: f64) -> Self {
        Controller {
            eye: camera.eye,
            yaw: camera.yaw,
            pitch: camera.pitch.clamp(-PITCH_LIMIT, PITCH_LIMIT),
            fov_y: camera.fov_y,
            mode: Mode::Fly,
            held: 0,
            fast: false,
            base_speed: (extent / 20.0).max(1e-6),
            speed_scale: 1.0,
            follow: None,
            clearance: 2.0 * cell,
            allow_below: false,
            home: (camera.eye, camera.yaw, camera.pitch),
        }
    }

    /// Lets the eye go below the surface (`--allow-below`).
    pub fn allow_below(&mut self, on: bool) {
        self.allow_below = on;
    }

    /// A movement key pressed or released.
    pub fn key(&mut self, m: Move, pressed: bool) {
        if pressed {
            self.held |= m.bit();
        } else {
            self.held &= !m.bit();
        }
    }

    /// Shift held (fast).
    pub fn set_fast(&mut self, on: bool) {
        self.fast = on;
    }

    /// Releases every key (the window lost focus).
    pub fn release_all(&mut self) {
        self.held = 0;
        self.fast = false;
    }

    /// Mouse motion while looking: `dx` right, `dy` down, in pixels.
    pub fn look(&mut self, dx: f64, dy: f64) {
        self.yaw -= dx * LOOK_PER_PX;
        self.pitch = (self.pitch - dy * LOOK_PER_PX).clamp(-PITCH_LIMIT, PITCH_LIMIT);
        if let Mode::Orbit { pivot } = self.mode {
            // The eye moves on the sphere around the pivot, still looking at it.
            let r = (self.eye - pivot).length();
            self.eye = pivot - self.forward() * r;
        }
    }

    /// Scroll wheel: `steps` notches up (faster) or down (slower).
    pub fn scroll(&mut self, steps: f64) {
        self.speed_scale = (self.speed_scale * SCROLL_STEP.powf(steps)).clamp(1e-3, 1e3);
    }

    /// Orbits `pivot` (the point under the cursor) from where the eye is now.
    pub fn orbit(&mut self, pivot: DVec3) {
        let to = pivot - self.eye;
        if to.length() > 0.0 {
            let d = to.normalize();
            self.yaw = d.x.atan2(d.z);
            self.pitch = d.y.asin().clamp(-PITCH_LIMIT, PITCH_LIMIT);
        }
        self.mode = Mode::Orbit { pivot };
    }

    /// Back to free flight.
    pub fn fly(&mut self) {
        self.mode = Mode::Fly;
    }

    /// Terrain following: keep the eye at its present height above the ground (`true`), or
    /// not.
    pub fn follow_terrain(&mut self, on: bool, ground: &dyn Ground) {
        self.follow = if on {
            let g = ground.height_at(self.eye.x, self.eye.z).unwrap_or(0.0);
            Some((self.eye.y - g).max(self.clearance))
        } else {
            None
        };
    }

    /// Whether terrain following is on.
    pub fn following(&self) -> bool {
        self.follow.is_some()
    }

    /// Back to the scene's camera (Home).
    pub fn reset(&mut self) {
        (self.eye, self.yaw, self.pitch) = self.home;
        self.mode = Mode::Fly;
        self.speed_scale = 1.0;
    }

    /// The speed now, world units per second.
    pub fn speed(&self) -> f64 {
        self.base_speed * self.speed_scale * if self.fast { FAST } else { 1.0 }
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    fn forward(&self) -> DVec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        DVec3::new(sy * cp, sp, cy * cp)
    }

    /// Advances the camera by `dt` seconds of held keys, then applies terrain following and
    /// the floor. Returns whether the camera moved.
    pub fn update(&mut self, dt: f64, ground: &dyn Ground) -> bool {
        let before = (self.eye, self.yaw, self.pitch);
        let dt = dt.clamp(0.0, 0.25); // a stall (window dragged) is not a jump across the field
        let step = self.speed() * dt;
        let held = |m: Move| if self.held & m.bit() != 0 { 1.0 } else { 0.0 };
        let along = held(Move::Forward) - held(Move::Back);
        let side = held(Move::Right) - held(Move::Left);
        let rise = held(Move::Up) - held(Move::Down);
        match self.mode {
            Mode::Fly => {
                let (fwd, right, _) = self.basis();
                self.eye += (fwd * along + right * side + DVec3::Y * rise) * step;
            }
            Mode::Orbit { pivot } => {
                // Forward/back: nearer or farther (never through the pivot); left/right: turn
                // about the vertical through the pivot at a rate that crosses a quarter turn
                // in about 1.5 s.
                let r = (self.eye - pivot).length();
                let r = (r - along * step).max(self.clearance.max(1e-3));
                self.yaw -= side * dt;
                self.pitch = (self.pitch - rise * dt * 0.5).clamp(-PITCH_LIMIT, PITCH_LIMIT);
                self.eye = pivot - self.forward() * r;
            }
        }
        if let Some(g) = ground.height_at(self.eye.x, self.eye.z) {
            if let Some(above) = self.follow {
                // Rising and sinking change the height kept.
                let above = (above + rise * step).max(self.clearance);
                self.follow = Some(above);
                self.eye.y = g + above;
            } else if !self.allow_below {
                self.eye.y = self.eye.y.max(g + self.clearance);
            }
        }
        (self.eye, self.yaw, self.pitch) != before
    }

    /// `(forward, right, up)` as the caster's camera has them.
    fn basis(&self) -> (DVec3, DVec3, DVec3) {
        self.camera(1, 1).basis()
    }

    /// The camera for a `w x h` viewport.
    pub fn camera(&self, w: u32, h: u32) -> Camera {
        Camera {
            eye: self.eye,
            yaw: self.yaw,
            pitch: self.pitch,
            fov_y: self.fov_y,
            width: w,
            height: h,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// A plane `y = a x + b z + c` over `[0, 1000]^2`.
    struct Plane(f64, f64, f64);
    impl Ground for Plane {
        fn height_at(&self, x: f64, z: f64) -> Option<f64> {
            ((0.0..=1000.0).contains(&x) && (0.0..=1000.0).contains(&z))
                .then_some(self.0 * x + self.1 * z + self.2)
        }
    }

    fn start() -> Controller {
        let cam = Camera {
            eye: DVec3::new(500.0, 100.0, 500.0),
            yaw: 0.0,
            pitch: 0.0,
            fov_y: 0.8,
            width: 80,
            height: 60,
        };
        Controller::new(&cam, 1000.0, 1.0)
    }

    #[test]
    fn motion_does_not_depend_on_the_frame_rate() {
        let g = Plane(0.0, 0.0, 0.0);
        let (mut a, mut b) = (start(), start());
        a.key(Move::Forward, true);
        b.key(Move::Forward, true);
        for _ in 0..10 {
            a.update(0.1, &g);
        }
        for _ in 0..100 {
            b.update(0.01, &g);
        }
        let (ea, eb) = (a.camera(1, 1).eye, b.camera(1, 1).eye);
        assert!((ea - eb).length() < 1e-9, "{ea} {eb}");
        // One second at the base speed: a twentieth of the field, along +z (yaw 0).
        assert!(
            (ea.z - 550.0).abs() < 1e-9 && (ea.x - 500.0).abs() < 1e-9,
            "{ea}"
        );
    }

    #[test]
    fn no_roll_and_pitch_stays_short_of_vertical() {
        let mut c = start();
        c.look(0.0, -1e6);
        let cam = c.camera(8, 6);
        assert!(cam.pitch < PITCH_LIMIT + 1e-12);
        let (_, right, _) = cam.basis();
        assert!(
            right.y.abs() < 1e-12,
            "the right vector stays horizontal: {right}"
        );
        // Mouse right turns right: forward moves towards the old right vector.
        let mut c = start();
        let (_, right0, _) = c.camera(8, 6).basis();
        c.look(100.0, 0.0);
        let (f1, _, _) = c.camera(8, 6).basis();
        assert!(f1.dot(right0) > 0.0);
    }

    #[test]
    fn the_floor_keeps_the_eye_above_the_ground_unless_allowed_below() {
        let g = Plane(0.1, 0.0, 50.0);
        let mut c = start();
        c.key(Move::Down, true);
        for _ in 0..100 {
            c.update(0.1, &g);
            let e = c.camera(1, 1).eye;
            assert!(e.y >= g.height_at(e.x, e.z).unwrap() + 2.0 - 1e-9);
        }
        let mut c = start();
        c.allow_below(true);
        c.key(Move::Down, true);
        for _ in 0..100 {
            c.update(0.1, &g);
        }
        let e = c.camera(1, 1).eye;
        assert!(e.y < g.height_at(e.x, e.z).unwrap());
    }

    #[test]
    fn terrain_following_keeps_the_height_above_ground() {
        let g = Plane(0.0, 0.05, 10.0);
        let mut c = start();
        c.follow_terrain(true, &g);
        let e0 = c.camera(1, 1).eye;
        let above = e0.y - g.height_at(e0.x, e0.z).unwrap();
        c.key(Move::Forward, true);
        for _ in 0..20 {
            c.update(0.05, &g);
            let e = c.camera(1, 1).eye;
            assert!((e.y - g.height_at(e.x, e.z).unwrap() - above).abs() < 1e-9);
        }
    }

    #[test]
    fn orbit_keeps_looking_at_the_pivot_and_home_resets() {
        let g = Plane(0.0, 0.0, 0.0);
        let mut c = start();
        let pivot = DVec3::new(600.0, 0.0, 700.0);
        c.orbit(pivot);
        c.look(250.0, 40.0);
        c.key(Move::Right, true);
        c.update(0.3, &g);
        let cam = c.camera(1, 1);
        let (fwd, _, _) = cam.basis();
        let to = (pivot - cam.eye).normalize();
        assert!(fwd.dot(to) > 1.0 - 1e-9, "{fwd} vs {to}");
        c.reset();
        assert_eq!(c.camera(1, 1).eye, DVec3::new(500.0, 100.0, 500.0));
        assert_eq!(c.mode(), Mode::Fly);
    }

    #[test]
    fn speeds_scale_with_the_field_and_the_wheel() {
        let small = Controller::new(&start().camera(1, 1), 512.0, 1.0);
        let big = Controller::new(&start().camera(1, 1), 164_000.0, 160.0);
        assert!((big.speed() / small.speed() - 164_000.0 / 512.0).abs() < 1e-9);
        let mut c = start();
        let s0 = c.speed();
        c.scroll(2.0);
        assert!((c.speed() / s0 - 1.5625).abs() < 1e-12);
        c.set_fast(true);
        assert!((c.speed() / s0 - 1.5625 * FAST).abs() < 1e-9);
    }

    #[test]
    fn ground_of_a_field_is_its_bilinear_surface() {
        use hc_field::{Grid, Quant};
        let q = [0u16, 10, 20, 30];
        let f = HeightField::new(Grid::from_row_major_u16(2, 2, &q, Quant::IDENTITY, 0), 10.0);
        assert_eq!(f.height_at(0.0, 0.0), Some(0.0));
        assert_eq!(f.height_at(10.0, 10.0), Some(30.0));
        assert_eq!(f.height_at(5.0, 5.0), Some(15.0));
        assert_eq!(f.height_at(-1.0, 5.0), None);
    }
}
