//! `heightcast prep`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, ValueEnum};
use hc_dem::{ImportOptions, NoDataPolicy, RawSpec};
use hc_prep::{PrepOptions, TinLimit, prepare_streamed_tiles};

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum NoData {
    /// Fill voids from valid neighbours.
    Fill,
    /// Refuse inputs with voids.
    Reject,
}

#[derive(Args)]
pub(crate) struct PrepArgs {
    /// The DEM: .png (8/16-bit greyscale), .tif (u8/u16/i16/f32), .hgt (SRTM), .asc (ESRI
    /// ASCII grid), or any file with --raw. Several tiles make one mosaic, placed by their
    /// georeferencing (SRTM names, GeoTIFF tie points, ASCII grid corners).
    #[arg(required_unless_present = "list")]
    input: Vec<PathBuf>,
    /// A file listing the tiles of a mosaic, one a line: `path`, or `path col row` for tiles
    /// that record no place (PNG, raw); relative paths from the list's directory.
    #[arg(long, conflicts_with = "input")]
    list: Option<PathBuf>,
    /// The pack to write.
    #[arg(short, long)]
    output: PathBuf,
    /// A colour texture covering the same area (PNG, JPEG or TIFF).
    #[arg(long)]
    texture: Option<PathBuf>,
    /// Horizontal sample spacing in metres (overrides the file; keeps geographic grids as they are).
    #[arg(long)]
    cell: Option<f64>,
    /// Multiply every height by this (e.g. 0.1 for decimetre units).
    #[arg(long, default_value_t = 1.0)]
    z_scale: f64,
    /// Read raw little-endian samples: WIDTHxHEIGHT:f32|u16|i16[:HEADER_BYTES].
    #[arg(long)]
    raw: Option<RawSpec>,
    /// What to do with no-data samples (voids).
    #[arg(long, value_enum, default_value_t = NoData::Fill)]
    nodata: NoData,
    /// Treat NaN samples in float data as no-data (otherwise they are an error).
    #[arg(long)]
    nan_is_nodata: bool,
    /// Largest texture side kept; larger textures are reduced by whole mip levels.
    #[arg(long, default_value_t = hc_field::DEFAULT_MAX_TEXTURE_SIDE)]
    max_texture_side: u32,
    /// Sample tiles of 2^N x 2^N (0 = row-major); the default was chosen by benchmark.
    #[arg(long, default_value_t = hc_field::DEFAULT_TILE_SHIFT, value_parser = clap::value_parser!(u32).range(0..=i64::from(hc_field::MAX_TILE_SHIFT)))]
    tile_shift: u32,
    /// Bake shadows for a sun at AZIMUTH,ELEVATION degrees (compass azimuth: 0 north, 90 east).
    #[arg(long, value_parser = parse_sun)]
    bake_shadows: Option<hc_field::Sun>,
    /// Bake normals: per sample the gradient smooth shading blends, two half floats (4 bytes a
    /// sample), read by the `baked` normal source (a profile's `normals = "baked"`).
    #[arg(long)]
    normals: bool,
    /// Build a conservative TIN (a bounding mesh the `tin` bound draws) of at most this many
    /// triangles; a comma list builds one each (e.g. 20k,200k; k and M multiply).
    #[arg(long, value_delimiter = ',', value_parser = parse_budget)]
    tin: Vec<usize>,
    /// Build a conservative TIN whose largest error before lifting is at most this (height
    /// units); a comma list builds one each.
    #[arg(long, value_delimiter = ',', value_parser = parse_error)]
    tin_error: Vec<f64>,
    /// Memory the preprocessing may use (e.g. 2GiB, 512MiB): the DEM is read, and the pack
    /// built, a band of rows at a time within it, whatever the field's size. Default: half
    /// the machine's RAM.
    #[arg(long, value_parser = hc_bench::mem::parse_size)]
    memory: Option<u64>,
    /// Read the whole DEM and build everything in memory instead (the streamed path's twin,
    /// writing the same pack; it needs about 1.7 times the field's heights in memory).
    #[arg(long, conflicts_with = "memory")]
    in_memory: bool,
    /// Print nothing but errors.
    #[arg(short, long)]
    quiet: bool,
}

fn parse_budget(s: &str) -> Result<usize, String> {
    let t = s.trim();
    let (digits, times) = match t.strip_suffix(['k', 'K']) {
        Some(d) => (d, 1_000),
        None => match t.strip_suffix('M') {
            Some(d) => (d, 1_000_000),
            None => (t, 1),
        },
    };
    digits
        .parse::<usize>()
        .ok()
        .and_then(|n| n.checked_mul(times))
        .filter(|&n| n >= 2)
        .ok_or_else(|| {
            format!("bad --tin '{s}': expected a triangle count of at least 2 (k and M multiply)")
        })
}

