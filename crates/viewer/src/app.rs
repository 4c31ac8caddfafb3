//! The window (winit 0.30; the event loop owns the main thread) and the thread that runs the
//! pipeline for it (paper Table 1: the GPU/display thread shows frame N-1 and makes frame
//! N+1's distance buffer while the casters work on N).
//!
//! The main thread turns window events and scripted events into the live state; the
//! GPU/display thread builds the [`Session`] and runs it with a [`LiveSource`] and a
//! [`WindowSink`] until the state says quit.

use std::num::NonZeroU32;
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hc_field::Pack;
use hc_gpu::{Gpu, GpuOptions, Presenter, Surface};
use hc_pipeline::RunSummary;
use hc_session::{GpuAccess, RenderConfig, RunMode, Session, SessionError};
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{DeviceEvent, DeviceId, ElementState, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, EventLoopProxy};
use winit::keyboard::{KeyCode, PhysicalKey};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::window::{Window, WindowId};

use crate::controller::Controller;
use crate::input::Key;
use crate::live::{
    BlitFrame, LevelChoice, LiveSource, LiveStats, Screen, Shared, State, StatsObserver, WindowSink,
};
use crate::record::PathRecorder;
use crate::script::{Event, Script};
use crate::socket::{LineCast, StatsSocket};

/// How the viewer runs, beyond the session's configuration.
#[derive(Clone, Debug, Default)]
pub struct ViewerOptions {
    /// Force FIFO presentation (the display's rate).
    pub vsync: bool,
    /// Let the eye go below the surface.
    pub allow_below: bool,
    /// Timed input to play.
    pub script: Option<Script>,
    /// Where screenshots named by time go.
    pub screenshot_dir: PathBuf,
    /// Write the flown camera as a camera path here when the viewer closes.
    pub record: Option<PathBuf>,
    /// Fly this camera path (frame for frame, as `render --path`), then close.
    pub path: Option<hc_pipeline::CameraPath>,
    /// Stream statistics to, and take commands from, clients of a Unix socket here.
    pub stats_socket: Option<PathBuf>,
    /// Show frames with a CPU blit (and the `cpu` distance source), as where Vulkan cannot
    /// present.
    pub cpu_blit: bool,
}

/// What a viewer run did.
#[derive(Clone, Debug, Default)]
pub struct ViewerReport {
    /// The pipeline's summary.
    pub summary: Option<RunSummary>,
    /// Screenshots written.
    pub screenshots: Vec<PathBuf>,
    /// The last statistics.
    pub stats: LiveStats,
    /// The present mode.
    pub present_mode: Option<&'static str>,
    /// Validation-layer messages (when it was on).
    pub validation: Vec<String>,
}

/// Why the viewer cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// No display to open a window on.
    #[error("cannot open a window (no display? DISPLAY is {display}): {cause}")]
    NoDisplay {
        /// `$DISPLAY`.
        display: String,
        /// winit's reason.
        cause: String,
    },
    /// Vulkan cannot present here.
    #[error("cannot present with Vulkan: {0}")]
    Present(hc_gpu::GpuError),
    /// The session failed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// The window could not be made.
    #[error("cannot create the window: {0}")]
    Window(String),
    /// The GPU/display thread panicked.
    #[error("the GPU/display thread stopped: {0}")]
    Thread(String),
    /// The recorded path could not be written.
    #[error("{}: cannot write the recorded path: {cause}", path.display())]
    Record {
        /// The file.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
}

/// Wakes the main thread from the GPU/display thread.
#[derive(Clone, Copy, Debug)]
enum Wake {
    /// A frame was shown: update the title.
    Shown,
    /// The pipeline ended.
    Finished,
}

