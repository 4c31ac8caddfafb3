//! The viewer's side of the pipeline, shared between the window's thread (input) and the
//! GPU/display thread (the stages): the live state that keys change, the frame source that
//! turns it into a view per frame, the sink that shows frames in the window, and the observer
//! that keeps the statistics the title shows. A change reaches the screen through the
//! pipeline's `Changes` like any other: it enters with the next frame's view.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::Instant;

use glam::DVec3;
use hc_cast::{Camera, Effect, Effects, Method};
use hc_field::HeightField;
use hc_gpu::{ByteOrder, Presented, Presenter};
use hc_pipeline::{FrameSource, FrameStats, Observer, Sink, StageError, View, Workspace};
use hc_session::{LevelCommand, LiveCommand, LiveCommandError, LiveTarget, Switch};

use crate::controller::{Controller, Move};
use crate::input::Key;

/// The bounding level: chosen by the size rule, or fixed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelChoice {
    /// The size rule's level.
    Auto,
    /// This level.
    Fixed(usize),
}

/// Effect toggles by key, in the order the help lists them (F2 ..).
pub const EFFECT_KEYS: [(u8, Effect); 7] = [
    (2, Effect::Normals),
    (3, Effect::Texture),
    (4, Effect::Mip),
    (5, Effect::TracedShadows),
    (6, Effect::BakedShadows),
    (7, Effect::Fog),
    (8, Effect::Sky),
];

/// The last frames' statistics, for the title and the overlay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LiveStats {
    /// Frames shown.
    pub frames: u64,
    /// Frames per second (smoothed over the last few).
    pub fps: f64,
    /// Distance-stage ms of the last frame.
    pub distance_ms: f64,
    /// Cast-stage ms.
    pub cast_ms: f64,
    /// Display-stage ms (the colour buffer's upload and present: Table 2's "download").
    pub display_ms: f64,
    /// The stage that bounds the frame rate.
    pub bound: &'static str,
    /// Cells a ray.
    pub cells_per_ray: f64,
    /// The distance source.
    pub source: &'static str,
    /// Method and level of the last frame shown.
    pub method: &'static str,
    /// Its bounding level.
    pub level: usize,
    /// Its profile's index.
    pub profile: u8,
    /// Rays a pixel along each axis.
    pub supersample: u8,
    /// The last switch's way to the screen: frames shown after it until one carried it, and
    /// milliseconds.
    pub latency: Option<(u64, f64)>,
}

impl LiveStats {
    /// The window title's short form.
    pub fn title(&self) -> String {
        format!(
            "heightcast — {} L{} — {:.1} fps — distance {:.0} ms ({}), cast {:.0} ms, display {:.1} ms — {}-bound",
            self.method,
            self.level,
            self.fps,
            self.distance_ms,
            self.source,
            self.cast_ms,
            self.display_ms,
            self.bound
        )
    }
}

/// What the keys change, read by the frame source at each frame.
pub struct State {
    /// The camera.
    pub controller: Controller,
    /// The window's inner size.
    pub window: (u32, u32),
    /// No work while minimised.
    pub minimised: bool,
    /// The viewer is closing.
    pub quit: bool,
    /// No frames are made while paused (a profiler's `pause`).
    pub paused: bool,
    /// Traversal method.
    pub method: Method,
    /// Bounding level.
    pub level: LevelChoice,
    /// The size rule's level, and the levels the pack has.
    pub levels: (usize, usize),
    /// Effects.
    pub effects: Effects,
    /// Effects the pack's data allows (texture, baked shadows).
    pub available: Vec<Effect>,
    /// Fog distance for the fog toggle.
    pub fog_distance: f32,
    /// Screenshots asked for (a file, or `None`: a name with the time).
    pub screenshots: Vec<Option<PathBuf>>,
    /// Orbit the point under the cursor at the next shown frame.
    pub orbit: bool,
    /// Cursor position in window pixels.
    pub cursor: Option<(f64, f64)>,
    /// Mouse look active (a button held).
    pub looking: bool,
    /// Keep the height above the ground.
    pub follow: bool,
    /// Statistics of the frames shown.
    pub stats: LiveStats,
    /// A switch waiting to reach the screen: frames shown when it was made, and when.
    pub pending: Option<(u64, Instant)>,
    /// Render profile (index into `profiles`).
    pub profile: u8,
    /// The profiles' names, as the cast stage's table has them.
    pub profiles: Vec<String>,
    /// Rays a pixel along each axis (1..=3 from the X key).
    pub supersample: u32,
    /// The statistics overlay (Tab).
    pub overlay: bool,
    /// The help overlay (F1).
    pub help: bool,
    /// The distance stage's live switches, once the session runs (and the GPU module with it).
    pub switch: Option<(Arc<hc_session::DistanceSwitch>, bool)>,
    /// When the first frame was shown.
    pub first_shown: Option<Instant>,
    /// Screenshots written.
    pub written: Vec<PathBuf>,
}

