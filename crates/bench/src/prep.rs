//! Section 1, preprocessing: every terrain of the run goes through `prep` (the code
//! `heightcast prep` runs): import, max pyramid, cell mipmap, pack. Generated terrains are
//! written first as raw 16-bit samples (not timed as preprocessing), so that the import is
//! measured as a user's would be. Peak memory is the process's high-water mark during the
//! step, above what it held before (Linux: `/proc/self/clear_refs` resets the mark).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use hc_dem::{ImportOptions, RawSpec, RawType};
use serde::Serialize;

use super::{Plan, Progress};

use crate::Results;
use crate::mem::bytes;
use crate::report::{absent, f1, f2, table};
use crate::stop::Section;

/// A terrain of the run: generated or real.
#[derive(Clone, Debug)]
pub(crate) struct TerrainSpec {
    pub name: String,
    /// `generated` or `real`.
    pub kind: &'static str,
    /// Side of a generated terrain.
    pub side: Option<u32>,
    /// A real DEM's file and its import options.
    pub input: Option<(PathBuf, ImportOptions)>,
}

impl TerrainSpec {
    /// The name of its files under `DIR/packs` (`fbm_1024.hcf`, ...).
    pub(crate) fn file_stem(&self) -> String {
        self.name.replace(' ', "_").to_ascii_lowercase()
    }
}

/// A pack written by this section.
#[derive(Clone, Debug)]
pub(crate) struct PackInfo {
    pub name: String,
    pub kind: &'static str,
    pub path: PathBuf,
    pub width: u32,
    pub depth: u32,
}

impl PackInfo {
    /// Samples.
    pub(crate) fn samples(&self) -> u64 {
        u64::from(self.width) * u64::from(self.depth)
    }
}

/// One row of `prep.csv`.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct PrepRow {
    pub terrain: String,
    pub kind: &'static str,
    pub width: u32,
    pub depth: u32,
    pub samples: u64,
    /// Generating the synthetic terrain and writing it raw (not preprocessing).
    pub generate_s: Option<f64>,
    pub import_s: f64,
    pub pyramid_s: f64,
    pub mipmap_s: f64,
    pub write_s: f64,
    pub total_s: f64,
    pub msamples_per_s: f64,
    /// High-water mark of resident memory during prep, above the process's before it.
    pub peak_bytes: Option<u64>,
    pub peak_bytes_per_sample: Option<f64>,
    pub pack_bytes: u64,
}

/// The run's terrains: a generated fBm terrain per size, then the bundled real DEMs.
pub(crate) fn terrain_specs(plan: &Plan) -> Vec<TerrainSpec> {
    let mut v: Vec<TerrainSpec> = plan
        .sizes
        .iter()
        .map(|&s| TerrainSpec {
            name: format!("fbm {s}"),
            kind: "generated",
            side: Some(s),
            input: None,
        })
        .collect();
    v.push(TerrainSpec {
        name: "Puget Sound 1k".into(),
        kind: "real",
        side: None,
        input: Some((
            plan.data.join("ps_height_1k.png"),
            ImportOptions {
                cell: Some(160.0),
                z_scale: 0.1,
                ..ImportOptions::default()
            },
        )),
    });
    v.push(TerrainSpec {
        name: "Half Dome".into(),
        kind: "real",
        side: None,
        input: Some((
            plan.data.join("half_dome_ned.asc"),
            ImportOptions::default(),
        )),
    });
    v
}

/// Progress steps of this section.
pub(crate) fn steps(terrains: &[TerrainSpec]) -> u64 {
    terrains.len() as u64
}

fn secs(report: &hc_prep::PrepReport, name: &str) -> f64 {
    report
        .stages
        .iter()
        .filter(|(n, _)| *n == name)
        .map(|(_, d)| d.as_secs_f64())
        .sum()
}

