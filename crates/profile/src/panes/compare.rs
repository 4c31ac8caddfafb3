//! Comparing two captures side by side: per stage A's median, B's and the change; and the
//! list the second one is picked from.

use std::path::PathBuf;

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::widgets::{Clear, Widget};

use super::{WAIT, framed};
use crate::capture::{Capture, compare};
use crate::verdict::ms;

/// A against B.
pub struct ComparePane<'a> {
    a: &'a Capture,
    b: &'a Capture,
    names: (&'a str, &'a str),
}

impl<'a> ComparePane<'a> {
    /// `a` (named `names.0`) against `b`.
    pub fn new(a: &'a Capture, b: &'a Capture, names: (&'a str, &'a str)) -> Self {
        ComparePane { a, b, names }
    }
}

fn config_line(c: &Capture) -> String {
    match &c.config {
        Some(k) => format!(
            "{} level {} profile {} {}x{} {} threads, {} source",
            k.method, k.level, k.profile, k.size[0], k.size[1], k.threads, k.source
        ),
        None => "no frames".into(),
    }
}

impl Widget for ComparePane<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        Clear.render(area, buf);
        let inner = framed(" compare (Esc closes) ", area, buf);
        let w = inner.width as usize;
        let mut lines: Vec<(String, Style)> = vec![
            (format!("A: {}", self.names.0), Style::new()),
            (format!("   {}", config_line(self.a)), Style::new().fg(WAIT)),
            (format!("B: {}", self.names.1), Style::new()),
            (format!("   {}", config_line(self.b)), Style::new().fg(WAIT)),
            (
                format!(
                    "{:<10}{:>10}{:>10}{:>11}{:>9}",
                    "stage", "A", "B", "B - A", "change"
                ),
                Style::new().fg(Color::Gray).add_modifier(Modifier::BOLD),
            ),
        ];
        for d in compare(self.a, self.b) {
            let better = d.diff() < 0.0;
            let colour = if d.diff().abs() < 1e-9 {
                Color::White
            } else if better {
                Color::LightGreen
            } else {
                Color::LightRed
            };
            lines.push((
                format!(
                    "{:<10}{:>10}{:>10}{:>11}{:>8.0}%",
                    d.label,
                    ms(d.a),
                    ms(d.b),
                    format!("{:+.1} ms", d.diff()),
                    d.percent()
                ),
                Style::new().fg(colour),
            ));
        }
        lines.push((
            format!(
                "{:<10}{:>10.1}{:>10.1}",
                "cells/ray", self.a.cells_per_ray, self.b.cells_per_ray
            ),
            Style::new(),
        ));
        for (c, tag) in [(self.a, "A"), (self.b, "B")] {
            if let Some(v) = &c.verdict {
                lines.push((format!("{tag}: {}", v.headline), Style::new().fg(WAIT)));
            }
        }
        for (y, (l, st)) in lines.iter().enumerate().take(inner.height as usize) {
            buf.set_stringn(inner.x, inner.y + y as u16, l, w, *st);
        }
    }
}

/// The saved captures to pick B from.
pub struct PickPane<'a> {
    files: &'a [PathBuf],
    selected: usize,
}

impl<'a> PickPane<'a> {
    /// `files`, with `selected` highlighted.
    pub fn new(files: &'a [PathBuf], selected: usize) -> Self {
        PickPane { files, selected }
    }
}

impl Widget for PickPane<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        Clear.render(area, buf);
        let inner = framed(" compare with (↑ ↓ Enter, Esc) ", area, buf);
        if self.files.is_empty() {
            buf.set_string(
                inner.x,
                inner.y,
                "no captures saved yet: s saves one",
                Style::new().fg(WAIT),
            );
            return;
        }
        let h = inner.height as usize;
        let first = self.selected.saturating_sub(h.saturating_sub(1));
        for (y, (k, p)) in self
            .files
            .iter()
            .enumerate()
            .skip(first)
            .take(h)
            .enumerate()
        {
            let name = p.display().to_string();
            let st = if k == self.selected {
                Style::new().add_modifier(Modifier::REVERSED)
            } else {
                Style::new()
            };
            buf.set_stringn(inner.x, inner.y + y as u16, name, inner.width as usize, st);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::ComparePane;
    use crate::capture::Capture;
    use crate::model::Model;
    use crate::synthetic::{rows, stream};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn capture(c: f64) -> Capture {
        let mut m = Model::new();
        for f in stream(12, 20.0, c, 1.0) {
            m.push(f);
        }
        Capture::of(&m, "test", Some(8), &[])
    }

    #[test]
    fn deltas_per_stage() {
        let (a, b) = (capture(60.0), capture(30.0));
        let mut t = Terminal::new(TestBackend::new(60, 16)).unwrap();
        t.draw(|f| f.render_widget(ComparePane::new(&a, &b, ("a.json", "b.json")), f.area()))
            .unwrap();
        let got = rows(t.backend().buffer());
        assert_eq!(
            got[1],
            "│A: a.json                                                 │"
        );
        assert_eq!(
            got[5],
            "│stage              A         B      B - A   change        │"
        );
        assert_eq!(
            got[7],
            "│cast         60.0 ms   30.0 ms   -30.0 ms     -50%        │"
        );
        assert_eq!(
            got[9],
            "│frame        60.0 ms   30.0 ms   -30.0 ms     -50%        │"
        );
    }
}
