//! Stage balance: per stage its time per frame over the statistics window (min, median, p99,
//! max, and its history as bars on one scale), a histogram of frame times, each thread's idle
//! share, and the verdict: which stage bounds the frame rate and what to change.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Widget, Wrap};

use hc_pipeline::{FrameRecord, Stage, median};

use super::{CAST, DISPLAY, DISTANCE, WAIT, framed, no_frames, spark};
use crate::model::{Model, Series, Stat};
use crate::verdict::{Verdict, ms};

/// The balance of the model's window.
pub struct BalancePane<'a> {
    model: &'a Model,
    verdict: Option<&'a Verdict>,
}

impl<'a> BalancePane<'a> {
    /// The pane for `model`, with its verdict.
    pub fn new(model: &'a Model, verdict: Option<&'a Verdict>) -> Self {
        BalancePane { model, verdict }
    }
}

/// The colour of a bounding stage.
pub fn bound_colour(b: Stage) -> Color {
    match b {
        Stage::Distance => DISTANCE,
        Stage::Cast => CAST,
        Stage::Display => DISPLAY,
    }
}

/// `v`'s values counted into `bins` equal bins between its min and max, as bars.
fn histogram(v: &[f64], bins: usize) -> (String, f64, f64) {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if v.is_empty() || bins == 0 {
        return (String::new(), 0.0, 0.0);
    }
    let mut counts = vec![0f64; bins];
    for &x in v {
        let k = if hi > lo {
            (((x - lo) / (hi - lo)) * bins as f64) as usize
        } else {
            0
        };
        counts[k.min(bins - 1)] += 1.0;
    }
    let top = counts.iter().copied().fold(0.0, f64::max);
    (spark(&counts, top), lo, hi)
}

impl Widget for BalancePane<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let window = self.model.window();
        let inner = framed(" stage balance ", area, buf);
        if window.is_empty() {
            no_frames(inner, buf);
            return;
        }
        let hist_w = inner.width.saturating_sub(52) as usize;
        let series: Vec<Vec<f64>> = Series::ALL
            .iter()
            .map(|s| window.iter().map(|f| s.of(f)).collect())
            .collect();
        let top = series.iter().flatten().copied().fold(0.0f64, f64::max);
        let head = Style::new().fg(Color::Gray).add_modifier(Modifier::BOLD);
        let mut lines = vec![Line::styled(
            format!(
                "{:<10}{:>10}{:>10}{:>10}{:>10}  history ({} frames)",
                "stage",
                "min",
                "median",
                "p99",
                "max",
                window.len()
            ),
            head,
        )];
        for (s, v) in Series::ALL.iter().zip(&series) {
            let st = Stat::over(&window, *s);
            let colour = match s {
                Series::Distance => DISTANCE,
                Series::Cast => CAST,
                Series::Display => DISPLAY,
                Series::Interval => Color::White,
                Series::CastIdle | Series::GpuIdle => WAIT,
            };
            let tail = &v[v.len().saturating_sub(hist_w)..];
            lines.push(Line::from(vec![
                Span::styled(format!("{:<10}", s.label()), Style::new().fg(colour)),
                Span::raw(format!(
                    "{:>10}{:>10}{:>10}{:>10}  ",
                    ms(st.min),
                    ms(st.median),
                    ms(st.p99),
                    ms(st.max)
                )),
                Span::styled(spark(tail, top), Style::new().fg(colour)),
            ]));
        }
        let frame_times = &series[3];
        let (h, lo, hi) = histogram(frame_times, hist_w.clamp(1, 24));
        lines.push(Line::from(vec![
            Span::styled(format!("{:<10}", "histogram"), Style::new().fg(Color::Gray)),
            Span::raw(format!("frame time {} .. {}  ", ms(lo), ms(hi))),
            Span::styled(h, Style::new().fg(Color::White)),
        ]));
        lines.push(Line::styled(idle_line(&window), Style::new().fg(WAIT)));
        if let Some(v) = self.verdict {
            let c = bound_colour(v.bound);
            lines.push(Line::styled(
                v.headline.clone(),
                Style::new().fg(c).add_modifier(Modifier::BOLD),
            ));
            lines.push(Line::styled(format!("→ {}", v.advice), Style::new().fg(c)));
        }
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .render(inner, buf);
    }
}

