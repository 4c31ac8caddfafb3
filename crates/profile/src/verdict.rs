//! Which stage bounds the frame rate, in plain words, and what to change.
//!
//! The rule is the stream's own ([`hc_pipeline::bound_of`]) applied to the window's medians:
//! pipelined, the distance and display stages share the GPU/display thread while the cast
//! stage runs beside it (paper section 6.2, Table 1), so the frame takes the longer of cast
//! and distance + display. The slack of the other side says how far the balance could move:
//! a cast-bound frame could give the GPU module `cast / (distance + display)` times more work
//! (a finer bounding level: more triangles, shorter rays); a distance-bound frame could give
//! the casters that much more (a coarser level).

use hc_pipeline::{FrameRecord, Stage, bound_of};
use serde::{Deserialize, Serialize};

use crate::model::{Series, median_of};

/// The verdict over a window of frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// The bounding stage.
    pub bound: Stage,
    /// `cast-bound`, `distance-bound (GPU)`, `distance-bound (cpu source)`, `display-bound`.
    pub label: String,
    /// The headline: label and the numbers behind it.
    pub headline: String,
    /// What to change.
    pub advice: String,
    /// The distance stage ran on a CPU implementation of the device (it shares the cores).
    pub device_cpu: bool,
    /// Medians: distance, cast, display, frame interval (ms).
    pub medians: [f64; 4],
    /// Frames the verdict is over.
    pub frames: usize,
}

/// A number of milliseconds, short.
pub fn ms(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0} ms")
    } else if v >= 10.0 {
        format!("{v:.1} ms")
    } else {
        format!("{v:.2} ms")
    }
}

/// A count, short (`1.2M`, `35k`).
pub fn count(n: u64) -> String {
    match n {
        n if n >= 10_000_000 => format!("{:.0}M", n as f64 * 1e-6),
        n if n >= 1_000_000 => format!("{:.1}M", n as f64 * 1e-6),
        n if n >= 10_000 => format!("{:.0}k", n as f64 * 1e-3),
        n => n.to_string(),
    }
}

impl Verdict {
    /// The verdict over `frames` (one configuration); `top_level` is the coarsest bounding
    /// level the pack has, where known. `None` without frames.
    pub fn of(frames: &[&FrameRecord], top_level: Option<usize>) -> Option<Verdict> {
        let last = *frames.last()?;
        let m = |s: Series| median_of(frames.iter().copied(), s);
        let (d, c, s) = (m(Series::Distance), m(Series::Cast), m(Series::Display));
        let interval = m(Series::Interval);
        let pipelined = last.pipelined;
        let bound = bound_of(d, c, s, pipelined);
        let level = last.level;
        let finer = level.checked_sub(1).filter(|&l| l >= 1);
        let coarser = Some(level + 1).filter(|&l| top_level.is_none_or(|t| l <= t));
        let source = last.distance_source.as_str();
        let gpu = source == "vulkan";
        let device = last.device.as_deref().unwrap_or("the device");
        let cpu_note = if gpu && last.device_cpu {
            format!(
                "; the device ({device}) is a CPU implementation: it runs on the casters' cores, so its time is taken from theirs"
            )
        } else {
            String::new()
        };
        let other = if pipelined { d + s } else { d.max(s) };
        let seen = Seen {
            last,
            d,
            c,
            s,
            source,
            gpu,
            finer,
            coarser,
            other,
        };
        let (label, headline, advice) = match bound {
            Stage::Cast => seen.cast_bound(),
            Stage::Distance => seen.distance_bound(),
            Stage::Display => seen.display_bound(),
        };
        let advice = advice + &cpu_note;
        Some(Verdict {
            bound,
            label,
            headline,
            advice,
            device_cpu: gpu && last.device_cpu,
            medians: [d, c, s, interval],
            frames: frames.len(),
        })
    }
}

/// What a verdict reads of its frames: the stages' medians (ms) and the last frame's setting.
#[derive(Clone, Copy)]
struct Seen<'a> {
    last: &'a FrameRecord,
    d: f64,
    c: f64,
    s: f64,
    source: &'a str,
    gpu: bool,
    finer: Option<usize>,
    coarser: Option<usize>,
    /// What the other stages take of a frame's time (pipelined: distance and display share a
    /// thread).
    other: f64,
}