impl State {
    /// The state of a viewer starting at `view` (its camera in `controller`), with the size
    /// rule's level and the pack's levels, the effects the pack allows, the fog distance and
    /// the cast stage's profile names: the level automatic, the overlay on.
    pub fn new(
        controller: Controller,
        view: &View,
        levels: (usize, usize),
        available: Vec<Effect>,
        fog_distance: f32,
        profiles: Vec<String>,
    ) -> State {
        let ss = u32::from(view.supersample.max(1));
        State {
            controller,
            window: (view.camera.width / ss, view.camera.height / ss),
            minimised: false,
            quit: false,
            paused: false,
            method: view.method,
            level: LevelChoice::Auto,
            levels,
            effects: view.effects,
            available,
            fog_distance,
            screenshots: Vec::new(),
            orbit: false,
            cursor: None,
            looking: false,
            follow: false,
            stats: LiveStats::default(),
            pending: None,
            first_shown: None,
            written: Vec::new(),
            profile: view.profile,
            profiles,
            supersample: ss,
            overlay: true,
            help: false,
            switch: None,
        }
    }

    /// A key went down (`pressed`) or up. Movement keys act while held; switches act on the
    /// press. Returns a line to tell the user, if any.
    pub fn key(&mut self, key: Key, pressed: bool) -> Option<String> {
        let movement = match key {
            Key::W => Some(Move::Forward),
            Key::S => Some(Move::Back),
            Key::A => Some(Move::Left),
            Key::D => Some(Move::Right),
            Key::E | Key::Space => Some(Move::Up),
            Key::Q | Key::Ctrl => Some(Move::Down),
            _ => None,
        };
        if let Some(m) = movement {
            self.controller.key(m, pressed);
            return None;
        }
        if key == Key::Shift {
            self.controller.set_fast(pressed);
            return None;
        }
        if !pressed {
            return None;
        }
        if matches!(
            key,
            Key::Digit(_) | Key::Plus | Key::Minus | Key::L | Key::P | Key::X
        ) || matches!(key, Key::F(n) if (2..=8).contains(&n))
        {
            // Timed to the first shown frame that carries a change (the latency the paper's
            // pipeline adds: two cycles).
            self.pending = Some((self.stats.frames, Instant::now()));
        }
        // The keys that are live commands go through the one `LiveCommand::apply`.
        let live = match key {
            Key::Digit(n) => Some(LiveCommand::Method(
                Method::ALL[usize::from(n.clamp(1, 7) - 1)],
            )),
            Key::Plus => Some(LiveCommand::Level(LevelCommand::Finer)),
            Key::Minus => Some(LiveCommand::Level(LevelCommand::Coarser)),
            Key::L => Some(LiveCommand::Level(LevelCommand::Auto)),
            Key::F(n) => EFFECT_KEYS
                .iter()
                .find(|(k, _)| *k == n)
                .map(|&(_, e)| LiveCommand::Effect(e, Switch::Toggle)),
            Key::P if !self.profiles.is_empty() => {
                let next = (usize::from(self.profile) + 1) % self.profiles.len();
                Some(LiveCommand::Profile(self.profiles[next].clone()))
            }
            _ => None,
        };
        if let Some(c) = live {
            return Some(c.apply(self).unwrap_or_else(|e| e.to_string()));
        }
        match key {
            Key::F(1) => {
                self.help = !self.help;
                None
            }
            Key::F(12) => {
                self.screenshots.push(None);
                None
            }
            Key::X => {
                self.supersample = self.supersample % 3 + 1;
                Some(format!(
                    "supersampling {0}x{0} rays a pixel",
                    self.supersample
                ))
            }
            Key::G | Key::C => {
                use std::sync::atomic::Ordering::Relaxed;
                let Some((sw, true)) = &self.switch else {
                    return Some("no GPU module in this session: the cpu source only".into());
                };
                if key == Key::G {
                    let single = !sw.single_pass.load(Relaxed);
                    sw.single_pass.store(single, Relaxed);
                    Some(format!(
                        "GPU module {}",
                        if single { "single-pass" } else { "two-pass" }
                    ))
                } else {
                    let cpu = !sw.cpu.load(Relaxed);
                    sw.cpu.store(cpu, Relaxed);
                    Some(format!(
                        "distance source {}",
                        if cpu { "cpu" } else { "as chosen" }
                    ))
                }
            }
            Key::Tab => {
                self.overlay = !self.overlay;
                None
            }
            Key::Home => {
                self.controller.reset();
                Some("camera reset to the scene's".into())
            }
            Key::O => {
                if matches!(
                    self.controller.mode(),
                    crate::controller::Mode::Orbit { .. }
                ) {
                    self.controller.fly();
                    Some("fly mode".into())
                } else {
                    self.orbit = true;
                    None
                }
            }
            Key::T => {
                self.follow = !self.follow;
                Some(format!(
                    "terrain following {}",
                    if self.follow { "on" } else { "off" }
                ))
            }
            Key::Escape => {
                self.quit = true;
                None
            }
            _ => None,
        }
    }
}

