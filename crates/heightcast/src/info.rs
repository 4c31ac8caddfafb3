//! `heightcast info`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use hc_field::Pack;
use hc_field::pack::format::SectionKind;

use hc_bench::mem::bytes;

#[derive(Args)]
pub(crate) struct InfoArgs {
    /// The pack.
    pack: PathBuf,
    /// Also read every section and check its checksum (reads the whole file; without it only
    /// the bounding sections are checked, as rendering does).
    #[arg(long)]
    verify: bool,
}

pub(crate) fn run(a: &InfoArgs) -> Result<()> {
    // Unverified, so that a damaged pack is still described; its bounds are checked below.
    let pack = Pack::open_unverified(&a.pack)?;
    let h = pack.header();
    let f = pack.field();
    let (ex, ez) = f.extent_xz();
    let g = f.grid();
    println!(
        "pack      {} (format version {}, {})",
        a.pack.display(),
        h.version,
        bytes(pack.file_len())
    );
    println!("source    {}", h.source);
    println!(
        "field     {} x {} samples, cell {}, extent {:.1} x {:.1}",
        f.width(),
        f.depth(),
        f.cell(),
        ex,
        ez
    );
    println!("heights   {:.2} .. {:.2}", h.h_min, h.h_max);
    let q = g.quant();
    let storage = match g.kind() {
        hc_field::SampleKind::U16 => format!("u16, height = {} + {} * q", q.offset, q.scale),
        hc_field::SampleKind::F32 => "f32".to_string(),
    };
    println!(
        "storage   {storage}, tiles of {0}x{0} samples",
        1u32 << g.layout().shift()
    );
    println!(
        "sections  {:<14} {:>13} {:>6} {:>12}",
        "name", "size", "type", "bytes"
    );
    let mut totals = [0u64; 7];
    for e in &h.sections {
        let ty = match e.sample {
            0 => "u16",
            1 => "f32",
            2 => "rgba8",
            3 => "u8",
            4 => "2xf16",
            _ => "tin",
        };
        let size = if e.kind == SectionKind::Tin {
            format!("{}v {}t", e.width, e.depth)
        } else {
            format!("{}x{}", e.width, e.depth)
        };
        println!(
            "          {:<14} {:>13} {:>6} {:>12}",
            e.label(),
            size,
            ty,
            bytes(e.length)
        );
        let i = match e.kind {
            SectionKind::Heights => 0,
            SectionKind::Pyramid => 1,
            SectionKind::CellMip => 2,
            SectionKind::Texture => 3,
            SectionKind::ShadowMask => 4,
            SectionKind::Normals => 5,
            SectionKind::Tin => 6,
        };
        totals[i] += e.length;
    }
    let n = f64::from(f.width()) * f64::from(f.depth());
    let names = [
        "heights",
        "max pyramid",
        "cell mipmap",
        "texture",
        "shadow mask",
        "normals",
        "tins",
    ];
    for (name, t) in names.iter().zip(totals) {
        if t > 0 {
            println!(
                "total     {:<14} {:>12}  ({:.2} bytes/sample)",
                name,
                bytes(t),
                t as f64 / n
            );
        }
    }
    if let Some(m) = pack.shadows() {
        let sun = m.sun();
        println!(
            "shadows   baked for the sun at azimuth {} deg, elevation {} deg",
            sun.azimuth_deg, sun.elevation_deg
        );
    }
    if pack.normals().is_some() {
        println!("normals   baked: gradients as half floats, read by `normals = \"baked\"`");
    }
    for e in h.sections.iter().filter(|e| e.kind == SectionKind::Tin) {
        println!(
            "{:<9} {} triangles, {} vertices: error {} before lifting, largest lift {} ({:.1} bytes a triangle); `--bound tin --level {}`",
            e.label(),
            e.depth,
            e.width,
            e.quant_scale,
            e.quant_offset,
            e.length as f64 / f64::from(e.depth.max(1)),
            e.level
        );
    }
    if pack.unknown_sections() > 0 {
        println!(
            "skipped   {} sections of kinds this build does not know",
            pack.unknown_sections()
        );
    }
    // What rendering checks when it opens the pack, and what that costs.
    let (b, ms) = timed(|| pack.verify_bounds())?;
    println!(
        "bounds    {} pyramid, mipmap and TIN sections ({}) match their checksums: {ms:.1} ms, as every open for rendering checks",
        b.sections,
        bytes(b.bytes)
    );
    if a.verify {
        let (all, ms) = timed(|| pack.verify())?;
        println!(
            "verify    all {} section checksums match ({} in {ms:.1} ms)",
            all.sections,
            bytes(all.bytes)
        );
    }
    Ok(())
}

/// A checksum pass and its milliseconds.
fn timed(
    check: impl FnOnce() -> hc_field::Result<hc_field::pack::Checked>,
) -> hc_field::Result<(hc_field::pack::Checked, f64)> {
    let t = std::time::Instant::now();
    let c = check()?;
    Ok((c, t.elapsed().as_secs_f64() * 1e3))
}
