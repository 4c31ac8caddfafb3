//! The f32 casters at world-scale coordinates (issue 16, item 3): strips whose far end lies
//! 2.1e6 m (2^21 cells of 1 m) and 1.05e7 m (2^20 cells of 10 m) from the field's corner,
//! along x or along z, with cameras near that end. Every method, every packet kernel this CPU
//! runs and the `cpu` distance source are held to the f64 reference on every pixel with the
//! tolerances of `agree.rs` — which scale with the distance along the ray, not with the eye's
//! distance from the corner (`common::ambiguous`). Without the casters' cell-relative origins
//! (`GridRay::base`) an absolute f32 position here is an eighth of a cell coarse, and these
//! checks fail.
#![allow(clippy::unwrap_used)] // test code

mod common;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use common::{Seen, Terrain, compare, from_field};
use glam::DVec3;
use hc_cast::{Camera, SurfaceKind};
use hc_field::{Grid, HeightField, Quant};
use proptest::prelude::*;

/// Samples across a strip.
const ACROSS: u32 = 9;

/// A strip `cells + 1` samples long and [`ACROSS`] wide (along x, or along z when `!along_x`)
/// of cell size `cell`: a generated `kind` terrain 4096 samples long, repeated, so that the
/// surface is as rough at the far end as near the corner; heights scaled with the cell.
fn strip(kind: hc_gen::Kind, along_x: bool, cells: u32, cell: f64) -> Terrain {
    const PERIOD: u32 = 4096;
    let long = cells + 1;
    let t = if along_x {
        hc_gen::generate(kind, PERIOD, ACROSS, 7).tiled(long, ACROSS)
    } else {
        hc_gen::generate(kind, ACROSS, PERIOD, 7).tiled(ACROSS, long)
    };
    let quant = Quant {
        scale: (hc_gen::Z_SCALE * cell / hc_gen::CELL_METRES) as f32,
        offset: 0.0,
    };
    from_field(HeightField::new(
        Grid::from_row_major_u16(t.width, t.depth, &t.decimetres, quant, 4),
        cell,
    ))
}

/// The strips built so far (a few distinct ones serve every case).
type Strips = HashMap<(u8, bool, u32), Arc<Terrain>>;
static STRIPS: Mutex<Option<Strips>> = Mutex::new(None);

fn strip_cached(kind: hc_gen::Kind, along_x: bool, scale: u32) -> Arc<Terrain> {
    let (cells, cell) = SCALES[scale as usize];
    let mut strips = STRIPS.lock().unwrap();
    strips
        .get_or_insert_with(HashMap::new)
        .entry((kind as u8, along_x, scale))
        .or_insert_with(|| Arc::new(strip(kind, along_x, cells, cell)))
        .clone()
}

/// (cells along the strip, cell size): 2.1e6 m and 1.05e7 m.
const SCALES: [(u32, f64); 2] = [(1 << 21, 1.0), (1 << 20, 10.0)];

/// A camera near the strip's far end: the eye from 400 cells before it to 50 past it, from
/// half a strip's width beside it to half beyond, from below the lowest point to far above;
/// looking at a point of the strip within 300 cells of the eye.
type CamParams = ((f64, f64, f64), (f64, f64, f64), f64);

fn cam_params() -> impl Strategy<Value = CamParams> {
    (
        (-400.0f64..50.0, -0.5f64..1.5, -0.2f64..3.0),
        (-300.0f64..300.0, 0.0f64..1.0, 0.0f64..1.0),
        15.0f64..90.0,
    )
}

fn camera(p: CamParams, t: &Terrain, along_x: bool) -> Option<Camera> {
    let ((el, ea, ey), (tl, ta, ty), fov) = p;
    let cell = t.field.cell();
    let (w, d) = (t.field.grid().width(), t.field.grid().depth());
    let (long, across) = if along_x { (w, d) } else { (d, w) };
    let end = f64::from(long - 1) * cell;
    let width = f64::from(across - 1) * cell;
    let top = f64::from(t.field.grid().min_max().1).max(1.0);
    let at = |l: f64, a: f64, y: f64| {
        if along_x {
            DVec3::new(l, y, a)
        } else {
            DVec3::new(a, y, l)
        }
    };
    let l_eye = end + el * cell;
    let eye = at(l_eye, ea * width, ey * top);
    let target = at(
        (l_eye + tl * cell).clamp(0.0, end),
        ta * width,
        ty * top * 0.5,
    );
    Camera::look_at(eye, target, fov, 24, 16)
}

static SEEN: Mutex<Seen> = Mutex::new(Seen {
    pixels: 0,
    hits: 0,
    ambiguous: 0,
});

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(16), ..ProptestConfig::default() })]

    #[test]
    fn casters_agree_with_reference_far_from_the_corner(
        kind in prop::sample::select(hc_gen::Kind::ALL.to_vec()),
        along_x in any::<bool>(),
        scale in 0u32..2,
        cams in prop::collection::vec(cam_params(), 4),
        triangles in any::<bool>(),
        level in 1usize..5,
    ) {
        let t = strip_cached(kind, along_x, scale);
        let surface = if triangles { SurfaceKind::Triangles } else { SurfaceKind::Bilinear };
        for p in cams {
            if let Some(cam) = camera(p, &t, along_x) {
                let mut seen = SEEN.lock().unwrap();
                prop_assert_eq!(compare(&t, &cam, surface, level, &mut seen), Ok(()));
            }
        }
        let seen = SEEN.lock().unwrap();
        println!("world-scale agreement so far ({}): {} pixels, {} hits, {} f32-ambiguous method results", common::kernels_covered(), seen.pixels, seen.hits, seen.ambiguous);
    }
}

/// A fixed view of each scale and orientation that sees the surface: the property test's
/// cameras may mostly look past a strip this narrow.
#[test]
fn fixed_views_hit_and_agree() {
    for scale in 0..2u32 {
        for along_x in [true, false] {
            let t = strip_cached(hc_gen::Kind::Spikes, along_x, scale);
            // From 40 cells before the end, above the strip's middle, looking down along it.
            let cam = camera(((-40.0, 0.5, 0.5), (10.0, 0.5, 0.0), 25.0), &t, along_x).unwrap();
            let seen = common::check_all(&t, &cam);
            assert!(
                seen.hits * 4 >= seen.pixels,
                "scale {scale}, along x {along_x}: only {} of {} pixels hit",
                seen.hits,
                seen.pixels
            );
        }
    }
}
