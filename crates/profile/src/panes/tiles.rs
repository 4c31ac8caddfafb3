//! Tiles: a heat map of cast time per tile over the selected frame's image (` ░▒▓█` and
//! colour, densest = slowest, scaled to the 95th percentile of the frame's tile times), its slowest tiles with their cells per ray, and each casting
//! worker's busy, idle and steal shares.

use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::widgets::Widget;

use hc_pipeline::{FrameRecord, TileRecord};

use super::{WAIT, framed, no_frames};
use crate::verdict::ms;

/// Shades from fastest to slowest.
const SHADES: [char; 5] = [' ', '░', '▒', '▓', '█'];
/// Columns of the heat map at most (the rest of the pane is text).
const MAP_COLS: u16 = 32;

/// The tiles of one frame.
pub struct TilesPane<'a> {
    frame: Option<&'a FrameRecord>,
}

impl<'a> TilesPane<'a> {
    /// The pane for `frame`.
    pub fn new(frame: Option<&'a FrameRecord>) -> Self {
        TilesPane { frame }
    }
}

fn heat(x: f64) -> Color {
    // Blue (fast) through yellow to red (slow).
    let x = x.clamp(0.0, 1.0);
    let (r, g, b) = if x < 0.5 {
        let t = x * 2.0;
        (t * 255.0, t * 200.0 + 55.0, (1.0 - t) * 255.0)
    } else {
        let t = (x - 0.5) * 2.0;
        (255.0, (1.0 - t) * 255.0, 0.0)
    };
    Color::Rgb(r as u8, g as u8, b as u8)
}

fn tile_at(tiles: &[TileRecord], x: u32, y: u32) -> Option<&TileRecord> {
    tiles
        .iter()
        .find(|t| x >= t.x0 && x < t.x0 + t.w && y >= t.y0 && y < t.y0 + t.h)
}

impl Widget for TilesPane<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let title = match self.frame {
            Some(f) => format!(" tiles of frame {} ", f.frame),
            None => " tiles ".into(),
        };
        let inner = framed(&title, area, buf);
        let Some(f) = self.frame else {
            no_frames(inner, buf);
            return;
        };
        if f.tiles.is_empty() || inner.width < 20 || inner.height < 2 {
            buf.set_string(inner.x, inner.y, "no tiles", Style::new().fg(WAIT));
            return;
        }
        let [w, h] = f.size;
        // Terminal cells are about twice as tall as wide.
        let mut cols = MAP_COLS.min(inner.width / 2).max(1);
        let mut rows =
            ((f64::from(cols) * f64::from(h) / f64::from(w.max(1))) / 2.0).round() as u16;
        if rows > inner.height {
            rows = inner.height;
            cols = ((f64::from(rows) * 2.0 * f64::from(w) / f64::from(h.max(1))).round() as u16)
                .clamp(1, inner.width / 2);
        }
        let rows = rows.max(1);
        let slowest = f.tiles.iter().map(TileRecord::ms).fold(0.0, f64::max);
        // Shades up to the 95th percentile, so that one slow tile does not blank the rest.
        let times: Vec<f64> = f.tiles.iter().map(TileRecord::ms).collect();
        let top = hc_pipeline::percentile(&times, 95.0).max(1e-9);
        for r in 0..rows {
            for c in 0..cols {
                let px = ((f64::from(c) + 0.5) * f64::from(w) / f64::from(cols)) as u32;
                let py = ((f64::from(r) + 0.5) * f64::from(h) / f64::from(rows)) as u32;
                let Some(t) = tile_at(&f.tiles, px, py) else {
                    continue;
                };
                let x = (t.ms() / top).min(1.0);
                let k = (x * (SHADES.len() - 1) as f64).round() as usize;
                let cell = &mut buf[(inner.x + c, inner.y + r)];
                cell.set_char(SHADES[k]);
                cell.set_style(Style::new().fg(heat(x)));
            }
        }
        // The text beside the map.
        let tx = inner.x + cols + 2;
        let tw = inner.width.saturating_sub(cols + 2) as usize;
        let mut lines: Vec<String> = vec![format!(
            "{} tiles, slowest {}, {:.1} cells/ray",
            f.tiles.len(),
            ms(slowest),
            f.cells_per_ray()
        )];
        let mut by_time: Vec<&TileRecord> = f.tiles.iter().collect();
        by_time.sort_by(|a, b| b.ms().total_cmp(&a.ms()));
        for t in by_time.iter().take(3) {
            let cpr = if t.rays == 0 {
                0.0
            } else {
                t.cells as f64 / t.rays as f64
            };
            lines.push(format!(
                " ({},{}) {}x{} {} {cpr:.1} cells/ray{}",
                t.x0,
                t.y0,
                t.w,
                t.h,
                ms(t.ms()),
                if t.stolen { " stolen" } else { "" }
            ));
        }
        for (k, wk) in f.workers.iter().enumerate() {
            let busy = 100.0 * wk.busy_ms / f.cast_ms.max(1e-9);
            lines.push(format!(
                "cast-{k}: busy {busy:.0}% idle {:.0}% {} tiles {} steals",
                (100.0 - busy).max(0.0),
                wk.jobs,
                wk.steals
            ));
        }
        for (y, l) in lines.iter().take(inner.height as usize).enumerate() {
            buf.set_stringn(tx, inner.y + y as u16, l, tw, Style::new());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::TilesPane;
    use crate::synthetic::{frame, rows};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    #[test]
    fn the_heat_map_marks_the_slow_tile() {
        let f = frame(7, 20.0, 60.0, 1.0);
        let mut t = Terminal::new(TestBackend::new(72, 8)).unwrap();
        t.draw(|fr| fr.render_widget(TilesPane::new(Some(&f)), fr.area()))
            .unwrap();
        let got = rows(t.backend().buffer());
        let expected = [
            "┌ tiles of frame 7 ────────────────────────────────────────────────────┐",
            "│▒▒▒▒▒▒▒▒▒▒▒▒████  12 tiles, slowest 15.0 ms, 12.5 cells/ray           │",
            "│▒▒▒▒▒▒▒▒▒▒▒▒████   (48,0) 16x16 15.0 ms 40.0 cells/ray                │",
            "│▒▒▒▒▒▒▒▒▒▒▒▒▒▒▒▒   (0,0) 16x16 9.00 ms 10.0 cells/ray                 │",
            "│▒▒▒▒▒▒▒▒▒▒▒▒▒▒▒▒   (16,0) 16x16 9.00 ms 10.0 cells/ray                │",
            "│▒▒▒▒▒▒▒▒▒▒▒▒▒▒▒▒  cast-0: busy 90% idle 10% 6 tiles 0 steals          │",
            "│▒▒▒▒▒▒▒▒▒▒▒▒▒▒▒▒  cast-1: busy 100% idle 0% 6 tiles 1 steals          │",
            "└──────────────────────────────────────────────────────────────────────┘",
        ];
        assert_eq!(got, expected, "\n{}", got.join("\n"));
    }
}
