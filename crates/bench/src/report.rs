//! The run's outputs: `results.json`, one CSV per table, PNG plots, `report.md` embedding
//! them, and the summary printed at the end.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;

use super::plot::{self, Point, Series};
use super::stop::{Section, Sections};
use super::{Plan, Results};
use crate::mem::bytes;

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

pub(super) fn table(out: &mut String, head: &[&str], rows: impl IntoIterator<Item = Vec<String>>) {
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

pub(super) fn f1(v: f64) -> String {
    format!("{v:.1}")
}

pub(super) fn f2(v: f64) -> String {
    format!("{v:.2}")
}

fn accuracy_table(o: &mut String, rows: &[super::accuracy::AccuracyRow]) {
    table(
        o,
        &[
            "variant",
            "group",
            "frame ms",
            "cast ms",
            "distance ms",
            "hit/miss wrong",
            ">1% off",
            "median rel. error",
            "max rel. error",
            "PSNR dB",
            "PSNR vs 1-ray ref.",
            "front",
        ],
        rows.iter().map(|x| {
            vec![
                x.label.clone(),
                x.group.into(),
                f1(x.frame_ms),
                f1(x.cast_ms),
                f1(x.distance_ms),
                x.hit_miss_wrong.to_string(),
                x.far_off.to_string(),
                format!("{:.2e}", x.median_rel_error),
                format!("{:.2e}", x.max_rel_error),
                f1(x.psnr_db),
                f1(x.psnr_one_db),
                if x.pareto { "yes" } else { "" }.into(),
            ]
        }),
    );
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

    o += "## Methods (paper Figure 12)\n\n";
    let methods = r.methods.as_deref().unwrap_or_default();
    if r.methods.is_some() {
        o += "![casting](methods_cast.png)\n\n![pipelined](methods_pipelined.png)\n\n";
    } else {
        absent(&mut o, r, Section::Methods);
    }
    table(
        &mut o,
        &[
            "terrain",
            "method",
            "level",
            "source",
            "cast ms",
            "cast fps",
            "distances only, cast ms",
            "distance ms",
            "pipelined fps",
            "cells/ray",
            "terrain",
        ],
        methods.iter().map(|m| {
            vec![
                format!("{} ({}x{})", m.terrain, m.width, m.depth),
                m.method.into(),
                m.level.to_string(),
                m.source.into(),
                f1(m.cast_ms),
                f2(m.cast_fps),
                f1(m.distance_only_ms),
                f1(m.distance_ms),
                f2(m.pipelined_fps),
                f1(m.cells_per_ray),
                format!("{:.0}%", 100.0 * m.terrain_fraction),
            ]
        }),
    );

    o += "## The GPU module (paper Tables 2 and 3)\n\n";
    if let Some(gpu) = &r.gpu {
        gpu_markdown(&mut o, plan, r, gpu);
    } else {
        absent(&mut o, r, Section::Gpu);
    }

    o += "## Accuracy against time\n\n";
    if r.accuracy.is_none() {
        absent(&mut o, r, Section::Accuracy);
    }
    if let Some(a) = r.accuracy.as_ref().filter(|a| !a.rows.is_empty()) {
        let _ = writeln!(
            o,
            "{} at {w}x{h}, the path's middle frame; {} of {} pixels hit in the reference ({:.0} ms a frame); the reference at one ray a pixel is {:.1} dB from the supersampled one (the ceiling without anti-aliasing).\n\n![pareto](accuracy_pareto.png)\n",
            a.terrain, a.reference_hits, a.pixels, a.reference_ms, a.reference_psnr_db
        );
        accuracy_table(&mut o, &a.rows);
        if let Some(t) = &a.texture {
            let _ = writeln!(
                o,
                "### Texture: mip bias and filtering\n\nThe same frame with the terrain draped in a generated {0}^2 colour texture ({1:.1} cells a texel; fine per-texel detail, so that filtering shows), against a textured reference sampled at mip level 0, 2x2 supersampled; the reference at one ray a pixel is {2:.1} dB from it.\n\n![texture](accuracy_texture.png)\n",
                t.texture_side, t.cells_per_texel, t.reference_psnr_db
            );
            accuracy_table(&mut o, &t.rows);
        }
    }

    o += "## Memory\n\n";
    if let Some(m) = &r.memory {
        memory_markdown(&mut o, m);
    } else {
        absent(&mut o, r, Section::Memory);
    }

    o += "## Scenes with objects (issue 14)\n\n";
    let no_scenes = super::scene::SceneSection::default();
    let scenes = r.scenes.as_ref().unwrap_or(&no_scenes);
    match &scenes.skipped {
        _ if r.scenes.is_none() => absent(&mut o, r, Section::Scenes),
        Some(why) => {
            let _ = writeln!(o, "Not run: {why}.\n");
        }
        None => {
            let _ = writeln!(
                o,
                "Herds of Spot (5,856 triangles a copy, scale 2500) scattered over {}, seen from `configs/puget_objects.toml`'s camera at {}x{} with normals, sky, fog and traced shadows, `raster` at level {}. Per ray (a primary ray cast into the field, as `render` counts them: the sky pixels whose ray misses the field's bound are not counted, though their BVH work is; those that meet no proxy and skip the BVH are): BVH nodes and triangle tests of the primary rays and the shadow rays' nodes; cast and distance-stage ms sequential, frames a second pipelined; medians over interleaved rounds. `from`: where the BVH search starts (`t-start`: the proxies' start in the distance buffer; `camera`: the eye).\n",
                scenes.terrain, scenes.image.0, scenes.image.1, scenes.level
            );
            table(
                &mut o,
                &[
                    "copies",
                    "triangles",
                    "proxies",
                    "budget (boxes)",
                    "from",
                    "object px",
                    "nodes/ray",
                    "tests/ray",
                    "shadow nodes/ray",
                    "cast ms",
                    "distance ms",
                    "pipelined fps",
                    "source",
                ],
                scenes.rows.iter().map(|s| {
                    vec![
                        s.copies.to_string(),
                        s.triangles.to_string(),
                        s.proxies.into(),
                        format!("{} ({})", s.budget, s.boxes),
                        s.from.into(),
                        s.object_pixels.to_string(),
                        f2(s.nodes_per_ray),
                        f2(s.tests_per_ray),
                        f2(s.shadow_nodes_per_ray),
                        f1(s.cast_ms),
                        f1(s.distance_ms),
                        f2(s.pipelined_fps),
                        s.source.into(),
                    ]
                }),
            );
        }
    }

    o += "## Bounding volumes at equal triangle budgets (issue 15)\n\n";
    let no_bounds = super::bounds::BoundsSection::default();
    let bounds = r.bounds.as_ref().unwrap_or(&no_bounds);
    match &bounds.skipped {
        _ if r.bounds.is_none() => absent(&mut o, r, Section::Bounds),
        Some(why) => {
            let _ = writeln!(o, "Not run: {why}.\n");
        }
        None => {
            let build: Vec<String> = bounds
                .tin_build_s
                .iter()
                .map(|s| format!("{s:.1}"))
                .collect();
            let _ = writeln!(
                o,
                "{}, the benchmark path at {}x{}, `raster`: each pyramid level against a conservative TIN built to the same triangle budget (the level's surface) and against view-dependent chunks at the threshold step whose frames draw, on average along the path, nearest that many triangles (the triangles column counts the mesh the device draws, skirts, walls and floor included; for the chunks, the mean over 8 frames of the path). Mean gap: the mean of `t_hit - t_start` over the pixels that hit (the `cpu` source's starts, `quadtree`'s hits, 4 frames at 200x150). Cast and distance ms sequential, frames a second pipelined, on the `{}` source; medians over interleaved rounds. Building the TINs took {} s.\n",
                bounds.terrain,
                bounds.image.0,
                bounds.image.1,
                bounds.source,
                build.join(", ")
            );
            table(
                &mut o,
                &[
                    "volume",
                    "budget of level",
                    "triangles",
                    "mean gap",
                    "cells/ray",
                    "cast ms",
                    "distance ms",
                    "pipelined fps",
                ],
                bounds.rows.iter().map(|b| {
                    vec![
                        format!("{} {}", b.kind, b.level),
                        b.budget_level.to_string(),
                        b.triangles.to_string(),
                        f1(b.mean_gap),
                        f1(b.cells_per_ray),
                        f1(b.cast_ms),
                        f1(b.distance_ms),
                        f2(b.fps),
                    ]
                }),
            );
        }
    }

    o += "## `--level auto` and the default configuration (issue 15)\n\n";
    let no_auto = super::auto::AutoSection::default();
    let auto = r.auto.as_ref().unwrap_or(&no_auto);
    match &auto.skipped {
        _ if r.auto.is_none() => absent(&mut o, r, Section::Auto),
        Some(why) => {
            let _ = writeln!(o, "Not run: {why}.\n");
        }
        None => {
            let _ = writeln!(
                o,
                "{}, {}x{}, {} frames a run, pipelined, on the `{}` source; medians over interleaved rounds. Fixed budgets are `hybrid` at each pyramid level and at every other chunk threshold step; the default is `hybrid` over the view-dependent chunks with `--level auto`; the best exact method is the fastest fixed budget or `quadtree` (no distance stage).\n",
                auto.terrain, auto.image.0, auto.image.1, auto.frames, auto.source
            );
            table(
                &mut o,
                &[
                    "path",
                    "best fixed",
                    "fps",
                    "auto / best fixed",
                    "auto over levels / best level",
                    "best exact",
                    "fps",
                    "default / best exact",
                ],
                auto.verdicts.iter().map(|v| {
                    vec![
                        v.path.clone(),
                        v.best_fixed.0.clone(),
                        f2(v.best_fixed.1),
                        f2(v.auto_ratio),
                        f2(v.auto_pyramid_ratio),
                        v.best_exact.0.clone(),
                        f2(v.best_exact.1),
                        f2(v.default_ratio),
                    ]
                }),
            );
            table(
                &mut o,
                &[
                    "path",
                    "configuration",
                    "fps",
                    "distance ms",
                    "cast ms",
                    "cells/ray",
                    "auto's frames",
                ],
                auto.rows.iter().map(|a| {
                    vec![
                        a.path.clone(),
                        a.config.clone(),
                        f2(a.fps),
                        f1(a.distance_ms),
                        f1(a.cast_ms),
                        f1(a.cells_per_ray),
                        a.auto.clone().unwrap_or_default(),
                    ]
                }),
            );
        }
    }

    o += "## Whole frames by distance source (issue 30)\n\n";
    match &r.frames {
        None => absent(&mut o, r, Section::Frames),
        Some(f) => f.markdown(&mut o),
    }

    o += "## Fields from the mapped pack, cold and warm (issue 16)\n\n";
    match &r.scale {
        None => absent(&mut o, r, Section::Scale),
        Some(rows) => {
            o += "Each generated terrain along the path, pipelined: cold (the pack dropped from the page cache before `Pack::open`, whose checksum pass over the bounds and the first frames then read it from the disk) and warm (run again at once), each without and with `--prefetch` (the pages the distance buffer's start cells fall in, asked for as soon as it is filled). Resident: the pack's bytes in memory (`mincore`) after the first and the last frame's distance stage. The distance stage is `--distance auto`'s (sources: the frames each served).\n\n";
            table(
                &mut o,
                &[
                    "terrain",
                    "pack",
                    "cache",
                    "prefetch",
                    "open ms",
                    "fps",
                    "first frame ms",
                    "frame ms",
                    "resident first",
                    "resident last",
                    "pages asked",
                    "sources",
                ],
                rows.iter().map(|x| {
                    vec![
                        x.terrain.clone(),
                        bytes(x.pack_bytes),
                        x.cache.to_string(),
                        if x.prefetch { "on" } else { "off" }.to_string(),
                        f1(x.open_ms),
                        f2(x.fps),
                        f1(x.first_frame_ms),
                        f1(x.frame_ms),
                        bytes(x.resident_first),
                        bytes(x.resident_last),
                        x.prefetch_pages.to_string(),
                        x.sources.clone(),
                    ]
                }),
            );
        }
    }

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

/// The line for a section the report does not have.
fn absent(o: &mut String, r: &Results, s: Section) {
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

fn gpu_markdown(o: &mut String, plan: &Plan, r: &Results, gpu: &super::gpu::GpuSection) {
    let (w, h) = plan.image;
    if let Some(why) = &gpu.skipped {
        let _ = writeln!(o, "Not measured: {why}.\n");
        return;
    }

    let _ = writeln!(
        o,
        "On {} at {w}x{h} ({}): distance-stage ms per frame by bounding level; the two-pass default's submit-to-fence time and the readback of the mapped buffer (Table 2: the display's download has no window to go to yet); `raster`'s casting after it.\n\n![gpu](gpu_levels.png)\n",
        gpu.terrain, r.machine.vulkan_device
    );
    table(
        o,
        &[
            "level",
            "triangles",
            "mesh bytes",
            "two-pass ms",
            "pass 2 on device / host ms",
            "fence ms",
            "readback ms",
            "single-pass ms",
            "cpu source ms",
            "raster cast ms",
            "bound by",
        ],
        gpu.levels.iter().map(|g| {
            vec![
                g.level.to_string(),
                g.triangles.to_string(),
                bytes(g.mesh_bytes as u64),
                f1(g.two_pass_ms),
                format!(
                    "{} / {} ({} by default)",
                    f1(g.pass2_device_ms),
                    f1(g.pass2_host_ms),
                    g.pass2_default
                ),
                f1(g.fence_ms),
                f2(g.readback_ms),
                f1(g.single_pass_ms),
                f1(g.cpu_ms),
                f1(g.raster_cast_ms),
                g.bottleneck.into(),
            ]
        }),
    );
    let _ = writeln!(
        o,
        "The GPU stage stops being the bottleneck at level {}.\n",
        gpu.stops_bounding_at_level
            .map_or("(none measured)".to_string(), |l| l.to_string())
    );
    let _ = writeln!(
        o,
        "### Depth precision\n\n{}, level {}, {} cameras; far = 4 x extent; how far before the exact entry into the bounding volume each starts the ray, and pixels past their true hit:\n",
        gpu.precision_terrain, gpu.precision_level, gpu.precision_cameras
    );
    table(
        o,
        &[
            "far/near",
            "mode",
            "pixels",
            "median early (m)",
            "max early (m)",
            "violations",
        ],
        gpu.precision.iter().map(|p| {
            vec![
                format!("{:.0e}", p.far_over_near),
                p.mode.into(),
                p.pixels.to_string(),
                f2(p.median_early_m),
                f1(p.max_early_m),
                p.violations.to_string(),
            ]
        }),
    );
}

fn memory_markdown(o: &mut String, memory: &super::memory::MemorySection) {
    *o += "![memory](memory.png)\n\n";
    table(
        o,
        &[
            "terrain",
            "heights",
            "pyramid",
            "mipmap",
            "mesh (device)",
            "naive",
            "quadtree",
            "raster",
            "hybrid",
            "triangle mesh*",
            "GPU max-mipmap*",
        ],
        memory.rows.iter().map(|m| {
            vec![
                format!("{} ({}x{})", m.terrain, m.width, m.depth),
                bytes(m.heights),
                bytes(m.pyramid),
                bytes(m.mipmap),
                bytes(m.mesh_device),
                bytes(m.naive),
                bytes(m.quadtree),
                bytes(m.raster),
                bytes(m.hybrid),
                bytes(m.triangle_mesh),
                bytes(m.gpu_max_mipmap),
            ]
        }),
    );
    let _ = writeln!(
        o,
        "\\* computed, not run: a triangulated terrain for a CPU ray tracer (12-byte vertices and two 32-bit triangles a sample, before its BVH), and f32 heights with their max mip chain on a GPU.\n\nLargest square field in this machine's {}:\n",
        bytes(memory.machine_bytes)
    );
    table(
        o,
        &["method", "bytes/sample", "largest side"],
        memory.fits.iter().map(|f| {
            vec![
                f.method.into(),
                f2(f.bytes_per_sample),
                format!("{}", f.largest_side),
            ]
        }),
    );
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
