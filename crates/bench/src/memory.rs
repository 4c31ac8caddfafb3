//! Section 5, memory: what each method keeps resident, by terrain, from the pack's sections
//! (heights, max pyramid, cell mipmap, texture) and the bounding mesh on the device, against
//! this machine's memory; the largest square field each method fits. The pack is memory-mapped,
//! so a section a method never reads never becomes resident: the sets below are what each
//! method's kernels read. Two alternatives beside them, computed (not run): a triangulated
//! terrain for a CPU ray tracer such as Embree (vertices and 32-bit indices, before its BVH),
//! and a GPU max-mipmap caster (f32 heights and their max mip chain, all in GPU memory).

use anyhow::Result;
use hc_field::Pack;
use serde::Serialize;

use super::machine::Machine;
use super::prep::PackInfo;
use std::fmt::Write as _;

use crate::Results;
use crate::mem::bytes;
use crate::report::{absent, f2, table};
use crate::stop::Section;

/// One terrain's sections.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct MemoryRow {
    pub terrain: String,
    pub kind: &'static str,
    pub width: u32,
    pub depth: u32,
    pub samples: u64,
    pub heights: u64,
    pub pyramid: u64,
    pub mipmap: u64,
    pub texture: u64,
    pub pack_file: u64,
    /// The default bounding level and its mesh's device bytes.
    pub level: usize,
    pub mesh_device: u64,
    /// Resident host bytes per method.
    pub naive: u64,
    pub coherence: u64,
    pub quadtree: u64,
    pub raster: u64,
    pub hybrid: u64,
    /// Computed alternatives.
    pub triangle_mesh: u64,
    pub gpu_max_mipmap: u64,
}

/// Per method: bytes a sample, and the largest square field this machine holds.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct Fit {
    pub method: &'static str,
    pub bytes_per_sample: f64,
    pub largest_side: u64,
}

/// The section's results.
#[derive(Serialize, Default)]
pub(crate) struct MemorySection {
    pub machine_bytes: u64,
    pub rows: Vec<MemoryRow>,
    /// From the largest generated terrain's figures.
    pub fits: Vec<Fit>,
}

/// Runs the section.
pub(crate) fn run(packs: &[PackInfo], machine: &Machine) -> Result<MemorySection> {
    let mut rows = Vec::new();
    for info in packs {
        let pack = Pack::open(&info.path)?;
        let field = pack.field();
        let heights = field.grid().storage_bytes() as u64;
        let pyramid = pack.pyramid().bytes() as u64;
        let mipmap = pack.mipmap().bytes() as u64;
        let texture = pack.texture().map_or(0, |t| t.bytes() as u64);
        let side = field.width().max(field.depth());
        let level = hc_cast::RenderParams::exact().level_for(side, pack.pyramid().len());
        let mesh_device = pack.pyramid().level(level).map_or(0, |g| {
            hc_gpu::BoundMesh::from_level(g, level, field.cell(), pack.header().h_min).bytes()
                as u64
        });
        let samples = info.samples();
        rows.push(MemoryRow {
            terrain: info.name.clone(),
            kind: info.kind,
            width: info.width,
            depth: info.depth,
            samples,
            heights,
            pyramid,
            mipmap,
            texture,
            pack_file: pack.file_len(),
            level,
            mesh_device,
            naive: heights + texture,
            coherence: heights + texture,
            quadtree: heights + mipmap + texture,
            // The GPU module holds the mesh; the host keeps the pyramid level only for the
            // eye-inside test, a few bytes a sample of the level.
            raster: heights
                + texture
                + pack
                    .pyramid()
                    .level(level)
                    .map_or(0, |g| g.storage_bytes() as u64),
            hybrid: heights
                + mipmap
                + texture
                + pack
                    .pyramid()
                    .level(level)
                    .map_or(0, |g| g.storage_bytes() as u64),
            triangle_mesh: samples * 12 + 2 * 3 * 4 * samples,
            gpu_max_mipmap: samples * 4 * 4 / 3,
        });
    }
    let fits = rows
        .iter()
        .filter(|r| r.kind == "generated")
        .max_by_key(|r| r.samples)
        .map(|r| {
            let n = r.samples as f64;
            [
                ("naive", r.naive),
                ("coherence", r.coherence),
                ("quadtree", r.quadtree),
                ("raster", r.raster),
                ("hybrid", r.hybrid),
                ("triangle mesh (computed)", r.triangle_mesh),
                ("GPU max-mipmap (computed)", r.gpu_max_mipmap),
            ]
            .into_iter()
            .map(|(method, b)| {
                let bps = b as f64 / n;
                Fit {
                    method,
                    bytes_per_sample: bps,
                    largest_side: (machine.memory_bytes as f64 / bps).sqrt() as u64,
                }
            })
            .collect()
        })
        .unwrap_or_default();
    Ok(MemorySection {
        machine_bytes: machine.memory_bytes,
        rows,
        fits,
    })
}

/// This section's part of `report.md`: its heading, then its tables and plots (or why it is
/// absent).
pub(crate) fn markdown(r: &Results) -> String {
    let mut o = String::new();
    o += "## Memory\n\n";
    if let Some(m) = &r.memory {
        memory_markdown(&mut o, m);
    } else {
        absent(&mut o, r, Section::Memory);
    }
    o
}

fn memory_markdown(o: &mut String, memory: &MemorySection) {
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
