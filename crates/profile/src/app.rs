//! The terminal application, in ratatui's shape: an [`App`] that owns the state and its mode,
//! with `run` (draw, then handle events, until quit), `render` and `handle_events`. The caller
//! only sets up and restores the terminal.

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::Duration;

use ratatui::crossterm::event::{
    self, Event as TermEvent, KeyCode, KeyEvent, KeyEventKind, KeyModifiers,
};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::Paragraph;
use ratatui::{DefaultTerminal, Frame};

use hc_cast::{Effect, Method};

use crate::capture::{self, Capture};
use crate::feed::{Command, Control, Event};
use crate::model::Model;
use crate::panes::{
    BalancePane, ComparePane, HelpPane, PickPane, SweepPane, TilesPane, TimelinePane,
};
use crate::sweep::{Left, Sweep, take_event};
use crate::verdict::Verdict;

/// The smallest terminal the panes fit in.
pub const MIN_SIZE: (u16, u16) = (80, 24);

/// The methods `m` cycles through (`reference` is left out: exhaustive, minutes a frame).
const METHODS: [Method; 6] = [
    Method::Raster,
    Method::Hybrid,
    Method::Quadtree,
    Method::Coherence,
    Method::Naive,
    Method::Oracle,
];

/// What the screen shows.
#[derive(Debug)]
pub enum Mode {
    /// The panes.
    Live,
    /// The keys.
    Help,
    /// Picking a capture to compare with.
    Pick {
        /// The captures.
        files: Vec<PathBuf>,
        /// The highlighted one.
        selected: usize,
    },
    /// Two captures side by side.
    Compare {
        /// The current window when the comparison opened.
        a: Box<Capture>,
        /// The loaded one.
        b: Box<Capture>,
        /// Their names.
        names: (String, String),
    },
}

/// The right-hand pane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Right {
    /// The tiles of the selected frame.
    Tiles,
    /// The sweep's table.
    Sweep,
}

/// How the app is set up.
#[derive(Clone, Debug)]
pub struct AppOptions {
    /// Where `s` saves captures and `c` looks for them.
    pub captures: PathBuf,
    /// Frames each sweep step measures.
    pub sweep_frames: usize,
    /// Thread counts the sweep tries (own pipeline).
    pub thread_counts: Vec<usize>,
    /// Start a sweep as soon as frames arrive (`--sweep`).
    pub sweep_at_start: bool,
}

/// The profiler's state.
pub struct App {
    /// The statistics model.
    pub model: Model,
    /// What the screen shows.
    pub mode: Mode,
    /// The right-hand pane.
    pub right: Right,
    /// A sweep, running or done.
    pub sweep: Option<Sweep>,
    /// The last reply, notice or error, for the status line.
    pub status: String,
    /// Why the source ended, once it has.
    pub ended: Option<String>,
    /// Set by `q`.
    pub quit: bool,
    events: Receiver<Event>,
    control: Box<dyn Control>,
    opts: AppOptions,
}

impl App {
    /// An app reading `events` and sending changes to `control`.
    pub fn new(events: Receiver<Event>, control: Box<dyn Control>, opts: AppOptions) -> App {
        App {
            model: Model::new(),
            mode: Mode::Live,
            right: Right::Tiles,
            sweep: None,
            status: String::new(),
            ended: None,
            quit: false,
            events,
            control,
            opts,
        }
    }

    /// Draws and handles events until quit.
    pub fn run(&mut self, terminal: &mut DefaultTerminal) -> std::io::Result<()> {
        while !self.quit {
            self.drain();
            terminal.draw(|f| self.render(f))?;
            self.handle_events()?;
        }
        Ok(())
    }

    /// Takes everything the source has sent.
    pub fn drain(&mut self) {
        loop {
            match self.events.try_recv() {
                Ok(ev) => self.on_event(ev),
                Err(TryRecvError::Empty) => return,
                Err(TryRecvError::Disconnected) => {
                    if self.ended.is_none() {
                        self.ended = Some("the source stopped".into());
                    }
                    return;
                }
            }
        }
    }

    /// One event of the source.
    pub fn on_event(&mut self, ev: Event) {
        match take_event(ev, &mut self.model, &mut self.sweep, self.control.as_mut()) {
            Left::Frame => {
                if std::mem::take(&mut self.opts.sweep_at_start) {
                    self.toggle_sweep();
                }
            }
            Left::Reply(r) => self.status = r,
            Left::Notice(n) => self.status = n,
            Left::Ended(why) => {
                self.status = why.clone();
                self.ended = Some(why);
            }
        }
    }

