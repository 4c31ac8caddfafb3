//! `heightcast gen`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use hc_field::{DEFAULT_TILE_SHIFT, Grid, HeightField, Quant};
use hc_gen::{CELL_METRES, Kind, Z_SCALE, generate, write_png16, write_raw_f32};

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
    let terrain = generate(kind, w, d, a.seed);
    let gen_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let werr = || format!("{}: cannot write", a.output.display());
    let hint = match ext.as_str() {
        "png" => {
            write_png16(&a.output, w, d, &terrain.decimetres).with_context(werr)?;
            format!(
                "heights in decimetres: heightcast prep {} --cell {CELL_METRES} --z-scale {Z_SCALE} -o PACK",
                a.output.display()
            )
        }
        "f32" | "raw" => {
            write_raw_f32(&a.output, &terrain.decimetres, Z_SCALE as f32).with_context(werr)?;
            format!(
                "metres: heightcast prep {} --raw {w}x{d}:f32 --cell {CELL_METRES} -o PACK",
                a.output.display()
            )
        }
        _ => {
            let quant = Quant {
                scale: Z_SCALE as f32,
                offset: 0.0,
            };
            let grid =
                Grid::from_row_major_vec(w, d, terrain.decimetres, quant, DEFAULT_TILE_SHIFT);
            let field = HeightField::new(grid, CELL_METRES);
            let source = format!(
                "heightcast gen --kind {} --size {} --seed {}",
                a.kind, a.size, a.seed
            );
            hc_prep::build_and_write(
                &field,
                None,
                &hc_prep::Bake::default(),
                source,
                &a.output,
                true,
            )?;
            "a ready pack".to_string()
        }
    };
    println!(
        "generated {} {w} x {d} (seed {}) in {gen_s:.2} s, wrote {} in {:.2} s; {hint}",
        a.kind,
        a.seed,
        a.output.display(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
