//! `heightcast gen`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use hc_dem::{ImportOptions, StreamedImport};
use hc_gen::{
    BAND_ROWS, CELL_METRES, Kind, TerrainRows, Z_SCALE, write_png16_rows, write_raw_f32_rows,
};

#[derive(Args)]
pub(crate) struct GenArgs {
    /// Size in samples: N (square) or WIDTHxDEPTH.
    #[arg(long)]
    size: String,
    /// Random seed; the same seed and size give the same terrain everywhere.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// What to generate.
    #[arg(long, default_value = "fbm", value_parser = ["fbm", "ridged", "cliffs", "spikes", "flat", "terraces"])]
    kind: String,
    /// Output: .png (16-bit, decimetres), .f32 or .raw (little-endian f32, metres), or .hcf (a
    /// ready pack).
    #[arg(short, long)]
    output: PathBuf,
}

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let parse = |x: &str| -> Result<u32> {
        let v: u32 = x
            .trim()
            .parse()
            .with_context(|| format!("bad --size '{s}': expected N or WIDTHxDEPTH"))?;
        if v == 0 || v > 1 << 20 {
            bail!("bad --size '{s}': sides must be 1 to 1048576");
        }
        Ok(v)
    };
    match s.split_once(['x', 'X']) {
        Some((w, d)) => Ok((parse(w)?, parse(d)?)),
        None => {
            let n = parse(s)?;
            Ok((n, n))
        }
    }
}

pub(crate) fn run(a: &GenArgs) -> Result<()> {
    let (w, d) = parse_size(&a.size)?;
    let kind = Kind::from_name(&a.kind).with_context(|| format!("unknown --kind '{}'", a.kind))?;
    let ext = a
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if !matches!(ext.as_str(), "png" | "f32" | "raw" | "hcf") {
        bail!(
            "{}: output must end in .png, .f32, .raw or .hcf",
            a.output.display()
        );
    }
    crate::check_out_dir(&a.output, "")?;
    let t = Instant::now();
    let source = format!(
        "heightcast gen --kind {} --size {} --seed {}",
        a.kind, a.size, a.seed
    );
    // Rows a band at a time: memory does not grow with the size.
    let terrain = TerrainRows::new(kind, w, d, a.seed, source);
    let werr = || format!("{}: cannot write", a.output.display());
    let hint = match ext.as_str() {
        "png" => {
            let mut rows = terrain.restart();
            // A band computed at once, handed to the writer a row at a time.
            let (mut band, mut at, mut left) = (Vec::new(), 0usize, d);
            let wu = w as usize;
            write_png16_rows(&a.output, w, d, &mut |out| {
                if at == band.len() {
                    band.clear();
                    let n = BAND_ROWS.min(left);
                    rows.next_rows(n, &mut band);
                    left -= n;
                    at = 0;
                }
                out.extend_from_slice(&band[at..at + wu]);
                at += wu;
            })
            .with_context(werr)?;
            format!(
                "heights in decimetres: heightcast prep {} --cell {CELL_METRES} --z-scale {Z_SCALE} -o PACK",
                a.output.display()
            )
        }
        "f32" | "raw" => {
            let mut rows = terrain.restart();
            let band = BAND_ROWS;
            let mut left = d;
            write_raw_f32_rows(
                &a.output,
                d.div_ceil(band) as usize,
                Z_SCALE as f32,
                &mut |out| {
                    let n = band.min(left);
                    rows.next_rows(n, out);
                    left -= n;
                },
            )
            .with_context(werr)?;
            format!(
                "metres: heightcast prep {} --raw {w}x{d}:f32 --cell {CELL_METRES} -o PACK",
                a.output.display()
            )
        }
        _ => {
            // The pack `prep` makes of the PNG, streamed straight from the generator.
            let opts = hc_prep::PrepOptions {
                import: ImportOptions {
                    cell: Some(CELL_METRES),
                    z_scale: Z_SCALE,
                    ..ImportOptions::default()
                },
                ..hc_prep::PrepOptions::default()
            };
            let budget = hc_bench::mem::default_budget();
            let open = |_: &std::path::Path,
                        _: &ImportOptions|
             -> hc_field::Result<Box<dyn hc_dem::RowReader>> {
                Ok(Box::new(terrain.restart()))
            };
            let started = Instant::now();
            let import = StreamedImport::open_with(&a.output, &opts.import, budget, &open)?;
            hc_prep::prepare_from(import, started, &a.output, &opts, budget, None)?;
            "a ready pack".to_string()
        }
    };
    println!(
        "generated {} {w} x {d} (seed {}) into {} in {:.2} s; {hint}",
        a.kind,
        a.seed,
        a.output.display(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
