//! PNG plots with plotters: drawn into an RGB buffer and encoded by the `png` crate, text
//! through ab_glyph with DejaVu Sans from the system (`fonts-dejavu-core`, which
//! `tools/setup.sh` installs; found by `hc_viewer::system_font`), so no fontconfig or
//! font-kit is needed.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use plotters::chart::ChartContext;
use plotters::coord::CoordTranslate;
use plotters::prelude::DrawingBackend;
use plotters::prelude::{
    BLACK, BitMapBackend, ChartBuilder, Circle, Color, EmptyElement, IntoDrawingArea, IntoLogRange,
    LineSeries, Palette, Palette99, PathElement, PointSeries, RGBColor, Text, TriangleMarker,
    WHITE,
};
use plotters::style::{FontStyle, IntoFont};

/// Registers the plots' font (once per process).
pub(crate) fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<Result<(), hc_viewer::FontError>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        // The one system-font lookup (the viewer's overlays use it too).
        let bytes = hc_viewer::system_font()?;
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| hc_viewer::FontError::NotAFont("plotters cannot read it".into()))
    })
    .clone()
    .map_err(|e| anyhow!("the plots: {e}"))
}

/// A named series of (x, y) points.
pub(crate) struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

const W: u32 = 960;
const H: u32 = 600;

fn save(path: &Path, buf: &[u8]) -> Result<()> {
    hc_field::write_atomically(path, |f| {
        let mut enc = png::Encoder::new(std::io::BufWriter::new(f), W, H);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(std::io::Error::other)?;
        w.write_image_data(buf).map_err(std::io::Error::other)?;
        w.finish().map_err(std::io::Error::other)
    })
    .with_context(|| format!("{}: cannot write", path.display()))
}

fn range(series: &[Series], axis: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.points.iter().map(&axis))
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo.is_finite() {
        (lo / 1.5, hi * 1.5)
    } else {
        (0.1, 10.0)
    }
}

/// A tick label: 3 significant digits, k/M/G suffixes for large values.
fn short(v: f64) -> String {
    let a = v.abs();
    let (x, suffix) = if a >= 1e9 {
        (v / 1e9, "G")
    } else if a >= 1e6 {
        (v / 1e6, "M")
    } else if a >= 1e4 {
        (v / 1e3, "k")
    } else {
        (v, "")
    };
    let digits = if x.abs() >= 100.0 {
        0
    } else if x.abs() >= 10.0 {
        1
    } else {
        2
    };
    let s = format!("{x:.digits$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    format!("{s}{suffix}")
}

fn color(i: usize) -> RGBColor {
    let (r, g, b) = Palette99::COLORS[i % Palette99::COLORS.len()];
    RGBColor(r, g, b)
}

/// Lines with markers on log-log axes; `hline` draws a labelled horizontal line (a limit).
pub(crate) fn loglog(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
    hline: Option<(f64, &str)>,
) -> Result<()> {
    let mut buf = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        let (x0, x1) = range(series, |p| p.0);
        let (mut y0, mut y1) = range(series, |p| p.1);
        if let Some((y, _)) = hline {
            y0 = y0.min(y / 1.5);
            y1 = y1.max(y * 1.5);
        }
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22).into_font())
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(72)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| anyhow!("plot {title}: {e}"))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .x_labels(8)
            .y_labels(8)
            .x_label_formatter(&|v| short(*v))
            .y_label_formatter(&|v| short(*v))
            .label_style(("sans-serif", 14).into_font())
            .draw()
            .map_err(|e| anyhow!("plot {title}: {e}"))?;
        for (i, s) in series.iter().enumerate() {
            let c = color(i);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite())
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(|e| anyhow!("plot {title}: {e}"))?
                .label(s.name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                .map_err(|e| anyhow!("plot {title}: {e}"))?;
        }
        if let Some((y, label)) = hline {
            chart
                .draw_series(LineSeries::new(
                    vec![(x0, y), (x1, y)],
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| anyhow!("plot {title}: {e}"))?
                .label(label)
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
        }
        legend(&mut chart, title)?;
        root.present().map_err(|e| anyhow!("plot {title}: {e}"))?;
    }
    save(path, &buf)
}