/// The viewer's live state takes the live commands of its keys and its socket.
impl LiveTarget for State {
    fn set_method(&mut self, m: Method) {
        self.method = m;
    }
    fn levels(&self) -> (Option<usize>, usize, usize) {
        let asked = match self.level {
            LevelChoice::Auto => None,
            LevelChoice::Fixed(l) => Some(l),
        };
        (asked, self.levels.0, self.levels.1)
    }
    fn set_level(&mut self, level: Option<usize>) {
        self.level = level.map_or(LevelChoice::Auto, LevelChoice::Fixed);
    }
    fn profiles(&self) -> &[String] {
        &self.profiles
    }
    fn set_profile(&mut self, k: u8) {
        self.profile = k;
    }
    fn effects(&self) -> Effects {
        self.effects
    }
    fn set_effects(&mut self, e: Effects) {
        debug_assert!(e.check().is_ok());
        self.effects = e;
    }
    fn available(&self) -> &[Effect] {
        &self.available
    }
    fn fog_distance(&self) -> f32 {
        self.fog_distance
    }
    fn set_paused(&mut self, paused: bool) -> Result<(), LiveCommandError> {
        self.paused = paused;
        Ok(())
    }
    fn screenshot(&mut self, path: Option<PathBuf>) -> Result<(), LiveCommandError> {
        self.screenshots.push(path);
        Ok(())
    }
}

/// The state behind a lock, and a condition the frame source waits on while minimised.
pub struct Shared {
    state: Mutex<State>,
    wake: Condvar,
}

impl Shared {
    /// Shares `state`.
    pub fn new(state: State) -> Arc<Shared> {
        Arc::new(Shared {
            state: Mutex::new(state),
            wake: Condvar::new(),
        })
    }

    /// The state, locked (a panic elsewhere does not stop the viewer from closing).
    pub fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Wakes a frame source waiting while minimised (restored, or closing).
    pub fn notify(&self) {
        self.wake.notify_all();
    }
}

/// Frames from the live state: each frame's view is the camera and switches as they are when
/// the frame enters the pipeline; the camera moves by the time since the previous frame.
pub struct LiveSource<'a> {
    shared: Arc<Shared>,
    ground: &'a HeightField,
    base: View,
    last: Option<Instant>,
}

