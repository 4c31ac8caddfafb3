//! The profiler's panes, one widget type each, drawn from the model (never the source).
//! Every pane is tested with ratatui's `TestBackend` on synthetic streams.

mod balance;
mod compare;
mod help;
mod sweep;
mod tiles;
mod timeline;

pub use balance::{BalancePane, bound_colour};
pub use compare::{ComparePane, PickPane};
pub use help::HelpPane;
pub use sweep::SweepPane;
pub use tiles::TilesPane;
pub use timeline::TimelinePane;

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::widgets::{Block, Widget};

/// The distance stage's colour.
pub const DISTANCE: Color = Color::LightBlue;
/// The cast stage's colour.
pub const CAST: Color = Color::Yellow;
/// The display stage's colour.
pub const DISPLAY: Color = Color::LightGreen;
/// Waiting.
pub const WAIT: Color = Color::DarkGray;
/// Stolen tiles.
pub const STOLEN: Color = Color::Magenta;

/// Draws a pane's frame with its title; the area inside it.
fn framed(title: &str, area: Rect, buf: &mut Buffer) -> Rect {
    let b = Block::bordered()
        .title(title)
        .border_style(Style::new().fg(Color::Gray));
    let inner = b.inner(area);
    b.render(area, buf);
    inner
}

/// The line a pane shows before its first frame.
fn no_frames(inner: Rect, buf: &mut Buffer) {
    buf.set_stringn(
        inner.x,
        inner.y,
        "no frames yet",
        inner.width as usize,
        Style::new().fg(WAIT),
    );
}

/// Eight-step bars of `v` scaled to `top` (at least one step where `v` > 0).
pub fn spark(v: &[f64], top: f64) -> String {
    const BARS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];
    v.iter()
        .map(|&x| {
            if top <= 0.0 || x <= 0.0 {
                ' '
            } else {
                let k = ((x / top) * 8.0).ceil() as usize;
                BARS[k.clamp(1, 8) - 1]
            }
        })
        .collect()
}