/// Runs the viewer on `pack` as `cfg` says, until the window is closed, Escape, or the
/// script's `quit`. Must be called on the main thread.
pub fn run(
    cfg: &RenderConfig,
    pack: Pack,
    opts: ViewerOptions,
) -> Result<ViewerReport, ViewerError> {
    let no_display = |cause: String| ViewerError::NoDisplay {
        display: std::env::var("DISPLAY").unwrap_or_else(|_| "unset".into()),
        cause,
    };
    let event_loop = EventLoop::<Wake>::with_user_event()
        .build()
        .map_err(|e| no_display(e.to_string()))?;
    let display = event_loop
        .display_handle()
        .map_err(|e| no_display(e.to_string()))?
        .as_raw();
    let mut cfg = cfg.clone();
    let gpu = if opts.cpu_blit {
        None
    } else {
        match Gpu::new(&GpuOptions {
            device: cfg.gpu.device.clone(),
            display: Some(display),
            ..GpuOptions::from_env()
        }) {
            Ok(g) if g.can_present() => Some(Arc::new(g)),
            Ok(g) => {
                eprintln!(
                    "heightcast: notice: Vulkan device '{}' cannot present to this display; showing frames with a CPU blit and a CPU distance source",
                    g.name()
                );
                None
            }
            Err(e) => {
                eprintln!(
                    "heightcast: notice: {e}; showing frames with a CPU blit and a CPU distance source"
                );
                None
            }
        }
    };
    if gpu.is_none() {
        cfg.distance = without_gpu(cfg.distance);
    }
    let cfg = &cfg;
    let field = pack.field();
    let (ex, ez) = field.extent_xz();
    // The first view, as `render` would make it: the session says which camera and level.
    let first = Session::resolve(cfg, &pack)?;
    let (view, auto_level, fog_distance, profiles, available) = (
        first.view,
        first.auto_level,
        first.fog_distance,
        first.profiles,
        first.available,
    );
    let mut controller = Controller::new(&view.camera, ex.max(ez), field.cell());
    controller.allow_below(opts.allow_below);
    let mut state = State::new(
        controller,
        &view,
        (auto_level, first.levels),
        available,
        fog_distance,
        profiles,
    );
    state.window = cfg.size;
    if let Some(l) = cfg.level {
        state.level = LevelChoice::Fixed(l);
    }
    let shared = Shared::new(state);
    // The profiler's attach point: a failure is said in one line and the viewer runs without.
    let socket = opts.stats_socket.as_ref().and_then(|p| {
        StatsSocket::bind(p, shared.clone())
            .map_err(|e| eprintln!("heightcast: error: {e}"))
            .ok()
    });
    let cast = socket.as_ref().map(StatsSocket::writer);
    let mut app = App {
        cast,
        blit: None,
        cfg: cfg.clone(),
        pack: Some(pack),
        gpu: gpu.clone(),
        shared: shared.clone(),
        opts,
        proxy: event_loop.create_proxy(),
        window: None,
        render: None,
        error: None,
        next_event: 0,
        present_mode: None,
    };
    event_loop.set_control_flow(ControlFlow::Wait);
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewerError::Window(e.to_string()))?;
    // The event loop has ended: make sure the pipeline ends too.
    shared.lock().quit = true;
    shared.notify();
    let summary = match app.render.take() {
        Some(h) => match h.join() {
            Ok(Ok((s, mode))) => {
                app.present_mode = Some(mode);
                Some(s)
            }
            Ok(Err(e)) => return Err(e),
            Err(p) => {
                return Err(ViewerError::Thread(
                    p.downcast_ref::<String>()
                        .cloned()
                        .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_string()))
                        .unwrap_or_else(|| "panic".into()),
                ));
            }
        },
        None => None,
    };
    drop(socket);
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    let st = shared.lock();
    Ok(ViewerReport {
        summary,
        screenshots: st.written.clone(),
        stats: st.stats.clone(),
        present_mode: app.present_mode,
        validation: gpu.map(|g| g.validation_messages()).unwrap_or_default(),
    })
}

