//! Shared by the agreement tests: fixtures and the comparison of every exact method with the
//! f64 reference on every pixel.
#![allow(dead_code, clippy::unwrap_used)] // test code; not every test file uses every helper

pub mod objects;

use glam::DVec3;
use hc_cast::{
    AnyField, BoundLevel, Bounding, Camera, DistanceBuffer, GridRay, Hit, RayStats, SurfaceKind,
    Tile, cast_reference, fill_cpu, naive, packet, quadtree, raster, with_field,
};
use hc_field::{CellMipmap, Grid, HeightField, Quant};

/// Hit distances of fast methods (f32) may differ from the f64 reference by this much,
/// relative to the distance (coordinates and heights are f32: ~1e-7 relative each, amplified
/// by grazing angles).
const T_TOL_REL: f64 = 2e-4;

pub struct Terrain {
    pub field: HeightField,
    pub mipmap: CellMipmap,
    pub pyramid: hc_field::MaxPyramid,
}

pub fn terrain(kind: hc_gen::Kind, w: u32, d: u32, seed: u64, shift: u32) -> Terrain {
    let t = hc_gen::generate(kind, w, d, seed);
    let quant = Quant {
        scale: hc_gen::Z_SCALE as f32,
        offset: 0.0,
    };
    let grid = Grid::from_row_major_u16(w, d, &t.decimetres, quant, shift);
    from_field(HeightField::new(grid, hc_gen::CELL_METRES))
}

/// `true` when a fast method's result counts as equal to the reference's.
pub fn same(want: Option<f64>, got: Option<f64>) -> bool {
    match (want, got) {
        (None, None) => true,
        (Some(a), Some(b)) => (a - b).abs() <= T_TOL_REL * a.max(1.0),
        _ => false,
    }
}

/// Relative size of the ray perturbation within which an f32 result may match the exact one.
pub const AMBIGUITY_REL: f64 = 1e-6;

/// Whether `got` is the exact answer for a ray within [`AMBIGUITY_REL`] of `ray`: the fast
/// methods compute in f32, so a ray passing within rounding distance of a decision boundary
/// (a field edge, a tangent) may legitimately come out either way. Such pixels are counted
/// and reported, never silently passed. The nudge scales with the distance along the ray
/// (twice the farther of `want`, the reference's, and `got`: the DDA's `t` accumulates a
/// rounding per cell crossed) and the cell, never with how far the eye is from the field's
/// corner: the f32 casters place their rays relative to the eye's cell, so their rounding does
/// not grow with that (`tests/world_scale.rs` holds them to this at 1e7 m).
pub fn ambiguous<S: hc_field::Sample>(
    f: &hc_cast::CastField<'_, S>,
    kind: SurfaceKind,
    ray: &hc_cast::RayD,
    want: Option<f64>,
    got: Option<f64>,
) -> bool {
    let scale = nudge_scale(AMBIGUITY_REL, want, got, f.cell);
    nudged(ray, scale).any(|moved| same(cast_reference(f, kind, &moved), got))
}

/// `rel` times twice the farther of the two distances plus 100 cells: how far [`nudged`]
/// moves a ray.
pub fn nudge_scale(rel: f64, want: Option<f64>, got: Option<f64>, cell: f32) -> f64 {
    let far = want.unwrap_or(0.0).max(got.unwrap_or(0.0));
    rel * (2.0 * far + f64::from(cell) * 100.0)
}

/// `ray` with its origin moved by `scale` along each of the six axis directions: where an
/// f32 answer at a decision boundary may legitimately have come from.
pub fn nudged(ray: &hc_cast::RayD, scale: f64) -> impl Iterator<Item = hc_cast::RayD> + '_ {
    [
        DVec3::X,
        DVec3::Y,
        DVec3::Z,
        -DVec3::X,
        -DVec3::Y,
        -DVec3::Z,
    ]
    .into_iter()
    .map(move |a| hc_cast::RayD {
        o: ray.o + a * scale,
        d: ray.d,
    })
}

/// The run's seed: `HC_SEED` when set (to replay a failure), else fresh from the clock
/// (`fallback` where the clock fails); printed so that a failure can be replayed.
pub fn seed(fallback: u64) -> u64 {
    let seed = std::env::var("HC_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(fallback, |d| d.as_nanos() as u64)
        });
    println!("seed {seed} (HC_SEED={seed} to replay)");
    seed
}

/// What one comparison saw.
#[derive(Default)]
pub struct Seen {
    pub pixels: u64,
    pub hits: u64,
    pub ambiguous: u64,
}

/// Compares every exact method with `reference` on every pixel; returns what it saw or the
/// first disagreement.
pub fn compare(
    t: &Terrain,
    cam: &Camera,
    kind: SurfaceKind,
    level: usize,
    seen: &mut Seen,
) -> Result<(), String> {
    // The cpu distance source at `level` (or none when the field is too small for it).
    let (h_min, _) = t.field.grid().min_max();
    let bound = BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min);
    let b = bound.as_ref().map(|b| b as &dyn Bounding);
    compare_from(t, cam, kind, b, &format!("level {level}"), seen)
}

