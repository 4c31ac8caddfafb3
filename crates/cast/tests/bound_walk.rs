//! The `cpu` distance source's hierarchical walk over the pyramid finds the same entry into
//! the bounding volume as its exact twin, the cell-by-cell DDA over the level, on every pixel
//! of random cameras over random terrains and levels. Its bucket walk over a conservative TIN
//! equals its twin over every triangle, and every exact method started from the TIN's
//! distances agrees with the f64 reference (no start past a hit), on both surfaces. (That the entry is at or before the
//! surface's hit is `agree.rs`'s check.) Both walks run in f32, so a ray that grazes a ridge
//! of the level within rounding may touch it in one and pass it in the other: such pixels are
//! accepted only when a ray moved by rounding's size makes the two agree, and counted.
#![allow(clippy::unwrap_used)]

mod common;

use common::{AMBIGUITY_REL, Seen, compare_from, terrain};
use glam::{DVec3, Vec3};
use hc_cast::{BoundChunks, BoundLevel, BoundTin, Bounding, Camera, ChunkGrid, SurfaceKind};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(64), ..ProptestConfig::default() })]

    #[test]
    fn walk_equals_dda(
        kind in prop::sample::select(hc_gen::Kind::ALL.to_vec()),
        (w, d) in (2u32..140, 2u32..140),
        seed in 0u64..1000,
        shift in 0u32..5,
        level in 1usize..6,
        eyes in prop::collection::vec(((-0.5f64..1.5, -0.5f64..1.5, -0.2f64..3.0), (0.0f64..1.0, 0.0f64..1.0), 20.0f64..90.0), 3),
    ) {
        let t = terrain(kind, w, d, seed, shift);
        let (h_min, top) = t.field.grid().min_max();
        let Some(b) = BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min) else {
            return Ok(()); // the field is too small for this level
        };
        let extent = f64::from(w.max(d) - 1) * hc_gen::CELL_METRES;
        let top = f64::from(top).max(1.0);
        let (mut pixels, mut grazing) = (0u32, 0u32);
        for ((ex, ez, ey), (tx, tz), fov) in eyes {
            let eye = DVec3::new(ex * extent, ey * top, ez * extent);
            let target = DVec3::new(tx * extent, 0.2 * top, tz * extent);
            let Some(cam) = Camera::look_at(eye, target, fov, 32, 24) else { continue };
            for py in 0..cam.height {
                for px in 0..cam.width {
                    let ray = cam.ray(px, py);
                    let (walk, dda) = (b.entry(ray.o, ray.d), b.entry_dda(ray.o, ray.d));
                    pixels += 1;
                    if same(walk, dda) {
                        continue;
                    }
                    // Either walk over a nearby ray giving the other's answer.
                    let scale = common::nudge_scale(AMBIGUITY_REL, walk.map(f64::from), dda.map(f64::from), t.field.cell() as f32);
                    let near = [DVec3::X, DVec3::Y, DVec3::Z, -DVec3::X, -DVec3::Y, -DVec3::Z].iter().any(|&a| {
                        let o = ray.o + a * scale;
                        same(b.entry_dda(o, ray.d), walk) || same(b.entry(o, ray.d), dda)
                    });
                    prop_assert!(near, "pixel ({px}, {py}) of {cam:?}, level {level}: walk {walk:?}, dda {dda:?}");
                    grazing += 1;
                }
            }
        }
        // Grazing rays are rare: a walk that disagrees often is wrong, not unlucky.
        prop_assert!(grazing * 100 <= pixels.max(100), "{grazing} of {pixels} pixels disagree within rounding");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(48), ..ProptestConfig::default() })]

    #[test]
    fn tin_walk_equals_every_triangle_and_starts_before_every_hit(
        kind in prop::sample::select(hc_gen::Kind::ALL.to_vec()),
        (w, d) in (2u32..90, 2u32..90),
        seed in 0u64..1000,
        budget in 2usize..400,
        bilinear in any::<bool>(),
        eyes in prop::collection::vec(((-0.5f64..1.5, -0.5f64..1.5, -0.2f64..3.0), (0.0f64..1.0, 0.0f64..1.0), 20.0f64..90.0), 2),
    ) {
        let t = terrain(kind, w, d, seed, 4);
        let tin = hc_prep::build_tin(&t.field, hc_prep::TinLimit::Triangles(budget));
        prop_assert_eq!(tin.check(w, d), Ok(()));
        let (h_min, _) = t.field.grid().min_max();
        let mut b = BoundTin::new(&tin, t.field.cell() as f32, h_min);
        let what = format!("a TIN of {} triangles, buckets of {} cells", tin.len(), b.bucket());
        let surface = if bilinear { SurfaceKind::Bilinear } else { SurfaceKind::Triangles };
        twin_and_reference(&t, &eyes, surface, &mut b, |_, _| (), BoundTin::entry_brute, |_| what.clone())?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(48), ..ProptestConfig::default() })]

    /// View-dependent chunks at random thresholds and chunk sizes (so mixed levels side by
    /// side, culled chunks, the eye over, beside and under the field): the chunk walk equals
    /// every drawn column cell by cell, and every method started from it agrees with the f64
    /// reference on both surfaces.
    #[test]
    fn chunk_walk_equals_every_column_and_starts_before_every_hit(
        kind in prop::sample::select(hc_gen::Kind::ALL.to_vec()),
        (w, d) in (2u32..150, 2u32..150),
        seed in 0u64..1000,
        shift in prop::option::of(1u32..7),
        step in 1usize..=hc_cast::CHUNK_STEPS,
        bilinear in any::<bool>(),
        eyes in prop::collection::vec(((-0.5f64..1.5, -0.5f64..1.5, -0.2f64..3.0), (0.0f64..1.0, 0.0f64..1.0), 20.0f64..90.0), 2),
    ) {
        let t = terrain(kind, w, d, seed, 4);
        let (h_min, _) = t.field.grid().min_max();
        let Some(grid) = ChunkGrid::with_shift(&t.pyramid, t.field.cell() as f32, h_min, shift) else {
            return Ok(()); // no pyramid levels
        };
        let mut b = BoundChunks::new(grid);
        let surface = if bilinear { SurfaceKind::Bilinear } else { SurfaceKind::Triangles };
        twin_and_reference(
            &t,
            &eyes,
            surface,
            &mut b,
            |b, cam| b.replan(cam, step),
            BoundChunks::entry_brute,
            |b| format!("chunks of 2^{} cells, plan {:?}", b.grid().shift(), b.plan()),
        )?;
    }
}

