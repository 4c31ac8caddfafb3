//! Text drawn over the shown frame (never into screenshots, which are the cast colour buffer):
//! the statistics overlay (Tab) and the help overlay (F1). Glyphs come from DejaVu Sans read
//! from the system at run time (`fonts-dejavu-core`, which `tools/setup.sh` installs) and are
//! rasterized by ab_glyph, so no font library is linked. The same lookup serves the bench's
//! plots.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};

/// Where DejaVu Sans lives on the systems we know.
const FONTS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Why there is no font to draw text with.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FontError {
    /// None of the known places holds DejaVu Sans.
    #[error("no font: none of {} exists (install fonts-dejavu-core; tools/setup.sh does)", FONTS.join(", "))]
    Missing,
    /// The file is there but does not parse as a font.
    #[error("the DejaVu Sans file is not a font: {0}")]
    NotAFont(String),
}

/// The bytes of the system's DejaVu Sans, read once per process.
pub fn system_font() -> Result<&'static [u8], FontError> {
    static FONT: std::sync::OnceLock<Option<Vec<u8>>> = std::sync::OnceLock::new();
    FONT.get_or_init(|| FONTS.iter().find_map(|p| std::fs::read(p).ok()))
        .as_deref()
        .ok_or(FontError::Missing)
}

/// Draws text into RGBA8 images.
pub struct TextPainter {
    font: FontRef<'static>,
}

impl TextPainter {
    /// A painter with the system font.
    pub fn new() -> Result<Self, FontError> {
        let bytes = system_font()?;
        let font =
            FontRef::try_from_slice(bytes).map_err(|e| FontError::NotAFont(e.to_string()))?;
        Ok(TextPainter { font })
    }

    /// Draws `lines` at the top left of a `w x h` RGBA8 image on a darkened box, `px` pixels a
    /// line.
    pub fn draw(&self, rgba: &mut [u8], w: u32, h: u32, lines: &[String], px: f32) {
        let scaled = self.font.as_scaled(PxScale::from(px));
        let line_h = (scaled.height() + scaled.line_gap()).ceil();
        let pad = (px * 0.4).ceil();
        let text_w = lines
            .iter()
            .map(|l| {
                l.chars()
                    .map(|c| scaled.h_advance(self.font.glyph_id(c)))
                    .sum::<f32>()
            })
            .fold(0.0f32, f32::max);
        let (bw, bh) = (
            ((text_w + 2.0 * pad) as u32).min(w),
            ((line_h * lines.len() as f32 + 2.0 * pad) as u32).min(h),
        );
        // The box: the picture at 35% behind the text.
        for y in 0..bh {
            for x in 0..bw {
                let i = 4 * (y * w + x) as usize;
                for c in &mut rgba[i..i + 3] {
                    *c = (f32::from(*c) * 0.35) as u8;
                }
            }
        }
        for (k, line) in lines.iter().enumerate() {
            let mut x = pad;
            let baseline = pad + scaled.ascent() + line_h * k as f32;
            for c in line.chars() {
                let id = self.font.glyph_id(c);
                let g = id.with_scale_and_position(PxScale::from(px), point(x, baseline));
                x += scaled.h_advance(id);
                let Some(outline) = self.font.outline_glyph(g) else {
                    continue;
                };
                let b = outline.px_bounds();
                outline.draw(|gx, gy, cover| {
                    let (px_x, px_y) = (
                        b.min.x as i64 + i64::from(gx),
                        b.min.y as i64 + i64::from(gy),
                    );
                    if px_x < 0 || px_y < 0 || px_x >= i64::from(w) || px_y >= i64::from(h) {
                        return;
                    }
                    let i = 4 * (px_y as usize * w as usize + px_x as usize);
                    for c in &mut rgba[i..i + 3] {
                        *c = (f32::from(*c) * (1.0 - cover) + 255.0 * cover) as u8;
                    }
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_lights_pixels_inside_its_box_only() {
        let Ok(p) = TextPainter::new() else {
            // The font is a system package: say so rather than pass silently.
            assert!(std::env::var_os("CI").is_none(), "no system font in CI");
            println!("skipped: no DejaVu Sans on this machine");
            return;
        };
        let (w, h) = (200u32, 80u32);
        let mut img = vec![100u8; (4 * w * h) as usize];
        p.draw(
            &mut img,
            w,
            h,
            &["fps 12.3".to_string(), "cast 45 ms".to_string()],
            14.0,
        );
        let bright = img.chunks_exact(4).filter(|c| c[0] > 200).count();
        assert!(bright > 30, "{bright} lit pixels");
        // Far right and bottom are untouched.
        let i = 4 * ((h - 1) * w + (w - 1)) as usize;
        assert_eq!(&img[i..i + 3], &[100, 100, 100]);
    }
}