impl Seen<'_> {
    /// Label, headline and advice of a cast-bound stream.
    fn cast_bound(self) -> (String, String, String) {
        let Seen {
            last,
            d,
            c,
            s,
            source,
            gpu,
            finer,
            coarser,
            other,
        } = self;
        let label = "cast-bound".to_string();
        // The `tiles` source's starts are rasterized in the cast jobs: their share of
        // the casters' busy time.
        let busy: f64 = last.workers.iter().map(|w| w.busy_ms).sum();
        let share = if busy > 0.0 {
            last.tile_starts_ms / busy
        } else {
            0.0
        };
        let headline = if source == "none" {
            format!(
                "{label}: cast {} ({} has no distance stage), display {}",
                ms(c),
                last.method,
                ms(s)
            )
        } else if source == "tiles" {
            format!(
                "{label}: cast {}, the tiles source's starts {:.0}% of it (rasterized in the cast jobs), display {}",
                ms(c),
                100.0 * share,
                ms(s)
            )
        } else {
            format!(
                "{label}: cast {} vs distance {} + display {}",
                ms(c),
                ms(d),
                ms(s)
            )
        };
        let advice = if source == "none" {
            format!(
                "{} reads no distance buffer: raster or hybrid would start rays at the bounding mesh",
                last.method
            )
        } else if source == "tiles" {
            match (finer, coarser) {
                (_, Some(l)) if share >= 0.4 => format!(
                    "the starts take {:.0}% of the casters' time: a coarser bounding level ({l}) rasterizes fewer triangles",
                    100.0 * share
                ),
                (Some(l), _) => format!(
                    "the starts take {:.0}% of the casters' time: a finer bounding level ({l}) shortens the rays",
                    100.0 * share
                ),
                _ => "the bounding level is at its end: more casting threads, a cheaper profile or method".to_string(),
            }
        } else {
            let room = if other > 0.0 {
                c / other
            } else {
                f64::INFINITY
            };
            let what = if gpu {
                "the GPU module"
            } else {
                "the distance stage"
            };
            let tri = if last.triangles > 0 {
                format!(" than its {} triangles", count(last.triangles))
            } else {
                String::new()
            };
            match finer {
                Some(l) => format!(
                    "{what} could take {}x more work{tri}: a finer bounding level ({l}) shortens the rays",
                    ratio(room)
                ),
                None => "already the finest bounding level: more casting threads, a cheaper profile or method".to_string(),
            }
        };
        (label, headline, advice)
    }

    /// Label, headline and advice of a distance-bound stream.
    fn distance_bound(self) -> (String, String, String) {
        let Seen {
            last,
            d,
            c,
            s,
            source,
            gpu,
            coarser,
            ..
        } = self;
        let label = if gpu {
            "distance-bound (GPU)".to_string()
        } else {
            format!("distance-bound ({source} source)")
        };
        let headline = format!(
            "{label}: distance {} vs cast {}{}",
            ms(d),
            ms(c),
            if s > 0.05 {
                format!(" (display {})", ms(s))
            } else {
                String::new()
            }
        );
        let room = if c > 0.0 { (d + s) / c } else { f64::INFINITY };
        let tri = if last.triangles > 0 {
            format!(" ({} triangles now)", count(last.triangles))
        } else {
            String::new()
        };
        let more = if source == "cpu" {
            ", or --distance-threads"
        } else {
            ""
        };
        let advice = match coarser {
            Some(l) => format!(
                "the casters could take {}x more work: a coarser bounding level ({l}) gives the distance stage less{tri}{more}",
                ratio(room)
            ),
            None => format!("already the coarsest bounding level{more}"),
        };
        (label, headline, advice)
    }

    /// Label, headline and advice of a display-bound stream.
    fn display_bound(self) -> (String, String, String) {
        let Seen { d, c, s, .. } = self;
        let label = "display-bound".to_string();
        let headline = format!(
            "{label}: display {} vs cast {}, distance {}",
            ms(s),
            ms(c),
            ms(d)
        );
        let advice = "showing the frame is the limit: vsync, the window's size, or the CPU blit (--cpu-blit)".to_string();
        (label, headline, advice)
    }
}

fn ratio(r: f64) -> String {
    if r.is_finite() {
        format!("{r:.1}")
    } else {
        "many".into()
    }
}

#[cfg(test)]
mod tests {
    use super::Verdict;
    use crate::synthetic::stream;
    use hc_pipeline::Stage;

    fn verdict(d: f64, c: f64, s: f64) -> Verdict {
        let frames = stream(20, d, c, s);
        let refs: Vec<_> = frames.iter().collect();
        Verdict::of(&refs, Some(8)).unwrap()
    }

    #[test]
    fn cast_bound_says_how_much_more_the_gpu_could_take() {
        let v = verdict(61.0, 88.0, 0.5);
        assert_eq!(v.bound, Stage::Cast);
        assert_eq!(
            v.headline,
            "cast-bound: cast 88.0 ms vs distance 61.0 ms + display 0.50 ms"
        );
        assert!(
            v.advice
                .starts_with("the GPU module could take 1.4x more work than its 120k triangles: a finer bounding level (3)"),
            "{}",
            v.advice
        );
    }

    #[test]
    fn the_tiles_source_is_judged_by_its_share_of_the_cast() {
        for (starts, want) in [
            (10.0, "a finer bounding level (3)"),
            (60.0, "a coarser bounding level (5)"),
        ] {
            let mut frames = stream(20, 0.01, 88.0, 0.5);
            for f in &mut frames {
                f.distance_source = "tiles".into();
                f.tile_starts_ms = starts;
                f.workers = vec![hc_pipeline::WorkerShare {
                    jobs: 10,
                    steals: 0,
                    busy_ms: 100.0,
                }];
            }
            let refs: Vec<_> = frames.iter().collect();
            let v = Verdict::of(&refs, Some(8)).unwrap();
            assert_eq!(v.bound, Stage::Cast);
            assert!(
                v.headline.contains(&format!("starts {starts:.0}% of it")),
                "{}",
                v.headline
            );
            assert!(v.advice.contains(want), "{}", v.advice);
        }
    }

    #[test]
    fn distance_bound_on_a_cpu_device_says_so() {
        let v = verdict(95.0, 40.0, 1.0);
        assert_eq!(v.bound, Stage::Distance);
        assert_eq!(v.label, "distance-bound (GPU)");
        assert!(
            v.advice.contains("coarser bounding level (5)"),
            "{}",
            v.advice
        );
        assert!(v.advice.contains("is a CPU implementation"), "{}", v.advice);
        assert!(v.device_cpu);
    }

    #[test]
    fn display_bound_names_the_display() {
        let v = verdict(5.0, 20.0, 50.0);
        assert_eq!(v.bound, Stage::Display);
        assert_eq!(
            v.headline,
            "display-bound: display 50.0 ms vs cast 20.0 ms, distance 5.00 ms"
        );
    }
}
