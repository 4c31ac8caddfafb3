//! The run's outputs: `results.json`, one CSV per table, PNG plots, `report.md` embedding
//! them, and the summary printed at the end.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;

use super::plot::{self, Point, Series};
use super::stop::{Section, Sections};
use super::{Plan, Results};

fn write_text(path: &Path, text: &str) -> Result<()> {
    hc_field::write_atomically(path, |f| std::io::Write::write_all(f, text.as_bytes()))
        .with_context(|| format!("{}: cannot write", path.display()))
}

/// A CSV of rows (their fields, in order, as columns; lists joined with `;`).
fn csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<()> {
    let mut out = String::new();
    for (i, row) in rows.iter().enumerate() {
        let serde_json::Value::Object(map) = serde_json::to_value(row)? else {
            continue;
        };
        if i == 0 {
            let head: Vec<&str> = map.keys().map(String::as_str).collect();
            out += &head.join(",");
            out.push('\n');
        }
        let cell = |v: &serde_json::Value| -> String {
            let s = match v {
                serde_json::Value::Null => String::new(),
                serde_json::Value::String(s) => s.clone(),
                serde_json::Value::Array(a) => a
                    .iter()
                    .map(|x| x.to_string().trim_matches('"').to_string())
                    .collect::<Vec<_>>()
                    .join(";"),
                other => other.to_string(),
            };
            if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s
            }
        };
        out += &map.values().map(cell).collect::<Vec<_>>().join(",");
        out.push('\n');
    }
    write_text(path, &out)
}

/// Every file a run writes into its directory: `results.json` and `report.md` (rewritten as
/// each section finishes), then each section's tables and plots.
const OUTPUTS: [&str; 23] = [
    "results.json",
    "report.md",
    "prep.csv",
    "prep.png",
    "methods.csv",
    "targets.csv",
    "methods_cast.png",
    "methods_pipelined.png",
    "gpu_levels.csv",
    "gpu_precision.csv",
    "gpu_levels.png",
    "accuracy.csv",
    "accuracy_texture.csv",
    "accuracy_pareto.png",
    "accuracy_texture.png",
    "memory.csv",
    "memory_fit.csv",
    "memory.png",
    "scenes.csv",
    "bounds.csv",
    "auto.csv",
    "frames.csv",
    "scale.csv",
];

/// Removes an earlier run's outputs from `dir`, so that a section this run does not finish
/// cannot pass for one of its own.
pub(crate) fn remove_outputs(dir: &Path) -> Result<()> {
    for name in OUTPUTS {
        let p = dir.join(name);
        match std::fs::remove_file(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(e).with_context(|| {
                    format!("{}: cannot remove an earlier run's output", p.display())
                });
            }
        }
    }
    Ok(())
}

/// Writes the output files of every finished section, `results.json` and `report.md`.
pub(crate) fn write(plan: &Plan, r: &Results) -> Result<()> {
    let dir = &plan.out;
    if let Some(prep) = &r.prep {
        csv(&dir.join("prep.csv"), prep)?;
    }
    if let Some(m) = &r.methods {
        csv(&dir.join("methods.csv"), m)?;
        csv(&dir.join("targets.csv"), &r.targets)?;
    }
    if let Some(g) = &r.gpu {
        csv(&dir.join("gpu_levels.csv"), &g.levels)?;
        csv(&dir.join("gpu_precision.csv"), &g.precision)?;
    }
    if let Some(a) = &r.accuracy {
        csv(&dir.join("accuracy.csv"), &a.rows)?;
        if let Some(t) = &a.texture {
            csv(&dir.join("accuracy_texture.csv"), &t.rows)?;
        }
    }
    if let Some(m) = &r.memory {
        csv(&dir.join("memory.csv"), &m.rows)?;
        csv(&dir.join("memory_fit.csv"), &m.fits)?;
    }
    if let Some(sc) = &r.scenes {
        csv(&dir.join("scenes.csv"), &sc.rows)?;
    }
    if let Some(b) = &r.bounds {
        csv(&dir.join("bounds.csv"), &b.rows)?;
    }
    if let Some(a) = &r.auto {
        csv(&dir.join("auto.csv"), &a.rows)?;
    }
    if let Some(f) = &r.frames {
        csv(&dir.join("frames.csv"), &f.rows)?;
    }
    if let Some(sc) = &r.scale {
        csv(&dir.join("scale.csv"), sc)?;
    }
    plots(plan, r)?;
    write_text(&dir.join("report.md"), &markdown(plan, r))?;
    // Last: a results.json naming a section means its files are all there.
    let json = serde_json::to_string_pretty(r)? + "\n";
    write_text(&dir.join("results.json"), &json)
}