/// Each thread's idle share over the window (medians): the casting workers within the cast
/// stage, the cast stage and the GPU/display thread within the frame.
fn idle_line(window: &[&FrameRecord]) -> String {
    let workers = window.iter().map(|f| f.workers.len()).max().unwrap_or(0);
    let share = |f: &dyn Fn(&FrameRecord) -> f64| {
        100.0 * median(&window.iter().map(|r| f(r)).collect::<Vec<_>>())
    };
    let mut parts = Vec::new();
    for w in 0..workers {
        let idle = share(&|f: &FrameRecord| {
            f.workers
                .get(w)
                .map_or(0.0, |x| 1.0 - x.busy_ms / f.cast_ms.max(1e-9))
                .max(0.0)
        });
        parts.push(format!("cast-{w} {idle:.0}%"));
    }
    let cast = share(&|f: &FrameRecord| f.cast_idle_ms / f.interval_ms.max(1e-9));
    let gpu = share(&|f: &FrameRecord| f.gpu_thread_idle_ms / f.interval_ms.max(1e-9));
    parts.push(format!("cast-stage {cast:.0}%"));
    parts.push(format!("gpu/display {gpu:.0}%"));
    format!("idle      {}", parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::BalancePane;
    use crate::model::Model;
    use crate::synthetic::{rows, stream};
    use crate::verdict::Verdict;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn draw(d: f64, c: f64, s: f64) -> Vec<String> {
        let mut m = Model::new();
        for f in stream(12, d, c, s) {
            m.push(f);
        }
        let v = Verdict::of(&m.window(), Some(8));
        let mut t = Terminal::new(TestBackend::new(100, 14)).unwrap();
        t.draw(|f| f.render_widget(BalancePane::new(&m, v.as_ref()), f.area()))
            .unwrap();
        rows(t.backend().buffer())
    }

    #[test]
    fn a_cast_bound_stream() {
        let got = draw(30.0, 60.0, 1.0);
        let expected = [
            "┌ stage balance ───────────────────────────────────────────────────────────────────────────────────┐",
            "│stage            min    median       p99       max  history (10 frames)                           │",
            "│distance     30.0 ms   30.0 ms   30.0 ms   30.0 ms  ▄▄▄▄▄▄▄▄▄▄                                    │",
            "│cast         60.0 ms   60.0 ms   60.0 ms   60.0 ms  ██████████                                    │",
            "│display      1.00 ms   1.00 ms   1.00 ms   1.00 ms  ▁▁▁▁▁▁▁▁▁▁                                    │",
            "│frame        60.0 ms   60.0 ms   60.0 ms   60.0 ms  ██████████                                    │",
            "│cast idle    0.00 ms   0.00 ms   0.00 ms   0.00 ms                                                │",
            "│gpu idle     29.0 ms   29.0 ms   29.0 ms   29.0 ms  ▄▄▄▄▄▄▄▄▄▄                                    │",
            "│histogram frame time 60.0 ms .. 60.0 ms  █                                                        │",
            "│idle      cast-0 10%, cast-1 0%, cast-stage 0%, gpu/display 48%                                   │",
            "│cast-bound: cast 60.0 ms vs distance 30.0 ms + display 1.00 ms                                    │",
            "│→ the GPU module could take 1.9x more work than its 120k triangles: a finer bounding level (3)    │",
            "│shortens the rays; the device (llvmpipe (LLVM 15.0.6, 256 bits)) is a CPU implementation: it runs │",
            "└──────────────────────────────────────────────────────────────────────────────────────────────────┘",
        ];
        assert_eq!(got, expected, "\n{}", got.join("\n"));
    }

    #[test]
    fn distance_and_display_bound_streams() {
        let got = draw(95.0, 40.0, 1.0);
        assert!(
            got.iter()
                .any(|l| l.contains("distance-bound (GPU): distance 95.0 ms vs cast 40.0 ms")),
            "\n{}",
            got.join("\n")
        );
        let got = draw(5.0, 20.0, 50.0);
        assert!(
            got.iter()
                .any(|l| l
                    .contains("display-bound: display 50.0 ms vs cast 20.0 ms, distance 5.00 ms")),
            "\n{}",
            got.join("\n")
        );
    }
}