/// The legend box of a chart.
fn legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>, title: &str) -> Result<()>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14).into_font())
        .draw()
        .map_err(|e| anyhow!("plot {title}: {e}"))
}

/// A point of the accuracy plot.
pub(crate) struct Point {
    pub label: String,
    pub x: f64,
    pub y: f64,
    pub front: bool,
    pub preset: bool,
}

/// Error against time: every variant a dot, the Pareto front a line, presets triangles with
/// their names.
pub(crate) fn pareto(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    points: &[Point],
) -> Result<()> {
    let mut buf = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        let xs = Series {
            name: String::new(),
            points: points.iter().map(|p| (p.x, p.y)).collect(),
        };
        // x on a log scale done by hand (log10 on a linear axis, ticks labelled in ms): the
        // range often spans less than a decade, where plotters' log axis shows no ticks.
        let (x0, x1) = range(std::slice::from_ref(&xs), |p| p.0);
        let (x0, x1) = (x0.log10(), x1.log10());
        let lx = |x: f64| x.max(1e-9).log10();
        let (ylo, yhi) = points
            .iter()
            .map(|p| p.y)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        // Zoomed to the data: exact variants differ by hundredths of a dB, approximations by
        // tenths; a fixed range would flatten both.
        let (y0, y1) = if ylo.is_finite() {
            let pad = (0.15 * (yhi - ylo)).max(0.02);
            (ylo - pad, yhi + pad)
        } else {
            (0.0, 100.0)
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22).into_font())
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| anyhow!("plot {title}: {e}"))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .x_labels(8)
            .x_label_formatter(&|v| short(10f64.powf(*v)))
            .label_style(("sans-serif", 14).into_font())
            .draw()
            .map_err(|e| anyhow!("plot {title}: {e}"))?;
        let mut front: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.front)
            .map(|p| (lx(p.x), p.y))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(front.clone(), color(1).stroke_width(2)))
            .map_err(|e| anyhow!("plot {title}: {e}"))?
            .label("Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color(1).stroke_width(2)));
        chart
            .draw_series(
                front
                    .iter()
                    .map(|&p| Circle::new(p, 8, color(1).stroke_width(2))),
            )
            .map_err(|e| anyhow!("plot {title}: {e}"))?;
        chart
            .draw_series(PointSeries::of_element(
                points.iter().filter(|p| !p.preset).map(|p| (lx(p.x), p.y)),
                4,
                color(0).filled(),
                &|c, s, st| EmptyElement::at(c) + Circle::new((0, 0), s, st),
            ))
            .map_err(|e| anyhow!("plot {title}: {e}"))?
            .label("variant")
            .legend(|(x, y)| Circle::new((x + 9, y), 4, color(0).filled()));
        chart
            .draw_series(
                points
                    .iter()
                    .filter(|p| p.preset)
                    .map(|p| TriangleMarker::new((lx(p.x), p.y), 7, color(3).filled())),
            )
            .map_err(|e| anyhow!("plot {title}: {e}"))?
            .label("profiles/ preset")
            .legend(|(x, y)| TriangleMarker::new((x + 9, y), 6, color(3).filled()));
        // Labels on the front and the presets only (the table names every point).
        for p in points.iter().filter(|p| p.front || p.preset) {
            chart
                .draw_series(std::iter::once(Text::new(
                    p.label.clone(),
                    (lx(p.x), p.y),
                    ("sans-serif", 11).into_font(),
                )))
                .map_err(|e| anyhow!("plot {title}: {e}"))?;
        }
        legend(&mut chart, title)?;
        root.present().map_err(|e| anyhow!("plot {title}: {e}"))?;
    }
    save(path, &buf)
}