impl<'a> LiveSource<'a> {
    /// The source over `ground` with `base`'s surface.
    pub fn new(shared: Arc<Shared>, ground: &'a HeightField, base: View) -> Self {
        LiveSource {
            shared,
            ground,
            base,
            last: None,
        }
    }
}

impl FrameSource for LiveSource<'_> {
    fn next_view(&mut self, _frame: u64) -> Result<Option<View>, StageError> {
        let mut st = self.shared.lock();
        while !st.quit && (st.minimised || st.paused) {
            st = self
                .shared
                .wake
                .wait(st)
                .unwrap_or_else(PoisonError::into_inner);
            self.last = None; // no jump after a long minimise
        }
        if st.quit {
            return Ok(None);
        }
        let now = Instant::now();
        let dt = self.last.map_or(0.0, |l| (now - l).as_secs_f64());
        self.last = Some(now);
        if st.follow != st.controller.following() {
            let on = st.follow;
            st.controller.follow_terrain(on, self.ground);
        }
        st.controller.update(dt, self.ground);
        let (w, h) = st.window;
        let ss = st.supersample.clamp(1, 4);
        let level = match st.level {
            LevelChoice::Auto => st.levels.0,
            LevelChoice::Fixed(l) => l,
        };
        Ok(Some(View {
            camera: st.controller.camera(w.max(1) * ss, h.max(1) * ss),
            method: st.method,
            bound: self.base.bound,
            level,
            effects: st.effects,
            surface: self.base.surface,
            profile: st.profile,
            supersample: ss as u8,
            auto: st.level == LevelChoice::Auto && st.method.needs_distance(),
            source: None,
        }))
    }
}

/// A frame for the window's thread to blit (the CPU fallback): 0RGB pixels, row 0 at the top.
#[derive(Default)]
pub struct BlitFrame {
    /// Width and height.
    pub size: (u32, u32),
    /// Pixels, `0x00RRGGBB`.
    pub pixels: Vec<u32>,
    /// Not yet blitted.
    pub fresh: bool,
}

/// Where the sink's frames go.
pub enum Screen {
    /// A Vulkan swapchain on the distance stage's device.
    Vulkan(Presenter),
    /// A frame the window's thread copies into the window with a CPU blit (softbuffer), for
    /// machines where Vulkan cannot present.
    Blit(Arc<Mutex<BlitFrame>>),
}

impl Screen {
    /// How frames reach the window, for messages.
    pub fn name(&self) -> &'static str {
        match self {
            Screen::Vulkan(p) => p.mode().name(),
            Screen::Blit(_) => "cpu blit",
        }
    }
}

/// Shows frames in the window: the colour buffer (box-filtered when supersampled) into the
/// presenter's staging buffer in the swapchain's byte order and presented, or handed to the
/// window's thread for a CPU blit; screenshots and
/// the orbit pivot from the same buffers.
pub struct WindowSink {
    screen: Screen,
    shared: Arc<Shared>,
    screenshot_dir: PathBuf,
    full: Vec<u8>,
    small: Vec<u8>,
    painter: Option<crate::overlay::TextPainter>,
    /// Called after each frame shown (wakes the window's thread to update the title).
    shown: Box<dyn Fn() + Send>,
}

impl WindowSink {
    /// The sink presenting through `presenter`; screenshots named by time go to
    /// `screenshot_dir`.
    pub fn new(
        screen: Screen,
        shared: Arc<Shared>,
        screenshot_dir: PathBuf,
        shown: Box<dyn Fn() + Send>,
    ) -> Self {
        let painter = crate::overlay::TextPainter::new()
            .map_err(|e| eprintln!("heightcast: notice: {e}; no overlays"))
            .ok();
        WindowSink {
            screen,
            shared,
            screenshot_dir,
            full: Vec::new(),
            small: Vec::new(),
            painter,
            shown,
        }
    }
}