type RenderResult = Result<(RunSummary, &'static str), ViewerError>;

/// The CPU fallback's window side: softbuffer's context and surface, and the frame to blit.
struct Blit {
    _context: softbuffer::Context<Rc<Window>>,
    surface: softbuffer::Surface<Rc<Window>, Rc<Window>>,
    frame: Arc<Mutex<BlitFrame>>,
}

struct App {
    /// The socket's line writer, handed to the GPU/display thread.
    cast: Option<LineCast>,
    /// The CPU fallback, when frames are blitted.
    blit: Option<Blit>,
    cfg: RenderConfig,
    pack: Option<Pack>,
    gpu: Option<Arc<Gpu>>,
    shared: Arc<Shared>,
    opts: ViewerOptions,
    proxy: EventLoopProxy<Wake>,
    window: Option<Rc<Window>>,
    render: Option<JoinHandle<RenderResult>>,
    error: Option<ViewerError>,
    /// The next script event to play.
    next_event: usize,
    present_mode: Option<&'static str>,
}

impl App {
    fn start(&mut self, el: &ActiveEventLoop) -> Result<(), ViewerError> {
        let (w, h) = self.cfg.size;
        let attrs = Window::default_attributes()
            .with_title("heightcast")
            .with_inner_size(PhysicalSize::new(w, h));
        let window = el
            .create_window(attrs)
            .map_err(|e| ViewerError::Window(e.to_string()))?;
        let window = Rc::new(window);
        let vulkan = match &self.gpu {
            Some(gpu) => {
                let display = window
                    .display_handle()
                    .map_err(|e| ViewerError::Window(e.to_string()))?
                    .as_raw();
                let handle = window
                    .window_handle()
                    .map_err(|e| ViewerError::Window(e.to_string()))?
                    .as_raw();
                // SAFETY: the handles are the live window's, which outlives the surface: the
                // window is dropped only after the GPU/display thread (which owns the surface)
                // has ended.
                match unsafe { Surface::new(gpu, display, handle) } {
                    Ok(s) => Some(s),
                    Err(e) => {
                        eprintln!(
                            "heightcast: notice: {e}; showing frames with a CPU blit and a CPU distance source"
                        );
                        self.cfg.distance = without_gpu(self.cfg.distance);
                        None
                    }
                }
            }
            None => None,
        };
        let screen = match vulkan {
            Some(s) => ScreenPlan::Vulkan(s),
            None => {
                let context = softbuffer::Context::new(window.clone())
                    .map_err(|e| ViewerError::Window(format!("CPU blit: {e}")))?;
                let surface = softbuffer::Surface::new(&context, window.clone())
                    .map_err(|e| ViewerError::Window(format!("CPU blit: {e}")))?;
                let frame = Arc::new(Mutex::new(BlitFrame::default()));
                self.blit = Some(Blit {
                    _context: context,
                    surface,
                    frame: frame.clone(),
                });
                ScreenPlan::Blit(frame)
            }
        };
        let size = window.inner_size();
        self.shared.lock().window = (size.width, size.height);
        let Some(pack) = self.pack.take() else {
            return Err(ViewerError::Window("started twice".into()));
        };
        let (cfg, gpu, shared, proxy) = (
            self.cfg.clone(),
            self.gpu.clone(),
            self.shared.clone(),
            self.proxy.clone(),
        );
        let plan = Plan {
            vsync: self.opts.vsync,
            screenshot_dir: self.opts.screenshot_dir.clone(),
            window: (size.width, size.height),
            screen,
            record: self.opts.record.clone(),
            path: self.opts.path.clone(),
            cast: self.cast.take(),
        };
        let thread = std::thread::Builder::new()
            .name("gpu-display".into())
            .spawn(move || {
                let r = render_thread(&cfg, &pack, gpu, shared.clone(), proxy.clone(), plan);
                // Whatever happened, the window's thread must hear that the pipeline ended.
                shared.lock().quit = true;
                let _ = proxy.send_event(Wake::Finished);
                r
            })
            .map_err(|e| ViewerError::Thread(e.to_string()))?;
        self.render = Some(thread);
        self.window = Some(window);
        Ok(())
    }

    fn key(&mut self, key: Key, pressed: bool) {
        if pressed && key == Key::F(1) {
            println!("{}", crate::help());
        }
        let said = self.shared.lock().key(key, pressed);
        if let Some(s) = said {
            println!("heightcast: {s}");
        }
        self.shared.notify();
    }

    /// Plays the script's events that are due (times from the first frame shown).
    fn play_script(&mut self, el: &ActiveEventLoop) {
        let Some(script) = self.opts.script.take() else {
            return;
        };
        let first = self.shared.lock().first_shown;
        if let Some(t0) = first {
            let t = t0.elapsed().as_secs_f64();
            let mut next = self.next_event;
            let due: Vec<Event> = script
                .due(t, &mut next)
                .iter()
                .map(|(_, e)| e.clone())
                .collect();
            self.next_event = next;
            for e in due {
                self.apply(e);
            }
            match script.events.get(self.next_event) {
                Some((at, _)) => {
                    let wait = Duration::from_secs_f64((at - t).max(0.0));
                    el.set_control_flow(ControlFlow::WaitUntil(Instant::now() + wait));
                }
                None => el.set_control_flow(ControlFlow::Wait),
            }
        } else {
            // Not started yet: look again soon.
            el.set_control_flow(ControlFlow::WaitUntil(
                Instant::now() + Duration::from_millis(20),
            ));
        }
        self.opts.script = Some(script);
    }

    fn apply(&mut self, e: Event) {
        match e {
            Event::Key(k, down) => self.key(k, down),
            Event::Press(k) => {
                self.key(k, true);
                self.key(k, false);
            }
            Event::Look(dx, dy) => self.shared.lock().controller.look(dx, dy),
            Event::Scroll(n) => self.shared.lock().controller.scroll(n),
            Event::Resize(w, h) => {
                if let Some(win) = &self.window {
                    let _ = win.request_inner_size(PhysicalSize::new(w, h));
                }
            }
            Event::Screenshot(p) => self.shared.lock().screenshots.push(p),
            Event::Quit => {
                self.shared.lock().quit = true;
                self.shared.notify();
            }
        }
    }
}

/// What the GPU/display thread is to do, besides the session.
/// How the GPU/display thread reaches the window.
enum ScreenPlan {
    /// Through a swapchain on this surface.
    Vulkan(Surface),
    /// Through a frame the window's thread blits.
    Blit(Arc<Mutex<BlitFrame>>),
}

struct Plan {
    vsync: bool,
    screen: ScreenPlan,
    screenshot_dir: PathBuf,
    window: (u32, u32),
    record: Option<PathBuf>,
    path: Option<hc_pipeline::CameraPath>,
    cast: Option<LineCast>,
}

fn render_thread(
    cfg: &RenderConfig,
    pack: &Pack,
    gpu: Option<Arc<Gpu>>,
    shared: Arc<Shared>,
    proxy: EventLoopProxy<Wake>,
    plan: Plan,
) -> RenderResult {
    let (vsync, window) = (plan.vsync, plan.window);
    let mut session = Session::new(cfg, pack, GpuAccess::Shared(gpu))?;
    shared.lock().switch = Some((session.distance_switch(), session.has_gpu()));
    let screen = match plan.screen {
        ScreenPlan::Vulkan(surface) => {
            Screen::Vulkan(Presenter::new(surface, window, vsync).map_err(ViewerError::Present)?)
        }
        ScreenPlan::Blit(frame) => Screen::Blit(frame),
    };
    let mode = screen.name();
    println!(
        "heightcast: presenting {} ({})",
        mode,
        if vsync {
            "--vsync"
        } else {
            "never throttled below the pipeline's rate"
        }
    );
    let mut source: Box<dyn hc_pipeline::FrameSource> = match &plan.path {
        Some(p) => Box::new(session.path_source(p, None)?),
        None => Box::new(LiveSource::new(
            shared.clone(),
            pack.field(),
            session.view(),
        )),
    };
    // Said once the input has been read: a bad path is its one error line.
    for n in session.notices() {
        eprintln!("heightcast: notice: {n}");
    }
    let wake = proxy.clone();
    let mut sink = WindowSink::new(
        screen,
        shared.clone(),
        plan.screenshot_dir,
        Box::new(move || {
            let _ = wake.send_event(Wake::Shown);
        }),
    );
    let mut stats = StatsObserver::new(shared);
    let mut recorder = PathRecorder::default();
    let mut stream = plan.cast.map(hc_pipeline::JsonLines::new);
    let summary = {
        let mut observers: Vec<&mut dyn hc_pipeline::Observer> = vec![&mut stats];
        if plan.record.is_some() {
            observers.push(&mut recorder);
        }
        if let Some(s) = stream.as_mut() {
            observers.push(s);
        }
        session.run(
            source.as_mut(),
            &mut sink,
            &mut observers,
            RunMode::Pipelined { workspaces: 3 },
        )?
    };
    if let Some(path) = &plan.record {
        recorder.write(path).map_err(|cause| ViewerError::Record {
            path: path.clone(),
            cause,
        })?;
        println!(
            "heightcast: recorded {} frames into {}",
            recorder.frames(),
            path.display()
        );
    }
    Ok((summary, mode))
}

/// The distance source where the viewer has no GPU module: the one asked for if it runs on
/// the CPU, else `auto` (which, without a device, is the `tiles` source).
fn without_gpu(asked: hc_session::DistanceChoice) -> hc_session::DistanceChoice {
    use hc_session::DistanceChoice::{Auto, Cpu, Tiles, Vulkan};
    match asked {
        Cpu => Cpu,
        Tiles => Tiles,
        Auto | Vulkan => Auto,
    }
}

fn key_of(code: KeyCode) -> Option<Key> {
    Some(match code {
        KeyCode::KeyW => Key::W,
        KeyCode::KeyA => Key::A,
        KeyCode::KeyS => Key::S,
        KeyCode::KeyD => Key::D,
        KeyCode::KeyQ => Key::Q,
        KeyCode::KeyE => Key::E,
        KeyCode::Space => Key::Space,
        KeyCode::ControlLeft | KeyCode::ControlRight => Key::Ctrl,
        KeyCode::ShiftLeft | KeyCode::ShiftRight => Key::Shift,
        KeyCode::Digit1 => Key::Digit(1),
        KeyCode::Digit2 => Key::Digit(2),
        KeyCode::Digit3 => Key::Digit(3),
        KeyCode::Digit4 => Key::Digit(4),
        KeyCode::Digit5 => Key::Digit(5),
        KeyCode::Digit6 => Key::Digit(6),
        KeyCode::Digit7 => Key::Digit(7),
        KeyCode::Equal | KeyCode::NumpadAdd => Key::Plus,
        KeyCode::Minus | KeyCode::NumpadSubtract => Key::Minus,
        KeyCode::KeyL => Key::L,
        KeyCode::KeyP => Key::P,
        KeyCode::KeyO => Key::O,
        KeyCode::KeyT => Key::T,
        KeyCode::KeyX => Key::X,
        KeyCode::KeyG => Key::G,
        KeyCode::KeyC => Key::C,
        KeyCode::Tab => Key::Tab,
        KeyCode::Home => Key::Home,
        KeyCode::Escape => Key::Escape,
        KeyCode::F1 => Key::F(1),
        KeyCode::F2 => Key::F(2),
        KeyCode::F3 => Key::F(3),
        KeyCode::F4 => Key::F(4),
        KeyCode::F5 => Key::F(5),
        KeyCode::F6 => Key::F(6),
        KeyCode::F7 => Key::F(7),
        KeyCode::F8 => Key::F(8),
        KeyCode::F12 => Key::F(12),
        _ => return None,
    })
}

impl ApplicationHandler<Wake> for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.window.is_none()
            && self.render.is_none()
            && let Err(e) = self.start(el)
        {
            self.error = Some(e);
            el.exit();
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => {
                self.shared.lock().quit = true;
                self.shared.notify();
            }
            WindowEvent::Resized(size) => {
                let mut st = self.shared.lock();
                st.minimised = size.width == 0 || size.height == 0;
                if !st.minimised {
                    st.window = (size.width, size.height);
                }
                drop(st);
                self.shared.notify();
            }
            WindowEvent::Occluded(hidden) => {
                // Iconified on X11: no work while nothing can be seen.
                self.shared.lock().minimised = hidden;
                self.shared.notify();
            }
            WindowEvent::Focused(false) => self.shared.lock().controller.release_all(),
            WindowEvent::KeyboardInput { event, .. } => {
                if let PhysicalKey::Code(code) = event.physical_key
                    && let Some(k) = key_of(code)
                    && !(event.repeat && event.state == ElementState::Pressed && !is_movement(k))
                {
                    self.key(k, event.state == ElementState::Pressed);
                }
            }
            WindowEvent::MouseInput { state, .. } => {
                self.shared.lock().looking = state == ElementState::Pressed;
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.shared.lock().cursor = Some((position.x, position.y));
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let n = match delta {
                    MouseScrollDelta::LineDelta(_, y) => f64::from(y),
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                self.shared.lock().controller.scroll(n);
            }
            _ => {}
        }
        self.play_script(el);
    }

    fn device_event(&mut self, _el: &ActiveEventLoop, _id: DeviceId, event: DeviceEvent) {
        if let DeviceEvent::MouseMotion { delta } = event {
            let mut st = self.shared.lock();
            if st.looking {
                st.controller.look(delta.0, delta.1);
            }
        }
    }

    fn user_event(&mut self, el: &ActiveEventLoop, event: Wake) {
        match event {
            Wake::Shown => {
                if let Some(b) = &mut self.blit
                    && let Err(e) = blit(b)
                {
                    eprintln!("heightcast: error: CPU blit: {e}");
                }
                let title = self.shared.lock().stats.title();
                if let Some(w) = &self.window {
                    w.set_title(&title);
                }
                self.play_script(el);
            }
            Wake::Finished => el.exit(),
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        self.play_script(el);
    }
}

/// Copies the newest frame into the window (the CPU fallback).
fn blit(b: &mut Blit) -> Result<(), softbuffer::SoftBufferError> {
    let mut f = b
        .frame
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if !f.fresh {
        return Ok(());
    }
    f.fresh = false;
    let (Some(w), Some(h)) = (NonZeroU32::new(f.size.0), NonZeroU32::new(f.size.1)) else {
        return Ok(());
    };
    b.surface.resize(w, h)?;
    let mut buf = b.surface.buffer_mut()?;
    let n = buf.len().min(f.pixels.len());
    buf[..n].copy_from_slice(&f.pixels[..n]);
    buf.present()
}

fn is_movement(k: Key) -> bool {
    matches!(
        k,
        Key::W | Key::A | Key::S | Key::D | Key::Q | Key::E | Key::Space | Key::Ctrl | Key::Shift
    )
}