    /// Waits up to a tenth of a second for a terminal event and handles it.
    pub fn handle_events(&mut self) -> std::io::Result<()> {
        if event::poll(Duration::from_millis(100))? {
            match event::read()? {
                TermEvent::Key(k) if k.kind == KeyEventKind::Press => self.on_key(k),
                _ => {}
            }
        }
        Ok(())
    }

    fn send(&mut self, cmd: Command) {
        self.status = match self.control.send(&cmd) {
            Ok(Some(reply)) => reply,
            Ok(None) => format!("sent: {}", cmd.socket_line().unwrap_or_default()),
            Err(e) => format!("error: {e}"),
        };
    }

    /// The verdict over the statistics window.
    pub fn verdict(&self) -> Option<Verdict> {
        Verdict::of(&self.model.window(), self.control.top_level())
    }

    /// One key.
    pub fn on_key(&mut self, k: KeyEvent) {
        if k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL) {
            self.quit = true;
            return;
        }
        match &mut self.mode {
            Mode::Help => {
                self.mode = Mode::Live;
                return;
            }
            Mode::Pick { files, selected } => {
                match k.code {
                    KeyCode::Up => *selected = selected.saturating_sub(1),
                    KeyCode::Down => *selected = (*selected + 1).min(files.len().saturating_sub(1)),
                    KeyCode::Enter => {
                        if let Some(p) = files.get(*selected).cloned() {
                            self.open_compare(p);
                        }
                    }
                    KeyCode::Esc | KeyCode::Char('q') => self.mode = Mode::Live,
                    _ => {}
                }
                return;
            }
            Mode::Compare { .. } => {
                if matches!(
                    k.code,
                    KeyCode::Esc | KeyCode::Char('q') | KeyCode::Char('c')
                ) {
                    self.mode = Mode::Live;
                }
                return;
            }
            Mode::Live => {}
        }
        let sel = self.model.selected().cloned();
        match k.code {
            KeyCode::Char('q') | KeyCode::Esc => self.quit = true,
            KeyCode::Char('?') => self.mode = Mode::Help,
            KeyCode::Char(' ') => self.model.toggle_pause(),
            KeyCode::Left | KeyCode::Char('h') => self.model.scrub(-1),
            KeyCode::Right | KeyCode::Char('l') => self.model.scrub(1),
            KeyCode::PageUp => self.model.scrub(-10),
            KeyCode::PageDown => self.model.scrub(10),
            KeyCode::Home => self.model.scrub(isize::MIN / 2),
            KeyCode::End if self.model.paused() => self.model.toggle_pause(),
            KeyCode::Char('!') => self.model.jump_to_spike(),
            KeyCode::Char(c @ ('m' | 'M')) => {
                let now = sel
                    .as_ref()
                    .and_then(|f| f.method.parse::<Method>().ok())
                    .and_then(|m| METHODS.iter().position(|x| *x == m));
                let n = METHODS.len();
                let next = match (now, c) {
                    (Some(i), 'm') => (i + 1) % n,
                    (Some(i), _) => (i + n - 1) % n,
                    (None, _) => 0,
                };
                self.send(Command::Method(METHODS[next]));
            }
            KeyCode::Char('[') => self.send(Command::LevelStep(true)),
            KeyCode::Char(']') => self.send(Command::LevelStep(false)),
            KeyCode::Char('p') => {
                let names = self.control.profiles();
                if names.is_empty() {
                    self.status = "error: this source has no profiles to switch".into();
                } else {
                    // By name: a viewer's table may order its profiles otherwise.
                    let now = sel
                        .as_ref()
                        .and_then(|f| f.profile_name.as_ref())
                        .and_then(|n| names.iter().position(|x| x == n));
                    let name = names[now.map_or(0, |i| (i + 1) % names.len())].clone();
                    self.send(Command::Profile(name));
                }
            }
            KeyCode::Char(c @ '1'..='7') => {
                let e = Effect::ALL[c as usize - '1' as usize];
                self.send(Command::Effect(e));
            }
            KeyCode::Char(c @ ('+' | '-')) => {
                let now = sel.as_ref().map_or(1, |f| f.workers.len().max(1));
                let n = if c == '+' {
                    now + 1
                } else {
                    now.saturating_sub(1).max(1)
                };
                self.send(Command::Threads(n));
            }
            KeyCode::Char('w') => self.toggle_sweep(),
            KeyCode::Char('t') => {
                self.right = match self.right {
                    Right::Tiles => Right::Sweep,
                    Right::Sweep => Right::Tiles,
                }
            }
            KeyCode::Char('r') => {
                self.model.reset();
                self.status = "statistics reset".into();
            }
            KeyCode::Char('s') => self.save(),
            KeyCode::Char('c') => {
                self.mode = Mode::Pick {
                    files: capture::list(&self.opts.captures),
                    selected: 0,
                }
            }
            _ => {}
        }
    }

    fn toggle_sweep(&mut self) {
        if self.sweep.as_ref().is_some_and(|s| !s.done()) {
            self.sweep = None;
            self.status = "sweep cancelled".into();
            return;
        }
        let Some(f) = self.model.selected() else {
            self.status = "error: no frames to sweep from yet".into();
            return;
        };
        let mut s = Sweep::from_frame(
            f,
            self.control.as_ref(),
            &self.opts.thread_counts,
            self.opts.sweep_frames,
        );
        s.next(self.control.as_mut());
        self.status = s.progress();
        self.sweep = Some(s);
        self.right = Right::Sweep;
        if self.model.paused() {
            self.model.toggle_pause();
        }
    }

    fn save(&mut self) {
        let c = Capture::of(
            &self.model,
            &self.control.describe(),
            self.control.top_level(),
            self.sweep.as_ref().map_or(&[][..], |s| &s.rows),
        );
        let path = capture::new_path(&self.opts.captures);
        self.status = match c.save(&path) {
            Ok(()) => format!("saved {} ({} frames)", path.display(), c.frames.len()),
            Err(e) => format!("error: {e}"),
        };
    }

    fn open_compare(&mut self, p: PathBuf) {
        match Capture::load(&p) {
            Ok(b) => {
                let a = Capture::of(
                    &self.model,
                    &self.control.describe(),
                    self.control.top_level(),
                    &[],
                );
                self.mode = Mode::Compare {
                    a: Box::new(a),
                    b: Box::new(b),
                    names: ("the current window".into(), p.display().to_string()),
                };
            }
            Err(e) => {
                self.status = format!("error: {e}");
                self.mode = Mode::Live;
            }
        }
    }

    /// Draws the screen.
    pub fn render(&self, frame: &mut Frame<'_>) {
        let area = frame.area();
        if area.width < MIN_SIZE.0 || area.height < MIN_SIZE.1 {
            let msg = format!(
                "terminal too small: {}x{}; the profiler needs {}x{} (q quits)",
                area.width, area.height, MIN_SIZE.0, MIN_SIZE.1
            );
            frame.render_widget(
                Paragraph::new(msg).wrap(ratatui::widgets::Wrap { trim: true }),
                area,
            );
            return;
        }
        let workers = self.model.selected().map_or(2, |f| f.workers.len());
        let tl = TimelinePane::height(workers).min(area.height / 2 - 1);
        let [head, verdict_row, timeline, bottom, status] = Layout::vertical([
            Constraint::Length(1),
            Constraint::Length(1),
            Constraint::Length(tl),
            Constraint::Min(8),
            Constraint::Length(1),
        ])
        .areas(area);
        frame.render_widget(Paragraph::new(self.header()), head);
        let verdict = self.verdict();
        if let Some(v) = &verdict {
            let c = crate::panes::bound_colour(v.bound);
            frame.render_widget(
                Paragraph::new(Line::styled(
                    v.headline.clone(),
                    Style::new().fg(c).add_modifier(Modifier::BOLD),
                )),
                verdict_row,
            );
        }
        frame.render_widget(TimelinePane::new(&self.model), timeline);
        let [left, right] =
            Layout::horizontal([Constraint::Percentage(55), Constraint::Percentage(45)])
                .areas(bottom);
        frame.render_widget(BalancePane::new(&self.model, verdict.as_ref()), left);
        match self.right {
            Right::Tiles => frame.render_widget(TilesPane::new(self.model.selected()), right),
            Right::Sweep => frame.render_widget(SweepPane::new(self.sweep.as_ref()), right),
        }
        let ended = self
            .ended
            .as_deref()
            .map_or(String::new(), |e| format!(" [{e}]"));
        let status_text = if self.status.is_empty() || ended.contains(&self.status) {
            format!("{ended} · ? lists the keys")
        } else {
            format!("{}{ended} · ? lists the keys", self.status)
        };
        frame.render_widget(
            Paragraph::new(Line::styled(status_text, Style::new().fg(Color::Gray))),
            status,
        );
        let over = centered(area, 84, 22);
        match &self.mode {
            Mode::Live => {}
            Mode::Help => frame.render_widget(HelpPane, over),
            Mode::Pick { files, selected } => {
                frame.render_widget(PickPane::new(files, *selected), over)
            }
            Mode::Compare { a, b, names } => {
                frame.render_widget(ComparePane::new(a, b, (&names.0, &names.1)), over)
            }
        }
    }

    fn header(&self) -> Line<'static> {
        let src = self.control.describe();
        let Some(f) = self.model.selected() else {
            return Line::raw(format!("heightcast profile · {src} · waiting for frames"));
        };
        let state = if self.model.paused() {
            format!("paused ({} new frames left out)", self.model.missed)
        } else {
            "live".into()
        };
        let profile = f
            .profile_name
            .clone()
            .unwrap_or_else(|| format!("profile {}", f.profile));
        let fps = self.model.stat(crate::model::Series::Interval).median;
        let fps = if fps > 0.0 { 1000.0 / fps } else { 0.0 };
        Line::styled(
            format!(
                "heightcast profile · {src} · frame {} {state} · {} {} {profile} · {} threads · {}x{} · {} · {fps:.1} fps",
                f.frame,
                f.method,
                f.volume_name(),
                f.workers.len(),
                f.size[0],
                f.size[1],
                f.distance_source,
            ),
            Style::new().add_modifier(Modifier::BOLD),
        )
    }
}