impl Sink for WindowSink {
    fn show(&mut self, ws: &Workspace) -> Result<(), StageError> {
        let ss = u32::from(ws.view.supersample.max(1));
        let (fw, fh) = (ws.color.width, ws.color.height);
        self.full.resize(4 * fw as usize * fh as usize, 0);
        ws.color.write_rgba(&mut self.full);
        let (w, h) = (fw / ss, fh / ss);
        if ss > 1 {
            hc_pipeline::downsample_into(&self.full, fw, ss, &mut self.small);
            std::mem::swap(&mut self.full, &mut self.small);
        }
        let (shots, orbit, cursor, window, text) = {
            let mut st = self.shared.lock();
            let text = overlay_lines(&st, self.screen.name());
            (
                std::mem::take(&mut st.screenshots),
                std::mem::take(&mut st.orbit),
                st.cursor,
                st.window,
                text,
            )
        };
        let rgba = &mut self.full[..4 * w as usize * h as usize];
        let mut written = Vec::new();
        for shot in shots {
            let path = shot.unwrap_or_else(|| self.screenshot_dir.join(screenshot_name()));
            match write_screenshot(&path, w, h, rgba, &ws.view, ws.frame) {
                Ok(()) => {
                    println!("heightcast: screenshot {}", path.display());
                    written.push(path);
                }
                // Not fatal: say so in one line and keep showing frames.
                Err(e) => eprintln!(
                    "heightcast: error: {}: cannot write screenshot: {e}",
                    path.display()
                ),
            }
        }
        if orbit {
            let pivot = pivot_under(ws, cursor, ss, window);
            let mut st = self.shared.lock();
            match pivot {
                Some(p) => st.controller.orbit(p),
                None => eprintln!("heightcast: notice: nothing under the cursor to orbit"),
            }
        }
        // The overlays go on the shown picture only, after the screenshots.
        if let (Some(p), false) = (&self.painter, text.is_empty()) {
            p.draw(rgba, w, h, &text, if h >= 400 { 15.0 } else { 11.0 });
        }
        let rgba: &[u8] = rgba;
        let shown =
            match &mut self.screen {
                Screen::Vulkan(presenter) => {
                    presenter.resize(window);
                    let order = presenter.byte_order();
                    presenter.present(w, h, |dst| match order {
                        ByteOrder::Rgba => dst.copy_from_slice(rgba),
                        ByteOrder::Bgra => {
                            for (d, s) in dst.chunks_exact_mut(4).zip(rgba.chunks_exact(4)) {
                                d.copy_from_slice(&[s[2], s[1], s[0], s[3]]);
                            }
                        }
                    })?
                }
                Screen::Blit(frame) => {
                    let mut f = frame.lock().unwrap_or_else(PoisonError::into_inner);
                    f.size = (w, h);
                    f.pixels.clear();
                    f.pixels.extend(rgba.chunks_exact(4).map(|p| {
                        (u32::from(p[0]) << 16) | (u32::from(p[1]) << 8) | u32::from(p[2])
                    }));
                    f.fresh = true;
                    Presented::Shown
                }
            };
        let mut st = self.shared.lock();
        st.written.extend(written);
        if shown == Presented::Shown && st.first_shown.is_none() {
            st.first_shown = Some(Instant::now());
        }
        drop(st);
        (self.shown)();
        Ok(())
    }
}

/// The overlays' lines: the statistics (Tab) and the help (F1), as they are on.
fn overlay_lines(st: &State, present: &str) -> Vec<String> {
    let mut v = Vec::new();
    if st.overlay {
        let s = &st.stats;
        let triangles = st.switch.as_ref().map_or(0, |(sw, _)| {
            sw.triangles.load(std::sync::atomic::Ordering::Relaxed)
        });
        let profile = st
            .profiles
            .get(usize::from(s.profile))
            .map_or("?", String::as_str);
        v.push(format!(
            "{:.1} fps · {}-bound · present {present}",
            s.fps, s.bound
        ));
        v.push(format!(
            "distance {:.1} ms ({}) · cast {:.1} ms · display {:.1} ms",
            s.distance_ms, s.source, s.cast_ms, s.display_ms
        ));
        v.push(format!(
            "{} · level {} · {} triangles · {:.1} cells/ray",
            s.method, s.level, triangles, s.cells_per_ray
        ));
        v.push(format!(
            "profile {profile} · {0}x{0} rays a pixel · Tab hides, F1 keys",
            s.supersample
        ));
    }
    if st.help {
        v.extend(crate::help().lines().map(str::to_string));
    }
    v
}

