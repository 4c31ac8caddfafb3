//! What to change: the sweep's table — per measured level (and thread count) the distance
//! stage's and the casters' times, cells per ray and frames per second — with the fastest
//! marked `*` and the level that balances the stages marked `=`.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::widgets::Widget;

use super::{WAIT, framed};
use crate::sweep::Sweep;

/// The sweep's table.
pub struct SweepPane<'a> {
    sweep: Option<&'a Sweep>,
}

impl<'a> SweepPane<'a> {
    /// The pane for a sweep (none yet: how to start one).
    pub fn new(sweep: Option<&'a Sweep>) -> Self {
        SweepPane { sweep }
    }
}

impl Widget for SweepPane<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let inner = framed(" what to change: sweep ", area, buf);
        let Some(s) = self.sweep else {
            buf.set_string(
                inner.x,
                inner.y,
                "w: measure bounding levels and thread counts",
                Style::new().fg(WAIT),
            );
            return;
        };
        let best = s.best().map(|r| (r.level, r.threads));
        let balanced = s.balanced();
        let mut y = inner.y;
        let end = inner.y + inner.height;
        let mut put = |y: &mut u16, text: String, style: Style| {
            if *y < end {
                buf.set_stringn(inner.x, *y, text, inner.width as usize, style);
                *y += 1;
            }
        };
        put(
            &mut y,
            format!(
                "  {:>5} {:>7} {:>10} {:>10} {:>9} {:>7}  bound",
                "level", "threads", "distance", "cast", "cells/ray", "fps"
            ),
            Style::new().fg(Color::Gray).add_modifier(Modifier::BOLD),
        );
        for r in &s.rows {
            let mark = if Some((r.level, r.threads)) == best {
                '*'
            } else if Some(r.level) == balanced && r.threads == s.rows[0].threads {
                '='
            } else {
                ' '
            };
            let style = if mark == '*' {
                Style::new().add_modifier(Modifier::BOLD)
            } else {
                Style::new()
            };
            put(
                &mut y,
                format!(
                    "{mark} {:>5} {:>7} {:>10} {:>10} {:>9.1} {:>7.2}  {}",
                    r.level,
                    r.threads,
                    crate::verdict::ms(r.distance_ms),
                    crate::verdict::ms(r.cast_ms),
                    r.cells_per_ray,
                    r.fps,
                    r.bound.name()
                ),
                style,
            );
        }
        for m in &s.skipped {
            put(&mut y, format!("  skipped {m}"), Style::new().fg(WAIT));
        }
        let summary = match (s.done(), s.best(), balanced) {
            (true, Some(b), Some(bal)) => format!(
                "best: level {} on {} threads, {:.2} fps; the stages balance at level {bal}",
                b.level, b.threads, b.fps
            ),
            (true, _, _) => "sweep done: nothing measured".into(),
            (false, _, _) => s.progress(),
        };
        put(&mut y, summary, Style::new().fg(Color::White));
    }
}

#[cfg(test)]
mod tests {
    use super::SweepPane;
    use crate::sweep::{Sweep, SweepRow};
    use crate::synthetic::rows;
    use hc_pipeline::Stage;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn row(level: usize, d: f64, c: f64, fps: f64) -> SweepRow {
        SweepRow {
            level,
            threads: 2,
            distance_ms: d,
            cast_ms: c,
            display_ms: 0.0,
            cells_per_ray: 40.0 / level as f64,
            fps,
            triangles: 1000,
            bound: hc_pipeline::bound_of(d, c, 0.0, true),
            frames: 8,
        }
    }

    #[test]
    fn the_table_marks_the_best_and_the_balance() {
        let mut s = Sweep::new(3, 2, Some(5), vec![], 8, false);
        s.rows = vec![
            row(3, 30.0, 30.0, 33.0),
            row(2, 40.0, 20.0, 25.0),
            row(4, 20.0, 45.0, 22.0),
        ];
        assert_eq!(s.rows[0].bound, Stage::Cast);
        let mut t = Terminal::new(TestBackend::new(70, 7)).unwrap();
        t.draw(|f| f.render_widget(SweepPane::new(Some(&s)), f.area()))
            .unwrap();
        let got = rows(t.backend().buffer());
        let expected = [
            "┌ what to change: sweep ─────────────────────────────────────────────┐",
            "│  level threads   distance       cast cells/ray     fps  bound      │",
            "│*     3       2    30.0 ms    30.0 ms      13.3   33.00  cast       │",
            "│      2       2    40.0 ms    20.0 ms      20.0   25.00  distance   │",
            "│      4       2    20.0 ms    45.0 ms      10.0   22.00  cast       │",
            "│sweep: starting                                                     │",
            "└────────────────────────────────────────────────────────────────────┘",
        ];
        assert_eq!(got, expected, "\n{}", got.join("\n"));
    }
}