fn by_method(
    rows: &[super::methods::MethodRow],
    y: impl Fn(&super::methods::MethodRow) -> f64,
) -> Vec<Series> {
    super::methods::METHODS
        .iter()
        .map(|m| Series {
            name: m.name().to_string(),
            points: rows
                .iter()
                .filter(|x| x.kind == "generated" && x.method == m.name())
                .map(|x| ((u64::from(x.width) * u64::from(x.depth)) as f64, y(x)))
                .collect(),
        })
        .collect()
}

/// The accuracy rows as points of a Pareto plot (frame time, PSNR).
fn points(rows: &[super::accuracy::AccuracyRow]) -> Vec<Point> {
    rows.iter()
        .map(|a| Point {
            label: a.label.clone(),
            x: a.frame_ms,
            y: a.psnr_db,
            front: a.pareto,
            preset: a.preset,
        })
        .collect()
}

fn plots(plan: &Plan, r: &Results) -> Result<()> {
    let dir = &plan.out;
    let (w, h) = plan.image;
    if let Some(rows) = &r.methods {
        plot::loglog(
            &dir.join("methods_cast.png"),
            &format!("Casting, {w}x{h}, {} threads (frames/s)", plan.threads),
            "samples in the field",
            "frames per second (casting only)",
            &by_method(rows, |x| x.cast_fps),
            None,
        )?;
        plot::loglog(
            &dir.join("methods_pipelined.png"),
            &format!("End to end, pipelined, {w}x{h}, {} threads", plan.threads),
            "samples in the field",
            "frames per second (pipelined)",
            &by_method(rows, |x| x.pipelined_fps),
            None,
        )?;
    }
    if let Some(gpu) = &r.gpu
        && !gpu.levels.is_empty()
    {
        let g = &gpu.levels;
        let s = |name: &str, f: fn(&super::gpu::GpuRow) -> f64| Series {
            name: name.into(),
            points: g.iter().map(|x| (x.triangles as f64, f(x))).collect(),
        };
        plot::loglog(
            &dir.join("gpu_levels.png"),
            &format!("Distance stage by bounding-mesh size, {w}x{h}"),
            "triangles in the bounding mesh",
            "ms per frame",
            &[
                s("two-pass (default)", |x| x.two_pass_ms),
                s("single-pass (6.3.3)", |x| x.single_pass_ms),
                s("cpu source", |x| x.cpu_ms),
                s("raster casting after it", |x| x.raster_cast_ms),
                s("readback", |x| x.readback_ms),
            ],
            None,
        )?;
    }
    let empty = super::accuracy::AccuracySection::default();
    let accuracy = r.accuracy.as_ref().unwrap_or(&empty);
    if !accuracy.rows.is_empty() {
        let pts = points(&accuracy.rows);
        plot::pareto(
            &dir.join("accuracy_pareto.png"),
            &format!("Accuracy against time, {} at {w}x{h}", accuracy.terrain),
            "frame time, ms (distance + cast, sequential)",
            "PSNR against the 2x2 supersampled reference, dB",
            &pts,
        )?;
    }
    if let Some(t) = &accuracy.texture {
        let pts = points(&t.rows);
        plot::pareto(
            &dir.join("accuracy_texture.png"),
            &format!(
                "Textured: mip bias against time, {} at {w}x{h}",
                accuracy.terrain
            ),
            "frame time, ms (distance + cast, sequential)",
            "PSNR against the 2x2 supersampled textured reference, dB",
            &pts,
        )?;
    }
    if let Some(memory) = &r.memory {
        memory_plot(dir, memory)?;
    }
    if let Some(rows) = &r.prep {
        prep_plot(dir, rows)?;
    }
    Ok(())
}

