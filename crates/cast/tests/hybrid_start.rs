//! `hybrid`'s walk from a distance buffer's start begins at `raster::HYBRID_FROM_LEVEL`, not at
//! the root (issue 30, item 4): over random terrains and views from above, with the `cpu`
//! source's starts at random levels, it finds the hits the walk from the root finds (within
//! the agreement tolerance: only the path, and so the rounding, differs) and, summed over the
//! frame, visits fewer nodes. Rays from the eye still begin at the root.
#![allow(clippy::unwrap_used)] // test code

mod common;

use common::{same, terrain};
use glam::DVec3;
use hc_cast::{
    AnyField, BoundLevel, Camera, DistanceBuffer, GridRay, RayStats, SurfaceKind, fill_cpu,
    quadtree, raster, with_field,
};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(24), ..ProptestConfig::default() })]

    #[test]
    fn the_walk_from_the_start_level_finds_the_same_hits_in_fewer_nodes(
        kind in prop::sample::select(hc_gen::Kind::ALL.to_vec()),
        seed in 0u64..1000,
        level in 1usize..6,
        (ex, ez, ey) in (0.0f64..1.0, 0.0f64..1.0, 1.2f64..3.0),
        (tx, tz) in (0.2f64..0.8, 0.2f64..0.8),
        triangles in any::<bool>(),
    ) {
        let side = 257u32;
        let t = terrain(kind, side, side, seed, 4);
        let extent = f64::from(side - 1) * hc_gen::CELL_METRES;
        let (h_min, top) = t.field.grid().min_max();
        let top = f64::from(top).max(1.0);
        let eye = DVec3::new(ex * extent, ey * top, ez * extent);
        let target = DVec3::new(tx * extent, 0.0, tz * extent);
        let Some(cam) = Camera::look_at(eye, target, 50.0, 64, 48) else {
            return Ok(());
        };
        let Some(bound) = BoundLevel::new(&t.pyramid, level, t.field.cell() as f32, h_min) else {
            return Ok(());
        };
        let mut dist = DistanceBuffer::new(cam.width, cam.height);
        fill_cpu(&mut dist, &cam, &bound);
        let kind = if triangles { SurfaceKind::Triangles } else { SurfaceKind::Bilinear };
        let any = AnyField::new(&t.field, &t.mipmap);
        let (mut from_start, mut from_root, mut past_eye) = (0u64, 0u64, 0u64);
        with_field!(&any, f => {
            for py in 0..cam.height {
                for px in 0..cam.width {
                    let g = GridRay::new(&cam.ray(px, py), f.cell);
                    let ts = dist.get(px, py);
                    let Some(t0) = raster::start_of(ts) else { continue };
                    let (mut a, mut b) = (RayStats::default(), RayStats::default());
                    let got = raster::cast_hybrid(f, kind, &g, ts, &mut a);
                    let root = quadtree::cast_quadtree(f, kind, &g, t0, &mut b);
                    let (got, root) = (got.map(|h| f64::from(h.t)), root.map(|h| f64::from(h.t)));
                    prop_assert!(same(root, got), "pixel ({px}, {py}): from the root {root:?}, from the start level {got:?}");
                    from_start += a.cells;
                    from_root += b.cells;
                    past_eye += u64::from(t0 > 0.0);
                    if t0 == 0.0 {
                        // From the eye: the same walk.
                        prop_assert_eq!(a.cells, b.cells);
                    }
                }
            }
        });
        if past_eye > 100 {
            prop_assert!(from_start < from_root, "nodes visited from the start level {from_start}, from the root {from_root} ({past_eye} rays past the eye)");
        }
    }
}
