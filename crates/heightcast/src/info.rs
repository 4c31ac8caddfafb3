//! `heightcast info`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use hc_field::Pack;
use hc_field::pack::format::SectionKind;

use crate::bytes;

#[derive(Args)]
pub(crate) struct InfoArgs {
    /// The pack.
    pack: PathBuf,
    /// Also read every section and check its checksum (reads the whole file).
    #[arg(long)]
    verify: bool,
}

pub(crate) fn run(a: &InfoArgs) -> Result<()> {
    let pack = Pack::open(&a.pack)?;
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
    let mut totals = [0u64; 6];
    for e in &h.sections {
        let ty = match e.sample {
            0 => "u16",
            1 => "f32",
            2 => "rgba8",
            3 => "u8",
            _ => "2xf16",
        };
        println!(
            "          {:<14} {:>13} {:>6} {:>12}",
            e.label(),
            format!("{}x{}", e.width, e.depth),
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
    if pack.unknown_sections() > 0 {
        println!(
            "skipped   {} sections of kinds this build does not know",
            pack.unknown_sections()
        );
    }
    if a.verify {
        pack.verify()?;
        println!("verify    all {} section checksums match", h.sections.len());
    }
    Ok(())
}