fn memory_plot(dir: &Path, memory: &super::memory::MemorySection) -> Result<()> {
    let mem = &memory.rows;
    let ms = |name: &str, f: fn(&super::memory::MemoryRow) -> u64| Series {
        name: name.into(),
        points: mem
            .iter()
            .filter(|x| x.kind == "generated")
            .map(|x| (x.samples as f64, f(x) as f64))
            .collect(),
    };
    plot::loglog(
        &dir.join("memory.png"),
        "Resident bytes by method and field size",
        "samples in the field",
        "bytes",
        &[
            ms("naive / coherence", |x| x.naive),
            ms("quadtree", |x| x.quadtree),
            ms("raster", |x| x.raster),
            ms("hybrid", |x| x.hybrid),
            ms("bounding mesh on the device", |x| x.mesh_device),
            ms("triangle mesh, computed (Embree-style)", |x| {
                x.triangle_mesh
            }),
            ms("GPU max-mipmap, computed", |x| x.gpu_max_mipmap),
        ],
        Some((memory.machine_bytes as f64, "this machine's memory")),
    )
}

fn prep_plot(dir: &Path, rows: &[super::prep::PrepRow]) -> Result<()> {
    let prep = |name: &str, f: fn(&super::prep::PrepRow) -> f64| Series {
        name: name.into(),
        points: rows
            .iter()
            .filter(|x| x.kind == "generated")
            .map(|x| (x.samples as f64, f(x)))
            .collect(),
    };
    plot::loglog(
        &dir.join("prep.png"),
        "Preprocessing (import, pyramid, mipmap, pack)",
        "samples in the field",
        "million samples per second; peak bytes per sample",
        &[
            prep("throughput, Msamples/s", |x| x.msamples_per_s),
            prep("peak memory, bytes/sample", |x| {
                x.peak_bytes_per_sample.unwrap_or(0.0)
            }),
        ],
        None,
    )
}

pub(crate) fn table(out: &mut String, head: &[&str], rows: impl IntoIterator<Item = Vec<String>>) {
    let _ = writeln!(out, "| {} |", head.join(" | "));
    let _ = writeln!(
        out,
        "|{}|",
        head.iter().map(|_| "---").collect::<Vec<_>>().join("|")
    );
    for r in rows {
        let _ = writeln!(out, "| {} |", r.join(" | "));
    }
    out.push('\n');
}

pub(crate) fn f1(v: f64) -> String {
    format!("{v:.1}")
}

pub(crate) fn f2(v: f64) -> String {
    format!("{v:.2}")
}

