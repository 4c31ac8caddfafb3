//! The pipeline timeline: the selected frame's life (its distance stage to its display) as a
//! time line per thread, with the neighbouring frames that ran beside it, so the paper's
//! Table 1 overlap — distance N+1 beside cast N beside display N-1 — is visible, and a stall
//! shows where it happens (a gap in a row is that thread idle).
//!
//! Rows: the GPU/display thread (`=` distance work, `~` waiting for the device's fence,
//! `r` readback, `#` display), the device (`~` from submission to the fence), the cast stage
//! (`-`), then each casting worker (`█` a tile, `▒` a stolen one). A segment's first cell shows
//! its frame number mod 10.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::widgets::Widget;

use hc_pipeline::FrameRecord;

use super::{CAST, DISPLAY, DISTANCE, STOLEN, WAIT, framed, no_frames};
use crate::model::Model;

/// Frames on either side of the selected one that may appear.
const NEIGHBOURS: usize = 4;
/// Width of the row labels.
const LABEL: u16 = 12;

/// The timeline of the model's selected frame.
pub struct TimelinePane<'a> {
    frames: Vec<&'a FrameRecord>,
    selected: Option<&'a FrameRecord>,
}

impl<'a> TimelinePane<'a> {
    /// The selected frame and its neighbours of the same run.
    pub fn new(model: &'a Model) -> Self {
        let all = model.frames();
        let Some(i) = model.selected_index() else {
            return TimelinePane {
                frames: Vec::new(),
                selected: None,
            };
        };
        let sel = &all[i];
        let lo = i.saturating_sub(NEIGHBOURS);
        let hi = (i + NEIGHBOURS + 1).min(all.len());
        let frames = (lo..hi)
            .filter(|&j| {
                // The same run: frame numbers as far apart as the positions.
                all[j].frame as i64 - sel.frame as i64 == j as i64 - i as i64
            })
            .map(|j| &all[j])
            .collect();
        TimelinePane {
            frames,
            selected: Some(sel),
        }
    }

    /// Rows the pane needs for `workers` casting threads.
    pub fn height(workers: usize) -> u16 {
        2 + 3 + workers as u16 + 2
    }
}

struct Row {
    cells: Vec<(char, Style)>,
}

struct Scale {
    t0: f64,
    per: f64,
    cols: usize,
}

impl Scale {
    fn cols(&self, a: f64, b: f64) -> Option<(usize, usize)> {
        let (x0, x1) = ((a - self.t0) / self.per, (b - self.t0) / self.per);
        if x1 < 0.0 || x0 >= self.cols as f64 || b < a {
            return None;
        }
        let c0 = x0.max(0.0).floor() as usize;
        let c1 = (x1.ceil() as usize).clamp(c0 + 1, self.cols);
        Some((c0, c1))
    }
}

impl Row {
    fn paint(&mut self, s: &Scale, a: f64, b: f64, fill: char, frame: Option<u64>, style: Style) {
        let Some((c0, c1)) = s.cols(a, b) else {
            return;
        };
        for c in &mut self.cells[c0..c1] {
            *c = (fill, style);
        }
        if let Some(f) = frame.filter(|_| c1 - c0 >= 2) {
            let d = char::from_digit((f % 10) as u32, 10).unwrap_or('?');
            self.cells[c0] = (d, style);
        }
    }
}