/// [`compare`] with the `cpu` source casting against `bound` (none: every ray starts at the
/// eye), named `what` in messages.
pub fn compare_from(
    t: &Terrain,
    cam: &Camera,
    kind: SurfaceKind,
    bound: Option<&dyn Bounding>,
    what: &str,
    seen: &mut Seen,
) -> Result<(), String> {
    let mut dist = DistanceBuffer::new(cam.width, cam.height);
    if let Some(b) = bound {
        fill_cpu(&mut dist, cam, b);
    } else {
        dist.t.fill(0.0);
    }
    compare_buffer(t, cam, kind, &dist, what, seen)
}

/// [`compare`] with every method that reads starts starting from `dist` (any source's).
pub fn compare_buffer(
    t: &Terrain,
    cam: &Camera,
    kind: SurfaceKind,
    dist: &DistanceBuffer,
    what: &str,
    seen: &mut Seen,
) -> Result<(), String> {
    let any = AnyField::new(&t.field, &t.mipmap);
    with_field!(&any, f => {
        // Every packet kernel this CPU runs, both walks.
        let packets: Vec<(String, Vec<Option<Hit>>)> = hc_cast::Kernel::packets_here()
            .into_iter()
            .flat_map(|k| {
                [
                    ("raster", packet::Walk::Cells, packet::Starts::Frame(dist)),
                    ("hybrid", packet::Walk::Mipmap, packet::Starts::Frame(dist)),
                    ("quadtree", packet::Walk::Mipmap, packet::Starts::Eye),
                ]
                .map(|(m, w, s)| (k, m, w, s))
            })
            .filter_map(|(k, m, w, s)| {
                packet_hits(k, f, kind.into(), cam, s, w).map(|hits| (format!("{m}, {} packets", k.name()), hits))
            })
            .collect();
        for py in 0..cam.height {
            for px in 0..cam.width {
                let want = cast_reference(f, kind, &cam.ray_f64(px, py));
                let g = GridRay::new(&cam.ray(px, py), f.cell);
                let t_start = dist.get(px, py);
                if let (Some(th), Some(ts)) = (want, raster::start_of(t_start)) {
                    if f64::from(ts) > th {
                        return Err(format!("pixel ({px}, {py}) of {cam:?}: t_start {ts} past the hit {th} ({what})"));
                    }
                } else if want.is_some() {
                    return Err(format!("pixel ({px}, {py}) of {cam:?}: bypassed but hits at {want:?} ({what})"));
                }
                let mut st = RayStats::default();
                let methods = [
                    ("naive", naive::cast_dda(f, kind, &g, 0.0, &mut st)),
                    ("quadtree", quadtree::cast_quadtree(f, kind, &g, 0.0, &mut st)),
                    ("raster", raster::cast_raster(f, kind, &g, t_start, &mut st)),
                    ("hybrid", raster::cast_hybrid(f, kind, &g, t_start, &mut st)),
                ];
                seen.pixels += 1;
                seen.hits += u64::from(want.is_some());
                let i = (py * cam.width + px) as usize;
                let packet = packets.iter().map(|(name, p)| (name.as_str(), p[i]));
                for (name, got) in methods.into_iter().chain(packet) {
                    let got = got.map(|h| f64::from(h.t));
                    if same(want, got) {
                        continue;
                    }
                    if ambiguous(f, kind, &cam.ray_f64(px, py), want, got) {
                        seen.ambiguous += 1;
                        continue;
                    }
                    return Err(format!("pixel ({px}, {py}) of {cam:?}: reference {want:?}, {name} {got:?} ({what})"));
                }
            }
        }
        Ok(())
    })
}

/// `raster`'s (`walk` cells) or `hybrid`'s (mipmap) hits over the whole image from `dist` by
/// the packet kernel `kernel` (one tile), or `None` where this CPU or field cannot run it.
pub fn packet_hits<S: hc_field::Sample>(
    kernel: hc_cast::Kernel,
    f: &hc_cast::CastField<'_, S>,
    recon: hc_cast::Recon,
    cam: &Camera,
    starts: packet::Starts<'_>,
    walk: packet::Walk,
) -> Option<Vec<Option<Hit>>> {
    if !(kernel.is_packet()
        && kernel.available()
        && packet::supports(f)
        && packet::fits(cam.width, cam.height))
    {
        return None;
    }
    let mut out = vec![None; (cam.width * cam.height) as usize];
    let tile = Tile {
        x0: 0,
        y0: 0,
        w: cam.width,
        h: cam.height,
    };
    let mut st = RayStats::default();
    packet::cast_tile(
        kernel,
        f,
        recon,
        &cam.rays().f32(),
        starts,
        walk,
        tile,
        None,
        &mut st,
        &mut Default::default(),
        &mut |px, py, hit, _, _, _| {
            out[(py * cam.width + px) as usize] = hit;
        },
    );
    Some(out)
}