fn markdown(plan: &Plan, r: &Results) -> String {
    let mut o = String::new();
    let (w, h) = plan.image;
    let _ = writeln!(
        o,
        "# heightcast bench{}\n",
        if plan.quick { " (quick)" } else { "" }
    );
    let _ = writeln!(o, "- Machine: {}", r.machine.line());
    let _ = writeln!(
        o,
        "- Run: `{}`; {w}x{h}, {} casting threads, {} frames a run along `{}`, {} rounds, distance source `{}`; {:.0} s in all.\n",
        r.config.command,
        plan.threads,
        plan.frames,
        r.config.path,
        plan.rounds,
        r.config.distance_source,
        r.elapsed_s
    );
    if !r.sections.pending.is_empty() {
        let _ = writeln!(
            o,
            "**Incomplete:** {} had not finished when this was written (the run was stopped, or is still running).\n",
            Sections::names(&r.sections.pending)
        );
    }
    if !r.sections.not_selected.is_empty() {
        let _ = writeln!(
            o,
            "Not selected (`--sections`): {}.\n",
            Sections::names(&r.sections.not_selected)
        );
    }
    for n in &r.notices {
        let _ = writeln!(o, "- Notice: {n}");
    }
    if !r.notices.is_empty() {
        o.push('\n');
    }
    o += "Medians throughout; the first frame of a run is left out of its medians when a run has three or more. Casting times come from sequential runs (the stages one after the other), frames per second from pipelined runs.\n\n";

    o += "## Targets (issue 6)\n\n";
    if r.methods.is_none() {
        absent(&mut o, r, Section::Methods);
    }
    table(
        &mut o,
        &["what", "goal", "measured", "met"],
        r.targets.iter().map(|t| {
            vec![
                t.what.clone(),
                t.goal.clone(),
                t.measured.clone(),
                match t.met {
                    Some(true) => "yes".into(),
                    Some(false) => "**no**".into(),
                    None => "not judged".into(),
                },
            ]
        }),
    );

    o += &crate::methods::markdown(r);
    o += &crate::gpu::markdown(plan, r);
    o += &crate::accuracy::markdown(plan, r);
    o += &crate::memory::markdown(r);
    o += &crate::scene::markdown(r);
    o += &crate::bounds::markdown(r);
    o += &crate::auto::markdown(r);
    o += &crate::frames::markdown(r);
    o += &crate::scale::markdown(r);
    o += &crate::prep::markdown(r);
    o
}

/// The line for a section the report does not have.
pub(crate) fn absent(o: &mut String, r: &Results, s: Section) {
    let _ = if r.sections.not_selected.contains(&s) {
        writeln!(
            o,
            "Not run: `{}` was not selected (`--sections`).\n",
            s.name()
        )
    } else {
        writeln!(
            o,
            "Not finished when this report was written: the run was stopped (or is still running) before the `{}` section ended.\n",
            s.name()
        )
    };
}

/// The summary printed at the end of a run.
pub(crate) fn print_summary(plan: &Plan, r: &Results) {
    println!(
        "heightcast bench: {:.0} s on {}",
        r.elapsed_s,
        r.machine.line()
    );
    if let (Some(&side), Some(methods)) = (plan.sizes.iter().max(), &r.methods) {
        println!(
            "methods on fbm {side} ({}x{}, {} threads):",
            plan.image.0, plan.image.1, plan.threads
        );
        for m in methods
            .iter()
            .filter(|m| m.kind == "generated" && m.width == side)
        {
            println!(
                "  {:<10} cast {:8.1} ms ({:6.2} fps; distances only {:8.1} ms)  pipelined {:6.2} fps  {:6.1} cells/ray",
                m.method,
                m.cast_ms,
                m.cast_fps,
                m.distance_only_ms,
                m.pipelined_fps,
                m.cells_per_ray
            );
        }
    }
    if let Some(l) = r.gpu.as_ref().and_then(|g| g.stops_bounding_at_level) {
        println!("GPU module: stops bounding the frame at level {l}");
    }
    for s in r.scenes.iter().flat_map(|s| &s.rows) {
        println!(
            "  scene {:>3} copies {:<8} {:>5} {:<8} {:6.2} nodes/ray  cast {:7.1} ms  distance {:6.1} ms  pipelined {:5.2} fps",
            s.copies,
            s.proxies,
            s.budget,
            s.from,
            s.nodes_per_ray,
            s.cast_ms,
            s.distance_ms,
            s.pipelined_fps
        );
    }
    for t in &r.targets {
        println!(
            "  target {}: {} -> {} [{}]",
            t.what,
            t.goal,
            t.measured,
            match t.met {
                Some(true) => "met",
                Some(false) => "MISSED",
                None => "not judged",
            }
        );
    }
    println!(
        "wrote {}/{{results.json, report.md, *.csv, *.png}}",
        plan.out.display()
    );
}