/// An eye (x, z as fractions of the extent, y of the highest point), a target (x, z), a
/// field of view.
type Eye = ((f64, f64, f64), (f64, f64), f64);

/// For each of `eyes`' cameras over `t` (after `prepare`): `b`'s walk equals its exact `twin`
/// on every pixel, and every method started from `b`'s distances agrees with the f64
/// reference on `surface` (`what` names the volume in a failure).
fn twin_and_reference<B: Bounding>(
    t: &common::Terrain,
    eyes: &[Eye],
    surface: SurfaceKind,
    b: &mut B,
    mut prepare: impl FnMut(&mut B, &Camera),
    twin: impl Fn(&B, DVec3, Vec3) -> Option<f32>,
    what: impl Fn(&B) -> String,
) -> Result<(), TestCaseError> {
    let (w, d) = (t.field.grid().width(), t.field.grid().depth());
    let extent = f64::from(w.max(d) - 1) * hc_gen::CELL_METRES;
    let top = f64::from(t.field.grid().min_max().1).max(1.0);
    let mut seen = Seen::default();
    for &((ex, ez, ey), (tx, tz), fov) in eyes {
        let eye = DVec3::new(ex * extent, ey * top, ez * extent);
        let target = DVec3::new(tx * extent, 0.2 * top, tz * extent);
        let Some(cam) = Camera::look_at(eye, target, fov, 24, 18) else {
            continue;
        };
        prepare(b, &cam);
        for py in 0..cam.height {
            for px in 0..cam.width {
                let ray = cam.ray(px, py);
                let (walk, exact) = (b.entry(ray.o, ray.d), twin(b, ray.o, ray.d));
                prop_assert!(
                    same(walk, exact),
                    "pixel ({px}, {py}) of {cam:?}, {}: walk {walk:?}, its twin {exact:?}",
                    what(b)
                );
            }
        }
        if let Err(e) = compare_from(t, &cam, surface, Some(&*b), &what(b), &mut seen) {
            prop_assert!(false, "{}", e);
        }
    }
    Ok(())
}

fn same(a: Option<f32>, b: Option<f32>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(e)) => (a - e).abs() <= 1e-4 * e.abs().max(1.0),
        _ => false,
    }
}