/// Which kernels these tests cover on this machine (printed by the agreement tests).
pub fn kernels_covered() -> String {
    let packets: Vec<&str> = hc_cast::Kernel::packets_here()
        .iter()
        .map(|k| k.name())
        .collect();
    if packets.is_empty() {
        "scalar only: this CPU runs neither AVX-512 nor AVX2, the packet kernels are not exercised"
            .into()
    } else {
        format!("scalar and {} packets", packets.join(" and "))
    }
}

/// A terrain from any field (builds its pyramid and mipmap).
pub fn from_field(field: HeightField) -> Terrain {
    let mipmap = hc_prep::build_cell_mipmap(&field, &indicatif::ProgressBar::hidden());
    let pyramid = hc_prep::build_max_pyramid(&field, &indicatif::ProgressBar::hidden());
    Terrain {
        field,
        mipmap,
        pyramid,
    }
}

/// A terrain from row-major heights (f32 storage).
pub fn from_heights(w: u32, d: u32, h: &[f32], cell: f64) -> Terrain {
    from_field(HeightField::new(Grid::from_row_major_f32(w, d, h, 4), cell))
}

/// Compares every exact method with the reference at every bounding level and both surfaces;
/// panics with the first disagreement.
pub fn check_all(t: &Terrain, cam: &Camera) -> Seen {
    let mut seen = Seen::default();
    for level in 1..=t.pyramid.len().clamp(1, 4) {
        for kind in [SurfaceKind::Bilinear, SurfaceKind::Triangles] {
            compare(t, cam, kind, level, &mut seen).unwrap();
        }
        // The `tiles` source at the level, in tiles of 8 (edge tiles narrower).
        if let Some(dist) = tile_starts(t, cam, level, 8) {
            let what = format!("tiles source at level {level}");
            twin_of_tiles(t, cam, level, &dist).unwrap();
            for kind in [SurfaceKind::Bilinear, SurfaceKind::Triangles] {
                compare_buffer(t, cam, kind, &dist, &what, &mut seen).unwrap();
            }
        }
    }
    seen
}

/// The `tiles` source's starts for the whole of `cam`'s frame at `level`, in tiles of `size`
/// (`None`: the field is too small for the level).
pub fn tile_starts(t: &Terrain, cam: &Camera, level: usize, size: u32) -> Option<DistanceBuffer> {
    let (h_min, _) = t.field.grid().min_max();
    let raster = hc_cast::TileRaster::new(&t.pyramid, level, t.field.cell() as f32, h_min)?;
    let mut dist = DistanceBuffer::new(cam.width, cam.height);
    raster.frame(cam, 1.0).fill_buffer(&mut dist, size);
    Some(dist)
}

/// The `tiles` source's starts `dist` against its twin, the `cpu` source's per-ray walk into
/// the same volume: both are the exact entry less the margin, so they agree to rounding. Never
/// later than the twin; a bypass where the twin starts only for a ray grazing the volume
/// within rounding (at most one pixel in a hundred); earlier only where the f64 walk widens an
/// edge the f32 one passes (a ray in the plane of a face: at most one pixel in ten, so a source
/// that starts everything at the eye fails).
pub fn twin_of_tiles(
    t: &Terrain,
    cam: &Camera,
    level: usize,
    dist: &DistanceBuffer,
) -> Result<(), String> {
    let (h_min, _) = t.field.grid().min_max();
    let cell = t.field.cell() as f32;
    let Some(b) = BoundLevel::new(&t.pyramid, level, cell, h_min) else {
        return Ok(());
    };
    let mut cpu = DistanceBuffer::new(cam.width, cam.height);
    fill_cpu(&mut cpu, cam, &b);
    let (mut bypassed, mut earlier) = (0usize, 0usize);
    for (i, (&got, &want)) in dist.t.iter().zip(&cpu.t).enumerate() {
        let (px, py) = (i as u32 % cam.width, i as u32 / cam.width);
        match (raster::start_of(got), raster::start_of(want)) {
            (None, None) => {}
            (None, Some(_)) => bypassed += 1,
            (Some(_), None) => earlier += 1,
            (Some(g), Some(w)) => {
                let tol = 2e-5 * w.max(g) + 0.02 * cell;
                if g > w + tol {
                    return Err(format!(
                        "pixel ({px}, {py}) of {cam:?}, level {level}: tiles start {g}, after the cpu source's {w}"
                    ));
                }
                earlier += usize::from(g < w - tol);
            }
        }
    }
    let n = dist.t.len().max(100);
    if bypassed * 100 > n || earlier * 10 > n {
        return Err(format!(
            "{cam:?}, level {level}: of {} pixels, {bypassed} bypassed and {earlier} earlier than the cpu source",
            dist.t.len()
        ));
    }
    Ok(())
}

/// Property-test cases: `default`, or `PROPTEST_CASES` from the environment for a local stress
/// run (CI keeps the default, with fresh seeds every run).
pub fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