impl Widget for TimelinePane<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let title = match self.selected {
            Some(f) => format!(" pipeline timeline: frame {} and its neighbours ", f.frame),
            None => " pipeline timeline ".into(),
        };
        let inner = framed(&title, area, buf);
        let Some(sel) = self.selected else {
            no_frames(inner, buf);
            return;
        };
        if inner.width <= LABEL + 4 || inner.height < 3 {
            return;
        }
        let cols = (inner.width - LABEL) as usize;
        let sp = sel.spans;
        let (mut t0, mut t1) = (sp.distance[0], sp.display[1]);
        if t1 <= t0 {
            t1 = t0 + sel.interval_ms.max(1.0);
        }
        let pad = 0.04 * (t1 - t0);
        t0 -= pad;
        t1 += pad;
        let scale = Scale {
            t0,
            per: (t1 - t0) / cols as f64,
            cols,
        };
        let workers = self
            .frames
            .iter()
            .map(|f| f.workers.len())
            .max()
            .unwrap_or(0);
        let has_device = self.frames.iter().any(|f| f.device.is_some());
        let blank = || Row {
            cells: vec![(' ', Style::new()); cols],
        };
        let (mut gpu, mut dev, mut cast) = (blank(), blank(), blank());
        let mut work: Vec<Row> = (0..workers).map(|_| blank()).collect();
        let st = |c: Color| Style::new().fg(c);
        for f in &self.frames {
            let s = f.spans;
            let k = Some(f.frame);
            if s.submit[1] > 0.0 {
                gpu.paint(&scale, s.submit[0], s.submit[1], '=', k, st(DISTANCE));
                let (c0, c1) = (s.collect[0], s.collect[1]);
                let wait_end = (c0 + f.wait_ms).min(c1);
                let read_start = (c1 - f.readback_ms).max(wait_end);
                gpu.paint(&scale, wait_end, read_start, '=', None, st(DISTANCE));
                gpu.paint(&scale, c0, wait_end, '~', None, st(WAIT));
                gpu.paint(&scale, read_start, c1, 'r', None, st(DISTANCE));
                if f.device.is_some() {
                    dev.paint(&scale, s.submit[1], wait_end, '~', k, st(DISTANCE));
                }
            }
            gpu.paint(&scale, s.display[0], s.display[1], '#', k, st(DISPLAY));
            cast.paint(&scale, s.cast[0], s.cast[1], '-', k, st(CAST));
            let mut first = vec![true; workers];
            for t in &f.tiles {
                let w = t.worker as usize;
                if w >= workers {
                    continue;
                }
                let (a, b) = (
                    s.cast[0] + t.start_us as f64 * 1e-3,
                    s.cast[0] + t.end_us as f64 * 1e-3,
                );
                let (ch, c) = if t.stolen {
                    ('▒', STOLEN)
                } else {
                    ('█', CAST)
                };
                let label = std::mem::take(&mut first[w]).then_some(f.frame);
                work[w].paint(&scale, a, b, ch, label, st(c));
            }
        }
        let mut rows: Vec<(String, Row)> = vec![("gpu/display".into(), gpu)];
        if has_device {
            rows.push(("device".into(), dev));
        }
        rows.push(("cast-stage".into(), cast));
        for (w, r) in work.into_iter().enumerate() {
            rows.push((format!("cast-{w}"), r));
        }
        let room = inner.height.saturating_sub(2) as usize;
        let hidden = rows.len().saturating_sub(room);
        rows.truncate(room);
        for (y, (label, row)) in rows.iter().enumerate() {
            let y = inner.y + y as u16;
            buf.set_string(inner.x, y, label, Style::new().fg(Color::Gray));
            for (x, (ch, style)) in row.cells.iter().enumerate() {
                let cell = &mut buf[(inner.x + LABEL + x as u16, y)];
                cell.set_char(*ch);
                cell.set_style(*style);
            }
        }
        let axis_y = inner.y + rows.len() as u16;
        let span = t1 - t0;
        let right = format!("{span:.0} ms");
        let left = if hidden > 0 {
            format!("0  ({hidden} workers not shown)")
        } else {
            "0".into()
        };
        buf.set_string(inner.x + LABEL, axis_y, &left, Style::new().fg(WAIT));
        buf.set_string(
            inner.x + inner.width - right.len() as u16,
            axis_y,
            &right,
            Style::new().fg(WAIT),
        );
        if axis_y + 1 < inner.y + inner.height {
            buf.set_stringn(
                inner.x,
                axis_y + 1,
                "= distance  ~ device/fence  r readback  # display  - cast  █ tile  ▒ stolen  (digit: frame mod 10)",
                inner.width as usize,
                Style::new().fg(WAIT),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::TimelinePane;
    use crate::model::Model;
    use crate::synthetic::{frame, rows};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    #[test]
    fn the_timeline_shows_three_frames_overlapping() {
        // Distance 20 ms, cast 40 ms, display 2 ms: a 40 ms period, each frame's life spans
        // its distance, a cast one period later and a display one more period later.
        let mut m = Model::new();
        for k in 0..8 {
            m.push(frame(k, 20.0, 40.0, 2.0));
        }
        m.scrub(-3); // frame 4: frames 5 and 6 ran beside it
        let mut t = Terminal::new(TestBackend::new(80, 9)).unwrap();
        t.draw(|f| f.render_widget(TimelinePane::new(&m), f.area()))
            .unwrap();
        let got = rows(t.backend().buffer());
        let expected = [
            "┌ pipeline timeline: frame 4 and its neighbours ───────────────────────────────┐",
            "│gpu/display   4===# ~~~~~~~rr             5===##~~~~~~~rrr             6===#~~│",
            "│device           4~~~~~~~~~~                 5~~~~~~~~~~                  6~~~│",
            "│cast-stage  2-3---------------------------4----------------------------5------│",
            "│cast-0        3██████████████████████████ 4██████████████████████████  5██████│",
            "│cast-1      ▒▒3███████████████████████▒▒▒▒4████████████████████████▒▒▒▒5██████│",
            "│            0                                                            93 ms│",
            "│= distance  ~ device/fence  r readback  # display  - cast  █ tile  ▒ stolen  (│",
            "└──────────────────────────────────────────────────────────────────────────────┘",
        ];
        assert_eq!(got, expected, "\n{}", got.join("\n"));
    }

    #[test]
    fn an_empty_model_says_so() {
        let m = Model::new();
        let mut t = Terminal::new(TestBackend::new(40, 4)).unwrap();
        t.draw(|f| f.render_widget(TimelinePane::new(&m), f.area()))
            .unwrap();
        assert_eq!(
            rows(t.backend().buffer())[1],
            "│no frames yet                         │"
        );
    }
}
