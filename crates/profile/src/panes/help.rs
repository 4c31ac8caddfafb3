//! `?`: the keys.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::Style;
use ratatui::widgets::{Clear, Widget};

use super::framed;

/// Every key, one a line.
pub const KEYS: [(&str, &str); 17] = [
    (
        "space",
        "pause / go live (new frames are left out while paused)",
    ),
    ("← →  h l", "scrub one frame back / on (pauses)"),
    ("PgUp PgDn", "scrub ten frames"),
    ("Home End", "oldest frame / live"),
    ("!", "jump to the slowest frame (a spike)"),
    ("m M", "next / previous traversal method"),
    ("[ ]", "bounding level finer / coarser"),
    ("p", "next render profile"),
    (
        "1-7",
        "toggle an effect (normals texture mip traced-shadows baked-shadows fog sky)",
    ),
    ("+ -", "one casting thread more / less (own pipeline)"),
    (
        "w",
        "sweep bounding levels and thread counts (again: cancel)",
    ),
    ("t", "right pane: tiles / sweep"),
    ("r", "reset the statistics"),
    ("s", "save a capture (JSON) into the captures folder"),
    ("c", "compare the current window with a saved capture"),
    ("?", "this help (any key closes it)"),
    ("q Esc", "quit (Esc closes a comparison first)"),
];

/// The key list.
pub struct HelpPane;

impl Widget for HelpPane {
    fn render(self, area: Rect, buf: &mut Buffer) {
        Clear.render(area, buf);
        let inner = framed(" keys ", area, buf);
        for (y, (k, what)) in KEYS.iter().enumerate().take(inner.height as usize) {
            buf.set_stringn(
                inner.x,
                inner.y + y as u16,
                format!("{k:<11}{what}"),
                inner.width as usize,
                Style::new(),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::HelpPane;
    use crate::synthetic::rows;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    #[test]
    fn help_lists_the_keys() {
        let mut t = Terminal::new(TestBackend::new(60, 20)).unwrap();
        t.draw(|f| f.render_widget(HelpPane, f.area())).unwrap();
        let got = rows(t.backend().buffer());
        assert_eq!(
            got[1],
            "│space      pause / go live (new frames are left out while │"
        );
        assert_eq!(
            got[17],
            "│q Esc      quit (Esc closes a comparison first)           │"
        );
    }
}