fn centered(area: Rect, w: u16, h: u16) -> Rect {
    let w = w.min(area.width);
    let h = h.min(area.height);
    Rect {
        x: area.x + (area.width - w) / 2,
        y: area.y + (area.height - h) / 2,
        width: w,
        height: h,
    }
}

#[cfg(test)]
mod tests {
    use super::{App, AppOptions, Mode};
    use crate::feed::{Command, Control, Event};
    use crate::synthetic::{frame, rows};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
    use std::sync::{Arc, Mutex};

    struct Spy(Arc<Mutex<Vec<Command>>>);
    impl Control for Spy {
        fn send(&mut self, cmd: &Command) -> Result<Option<String>, crate::ControlError> {
            self.0.lock().unwrap().push(cmd.clone());
            Ok(Some(format!("ok: {cmd:?}")))
        }
        fn profiles(&self) -> Vec<String> {
            vec!["exact".into(), "fast".into()]
        }
        fn top_level(&self) -> Option<usize> {
            Some(8)
        }
        fn owns_pipeline(&self) -> bool {
            true
        }
        fn describe(&self) -> String {
            "spy".into()
        }
    }

    fn app(
        dir: &std::path::Path,
    ) -> (
        App,
        std::sync::mpsc::Sender<Event>,
        Arc<Mutex<Vec<Command>>>,
    ) {
        let (tx, rx) = std::sync::mpsc::channel();
        let sent = Arc::new(Mutex::new(Vec::new()));
        let a = App::new(
            rx,
            Box::new(Spy(sent.clone())),
            AppOptions {
                captures: dir.to_path_buf(),
                sweep_frames: 4,
                thread_counts: vec![1, 2],
                sweep_at_start: false,
            },
        );
        (a, tx, sent)
    }