/// Preprocesses every terrain into `DIR/packs/`.
pub(crate) fn run(
    plan: &Plan,
    terrains: &[TerrainSpec],
    progress: &Progress,
) -> Result<(Vec<PrepRow>, Vec<PackInfo>)> {
    let dir = plan.out.join("packs");
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut rows = Vec::new();
    let mut packs = Vec::new();
    for t in terrains {
        progress.step(format!("prep {}", t.name));
        let file = t.file_stem();
        let pack_path = dir.join(format!("{file}.hcf"));
        let (input, opts, generate_s, raw) = match (&t.side, &t.input) {
            (Some(side), _) => {
                let g = Instant::now();
                let raw = dir.join(format!("{file}.u16"));
                write_raw_u16(&raw, *side)?;
                let opts = ImportOptions {
                    raw: Some(RawSpec {
                        width: u64::from(*side),
                        depth: u64::from(*side),
                        ty: RawType::U16,
                        header: 0,
                    }),
                    cell: Some(hc_gen::CELL_METRES),
                    z_scale: hc_gen::Z_SCALE,
                    ..ImportOptions::default()
                };
                (
                    raw.clone(),
                    opts,
                    Some(g.elapsed().as_secs_f64()),
                    Some(raw),
                )
            }
            (None, Some((p, o))) => (p.clone(), o.clone(), None, None),
            (None, None) => unreachable!("a terrain is generated or read"),
        };
        let before = crate::mem::rss();
        let peak_ok = crate::mem::reset_peak();
        let start = Instant::now();
        let report = hc_prep::prepare_streamed(
            &input,
            &pack_path,
            &hc_prep::PrepOptions {
                import: opts,
                ..hc_prep::PrepOptions::default()
            },
            crate::mem::default_budget(),
            None,
        )
        .with_context(|| format!("bench: preprocessing {}", t.name))?;
        let total_s = start.elapsed().as_secs_f64();
        let after = crate::mem::rss();
        if let Some(raw) = raw {
            let _ = std::fs::remove_file(raw);
        }
        let peak_bytes = match (before, after, peak_ok) {
            (Some((rss0, _)), Some((_, hwm)), true) => Some(hwm.saturating_sub(rss0)),
            _ => None,
        };
        let pack = hc_field::Pack::open(&pack_path)?;
        let (width, depth) = (pack.field().width(), pack.field().depth());
        let samples = u64::from(width) * u64::from(depth);
        rows.push(PrepRow {
            terrain: t.name.clone(),
            kind: t.kind,
            width,
            depth,
            samples,
            generate_s,
            // The streamed prep reads the DEM in its scan and while writing the heights.
            import_s: secs(&report, "scan") + secs(&report, "heights"),
            pyramid_s: secs(&report, "pyramid"),
            mipmap_s: secs(&report, "mipmap"),
            write_s: secs(&report, "finish"),
            total_s,
            msamples_per_s: samples as f64 / total_s.max(1e-9) * 1e-6,
            peak_bytes,
            peak_bytes_per_sample: peak_bytes.map(|b| b as f64 / samples as f64),
            pack_bytes: report.pack_bytes,
        });
        packs.push(PackInfo {
            name: t.name.clone(),
            kind: t.kind,
            path: pack_path,
            width,
            depth,
        });
        progress.done();
    }
    Ok((rows, packs))
}

/// Generates the `side x side` fBm terrain a band at a time into raw 16-bit samples.
fn write_raw_u16(path: &Path, side: u32) -> Result<()> {
    use std::io::Write;
    let f =
        std::fs::File::create(path).with_context(|| format!("{}: cannot write", path.display()))?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
    let mut rows = hc_gen::TerrainRows::new(hc_gen::Kind::Fbm, side, side, 1, String::new());
    let mut band = Vec::new();
    let mut r = 0;
    while r < side {
        let n = hc_gen::BAND_ROWS.min(side - r);
        band.clear();
        rows.next_rows(n, &mut band);
        let bytes: Vec<u8> = band.iter().flat_map(|v| v.to_le_bytes()).collect();
        w.write_all(&bytes)
            .with_context(|| format!("{}: cannot write", path.display()))?;
        r += n;
    }
    w.flush()
        .with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(())
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(r: &Results) -> String {
    let mut o = String::new();
    o += "## Preprocessing\n\n";
    if r.prep.is_none() {
        absent(&mut o, r, Section::Prep);
    }
    o += "![prep](prep.png)\n\nImport, pyramid, mipmap and pack of each terrain (generated terrains are first written as raw 16-bit samples, not timed). Peak memory is the process's resident high-water mark during the step above what it held before (freed heap handed back first); below a few MiB it is at the resolution of the kernel's counters.\n\n";
    table(
        &mut o,
        &[
            "terrain",
            "samples",
            "import s",
            "pyramid s",
            "mipmap s",
            "write s",
            "total s",
            "Msamples/s",
            "peak memory",
            "pack",
        ],
        r.prep.as_deref().unwrap_or_default().iter().map(|p| {
            vec![
                format!("{} ({}x{})", p.terrain, p.width, p.depth),
                p.samples.to_string(),
                f2(p.import_s),
                f2(p.pyramid_s),
                f2(p.mipmap_s),
                f2(p.write_s),
                f2(p.total_s),
                f1(p.msamples_per_s),
                p.peak_bytes.map_or("n/a".into(), bytes),
                bytes(p.pack_bytes),
            ]
        }),
    );
    o
}