/// The world point under the cursor in the frame just cast (the screen centre when the cursor
/// is outside), or `None` where the ray hit nothing.
fn pivot_under(
    ws: &Workspace,
    cursor: Option<(f64, f64)>,
    ss: u32,
    window: (u32, u32),
) -> Option<DVec3> {
    let cam: &Camera = &ws.view.camera;
    let (cx, cy) = cursor
        .filter(|&(x, y)| {
            x >= 0.0 && y >= 0.0 && x < f64::from(window.0) && y < f64::from(window.1)
        })
        .unwrap_or((f64::from(window.0) / 2.0, f64::from(window.1) / 2.0));
    let (px, py) = (
        ((cx * f64::from(ss)) as u32).min(cam.width - 1),
        ((cy * f64::from(ss)) as u32).min(cam.height - 1),
    );
    let t = ws.color.t_hit_at(px, py)?;
    (t > 0.0)
        .then(|| cam.eye + cam.dir_f64(f64::from(px) + 0.5, f64::from(py) + 0.5) * f64::from(t))
}

/// `heightcast-<unix ms>.png`.
fn screenshot_name() -> String {
    let ms = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis());
    format!("heightcast-{ms}.png")
}

/// The PNG, and beside it (`.toml`) the camera and switches it was cast with, in the terms of
/// `render`'s options (`--pos`, `--yaw`, `--pitch`, `--fov`, `--size`, `--method`, `--level`).
fn write_screenshot(
    path: &Path,
    w: u32,
    h: u32,
    rgba: &[u8],
    view: &View,
    frame: u64,
) -> std::io::Result<()> {
    hc_pipeline::write_png(path, w, h, rgba)?;
    let c = &view.camera;
    let effects: Vec<String> = view
        .effects
        .list()
        .map(|e| format!("\"{}\"", e.name()))
        .collect();
    let text = format!(
        "# The camera of {}: heightcast render PACK --pos X,Y,Z --yaw YAW --pitch PITCH --fov FOV --size WxH --method M --level L --effects ...\neye = [{:?}, {:?}, {:?}]\nyaw = {:?}\npitch = {:?}\nfov = {:?}\nsize = [{w}, {h}]\nmethod = \"{}\"\nlevel = {}\neffects = [{}]\nframe = {frame}\n",
        path.file_name()
            .map(|n| n.to_string_lossy())
            .unwrap_or_default(),
        c.eye.x,
        c.eye.y,
        c.eye.z,
        c.yaw.to_degrees(),
        c.pitch.to_degrees(),
        c.fov_y.to_degrees(),
        view.method.name(),
        view.level,
        effects.join(", "),
    );
    hc_field::write_atomically(&path.with_extension("toml"), |f| {
        std::io::Write::write_all(f, text.as_bytes())
    })
}

/// Keeps the statistics the title and overlay show.
pub struct StatsObserver {
    shared: Arc<Shared>,
}

impl StatsObserver {
    /// An observer writing into `shared`.
    pub fn new(shared: Arc<Shared>) -> Self {
        StatsObserver { shared }
    }
}