    fn key(a: &mut App, c: KeyCode) {
        a.on_key(KeyEvent::new(c, KeyModifiers::NONE));
    }

    fn screen(a: &App, w: u16, h: u16) -> Vec<String> {
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
        t.draw(|f| a.render(f)).unwrap();
        rows(t.backend().buffer())
    }

    #[test]
    fn keys_send_commands_and_the_screen_shows_the_stream() {
        let dir = tempfile::tempdir().unwrap();
        let (mut a, tx, sent) = app(dir.path());
        for k in 0..10 {
            tx.send(Event::Frame(Box::new(frame(k, 20.0, 60.0, 1.0))))
                .unwrap();
        }
        a.drain();
        let s = screen(&a, 120, 36);
        assert!(s[0].starts_with("heightcast profile · spy · frame 9 live · raster level 4 exact · 2 threads · 64x48 · vulkan · 16.7 fps"), "{}", s[0]);
        assert!(
            s[1].starts_with("cast-bound: cast 60.0 ms vs distance 20.0 ms + display 1.00 ms"),
            "{}",
            s[1]
        );
        key(&mut a, KeyCode::Char('m'));
        key(&mut a, KeyCode::Char('['));
        key(&mut a, KeyCode::Char('p'));
        key(&mut a, KeyCode::Char('6'));
        key(&mut a, KeyCode::Char('+'));
        assert_eq!(
            *sent.lock().unwrap(),
            [
                Command::Method(hc_cast::Method::Hybrid),
                Command::LevelStep(true),
                Command::Profile("fast".into()),
                Command::Effect(hc_cast::Effect::Fog),
                Command::Threads(3),
            ]
        );
        // Pause, scrub back, and the header says so; new frames are left out.
        key(&mut a, KeyCode::Char(' '));
        key(&mut a, KeyCode::Left);
        tx.send(Event::Frame(Box::new(frame(10, 20.0, 60.0, 1.0))))
            .unwrap();
        a.drain();
        let s = screen(&a, 120, 36);
        assert!(
            s[0].contains("frame 8 paused (1 new frames left out)"),
            "{}",
            s[0]
        );
        // Save a capture, then compare with it.
        key(&mut a, KeyCode::Char('s'));
        assert!(a.status.starts_with("saved "), "{}", a.status);
        key(&mut a, KeyCode::Char('c'));
        key(&mut a, KeyCode::Enter);
        assert!(
            matches!(a.mode, Mode::Compare { .. }),
            "{:?} {}",
            a.mode,
            a.status
        );
        let s = screen(&a, 120, 36);
        assert!(
            s.iter()
                .any(|l| l.contains("cast         60.0 ms   60.0 ms    +0.0 ms       0%")),
            "\n{}",
            s.join("\n")
        );
        key(&mut a, KeyCode::Esc);
        key(&mut a, KeyCode::Char('?'));
        assert!(
            screen(&a, 120, 36)
                .iter()
                .any(|l| l.contains("pause / go live"))
        );
        key(&mut a, KeyCode::Char('x'));
        key(&mut a, KeyCode::Char('q'));
        assert!(a.quit);
    }