fn parse_error(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .ok()
        .filter(|e| e.is_finite() && *e >= 0.0)
        .ok_or_else(|| format!("bad --tin-error '{s}': expected a height of at least 0"))
}

fn parse_sun(s: &str) -> Result<hc_field::Sun, String> {
    let bad = || {
        format!(
            "bad --bake-shadows '{s}': expected AZIMUTH,ELEVATION in degrees, elevation in (0, 90]"
        )
    };
    let (a, e) = s.split_once(',').ok_or_else(bad)?;
    let (azimuth_deg, elevation_deg): (f32, f32) = (
        a.trim().parse().map_err(|_| bad())?,
        e.trim().parse().map_err(|_| bad())?,
    );
    if !(azimuth_deg.is_finite() && elevation_deg > 0.0 && elevation_deg <= 90.0) {
        return Err(bad());
    }
    Ok(hc_field::Sun {
        azimuth_deg,
        elevation_deg,
    })
}

pub(crate) fn run(a: &PrepArgs) -> Result<()> {
    let t = Instant::now();
    let opts = PrepOptions {
        import: ImportOptions {
            raw: a.raw,
            nodata: match a.nodata {
                NoData::Fill => NoDataPolicy::Fill,
                NoData::Reject => NoDataPolicy::Reject,
            },
            nan_is_nodata: a.nan_is_nodata,
            cell: a.cell,
            z_scale: a.z_scale,
            tile_shift: a.tile_shift,
        },
        texture: a.texture.clone(),
        max_texture_side: Some(a.max_texture_side),
        progress: !a.quiet,
        bake_shadows: a.bake_shadows,
        bake_normals: a.normals,
        tins: a
            .tin
            .iter()
            .map(|&n| TinLimit::Triangles(n))
            .chain(a.tin_error.iter().map(|&e| TinLimit::Error(e)))
            .collect(),
    };
    let budget = a.memory.unwrap_or_else(hc_bench::mem::default_budget);
    let tiles = match &a.list {
        Some(list) => hc_dem::read_tile_list(list)?,
        None => a
            .input
            .iter()
            .map(|p| hc_dem::MosaicTile {
                path: p.clone(),
                at: None,
            })
            .collect(),
    };
    let input = tiles[0].path.clone();
    let r = if a.in_memory {
        hc_prep::prepare_tiles(&tiles, &a.output, &opts)?
    } else {
        prepare_streamed_tiles(&tiles, &a.output, &opts, budget, None)?
    };
    if a.quiet {
        return Ok(());
    }
    if let Some(n) = r.import.as_ref().and_then(|i| i.notice.as_ref()) {
        eprintln!("heightcast: notice: {}: {n}", input.display());
    }
    if let Some(i) = &r.import {
        println!(
            "read     {}{}: {}, {} x {}",
            input.display(),
            if tiles.len() > 1 {
                format!(" and {} more tiles", tiles.len() - 1)
            } else {
                String::new()
            },
            i.source,
            i.source_size.0,
            i.source_size.1
        );
        match (i.nodata_found, i.nodata_filled) {
            (0, _) => println!("no-data  none"),
            (n, f) => println!("no-data  {n} samples found, {f} filled from valid neighbours"),
        }
        println!("cells    {}", i.cell_origin);
        if let Some(s) = &i.resampled {
            println!("resample {s}");
        }
        println!("storage  {}", i.storage);
    }
    if let Some(tx) = &r.texture {
        println!("texture  {}", tx.action);
    }
    println!(
        "levels   max pyramid {} levels, cell mipmap {} levels",
        r.pyramid_levels, r.mipmap_levels
    );
    for (limit, triangles, error, lift) in &r.tins {
        let asked = match limit {
            TinLimit::Triangles(n) => format!("at most {n} triangles"),
            TinLimit::Error(e) => format!("error at most {e}"),
        };
        println!(
            "tin      {triangles} triangles ({asked}): error {error} before lifting, largest lift {lift}"
        );
    }
    let stages: Vec<String> = r
        .stages
        .iter()
        .map(|(n, d)| format!("{n} {:.2} s", d.as_secs_f64()))
        .collect();
    println!(
        "wrote    {}: {} in {:.2} s ({})",
        a.output.display(),
        hc_bench::mem::bytes(r.pack_bytes),
        t.elapsed().as_secs_f64(),
        stages.join(", ")
    );
    if let Some((_, peak)) = hc_bench::mem::rss() {
        println!(
            "memory   peak resident {}{}",
            hc_bench::mem::bytes(peak),
            if a.in_memory {
                " (in memory)".to_string()
            } else {
                format!(" (budget {})", hc_bench::mem::bytes(budget))
            }
        );
    }
    Ok(())
}