impl Observer for StatsObserver {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        let t = st.timings;
        let sum = st.totals();
        let (rays, cells) = (sum.rays, sum.work.cells);
        let mut s = self.shared.lock();
        let l = &mut s.stats;
        let inst = if st.interval_ns > 0 {
            1e9 / st.interval_ns as f64
        } else {
            0.0
        };
        l.fps = if l.frames == 0 {
            inst
        } else {
            0.8 * l.fps + 0.2 * inst
        };
        l.frames += 1;
        l.distance_ms = t.distance.ms();
        l.cast_ms = t.cast.ms();
        l.display_ms = t.display.ms();
        l.bound = st.bound().name();
        l.cells_per_ray = if rays > 0 {
            cells as f64 / rays as f64
        } else {
            0.0
        };
        l.source = st.distance_source;
        l.method = st.view.method.name();
        l.level = st.view.level;
        l.profile = st.view.profile;
        l.supersample = st.view.supersample;
        let switched = [
            hc_pipeline::Changes::METHOD,
            hc_pipeline::Changes::LEVEL,
            hc_pipeline::Changes::EFFECTS,
            hc_pipeline::Changes::PROFILE,
        ]
        .into_iter()
        .any(|c| st.changes.contains(c));
        if switched && let Some((at, t0)) = s.pending.take() {
            let frames = s.stats.frames - at;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            s.stats.latency = Some((frames, ms));
            println!(
                "heightcast: the switch reached the screen {frames} frames ({ms:.0} ms) after the key"
            );
        }
        Ok(())
    }
}

/// A small state for tests of the modules that change it.
#[cfg(test)]
pub(crate) fn test_state() -> State {
    tests::state()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    pub(super) fn state() -> State {
        let cam = Camera::look_at(
            DVec3::new(0.0, 50.0, 0.0),
            DVec3::new(0.0, 0.0, 100.0),
            45.0,
            8,
            6,
        )
        .unwrap();
        let view = View {
            camera: cam,
            method: Method::Raster,
            bound: hc_cast::BoundKind::Pyramid,
            level: 3,
            effects: Effects::BASIC,
            surface: hc_cast::SurfaceKind::Bilinear,
            profile: 0,
            supersample: 1,
            auto: false,
            source: None,
        };
        State::new(
            Controller::new(&cam, 1000.0, 1.0),
            &view,
            (3, 6),
            vec![
                Effect::Normals,
                Effect::TracedShadows,
                Effect::Fog,
                Effect::Sky,
            ],
            500.0,
            vec!["exact".into(), "balanced".into(), "fast".into()],
        )
    }

    #[test]
    fn switches_act_on_the_press_and_stay_valid() {
        let mut s = state();
        s.key(Key::Digit(4), true);
        assert_eq!(s.method, Method::Raster);
        s.key(Key::Digit(1), true);
        assert_eq!(s.method, Method::Naive);
        s.key(Key::Digit(2), false);
        assert_eq!(s.method, Method::Naive, "a release switches nothing");
        s.key(Key::Plus, true);
        assert_eq!(s.level, LevelChoice::Fixed(2));
        for _ in 0..10 {
            s.key(Key::Minus, true);
        }
        assert_eq!(s.level, LevelChoice::Fixed(6), "never past the top level");
        s.key(Key::L, true);
        assert_eq!(s.level, LevelChoice::Auto);
        // Shadows bring normals; normals off takes shadows with them.
        s.key(Key::F(2), true);
        assert!(!s.effects.normals);
        s.key(Key::F(5), true);
        assert!(s.effects.traced_shadows && s.effects.normals);
        s.key(Key::F(2), true);
        assert!(!s.effects.normals && !s.effects.traced_shadows);
        // Not in the pack: refused, nothing changes.
        let before = s.effects;
        let said = s.key(Key::F(3), true).unwrap();
        assert!(said.contains("not available"), "{said}");
        assert_eq!(s.effects, before);
        s.key(Key::F(7), true);
        assert_eq!(s.effects.fog, Some(500.0));
        s.key(Key::F(12), true);
        assert_eq!(s.screenshots, vec![None]);
        s.key(Key::P, true);
        s.key(Key::P, true);
        assert_eq!(s.profile, 2);
        s.key(Key::P, true);
        assert_eq!(s.profile, 0, "the profiles cycle");
        s.key(Key::X, true);
        assert_eq!(s.supersample, 2);
        assert!(s.key(Key::G, true).unwrap().contains("cpu source only"));
        let sw = Arc::new(hc_session::DistanceSwitch::default());
        s.switch = Some((sw.clone(), true));
        s.key(Key::C, true);
        assert!(sw.cpu.load(std::sync::atomic::Ordering::Relaxed));
        s.key(Key::Escape, true);
        assert!(s.quit);
    }
}