    #[test]
    fn sweep_at_start_begins_with_the_first_frame_and_fills_the_right_pane() {
        let dir = tempfile::tempdir().unwrap();
        let (mut a, tx, sent) = app(dir.path());
        a.opts.sweep_at_start = true;
        tx.send(Event::Frame(Box::new(frame(0, 20.0, 60.0, 1.0))))
            .unwrap();
        a.drain();
        assert!(a.sweep.is_some());
        assert_eq!(a.right, super::Right::Sweep);
        // Level 4 first (the frame's own), each step on the same frames.
        let sent = sent.lock().unwrap().clone();
        assert_eq!(sent[0], Command::Level(4));
        assert!(sent.contains(&Command::Rewind), "{sent:?}");
        let s = screen(&a, 120, 36);
        assert!(
            s.iter()
                .any(|l| l.contains("sweep: level 4, 2 threads: 0/4 frames")),
            "\n{}",
            s.join("\n")
        );
    }

    #[test]
    fn a_small_terminal_and_an_ended_source_are_said_plainly() {
        let dir = tempfile::tempdir().unwrap();
        let (mut a, tx, _) = app(dir.path());
        let s = screen(&a, 60, 10);
        assert_eq!(
            s[0].trim_end(),
            "terminal too small: 60x10; the profiler needs 80x24 (q"
        );
        tx.send(Event::Notice(
            "s.jsonl: line 3: not a stats line (EOF); skipped".into(),
        ))
        .unwrap();
        tx.send(Event::Ended(
            "sock: the viewer went away (socket closed)".into(),
        ))
        .unwrap();
        drop(tx);
        a.drain();
        let s = screen(&a, 100, 30);
        assert!(s[0].contains("waiting for frames"), "{}", s[0]);
        assert!(
            s[29].starts_with(" [sock: the viewer went away (socket closed)] · ? lists the keys"),
            "{}",
            s[29]
        );
    }
}
