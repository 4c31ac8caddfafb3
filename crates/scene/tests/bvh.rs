//! The BVH against its exact twin: random scenes of the bundled meshes scattered at random
//! scales and yaws, random rays between random start and end distances; every ray's hit or
//! miss and nearest distance agree with the f64 test of every triangle, except where rounding
//! alone decides (the ray grazes an edge: moving it by rounding's size changes the exact
//! answer), and such rays must stay rare.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use glam::DVec3;
use hc_scene::{
    BvhStats, Mesh, ObjectSpec, Placed, Scatter, SceneBvh, reference_hit, world_triangles,
};
use proptest::prelude::*;

fn mesh(name: &str) -> Mesh {
    Mesh::load_obj(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/meshes")
            .join(name),
    )
    .unwrap()
}

fn radius(m: &Mesh) -> f64 {
    m.positions
        .iter()
        .map(|p| f64::from(p.x.hypot(p.z)))
        .fold(0.0, f64::max)
}

/// Whether `got` (a distance or a miss) is what the exact test says, within f32 rounding of
/// coordinates of size `scale`.
fn same(want: Option<f64>, got: Option<f64>, scale: f64) -> bool {
    match (want, got) {
        (None, None) => true,
        (Some(a), Some(b)) => (a - b).abs() <= 1e-5 * scale + 1e-5 * a.abs(),
        _ => false,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn bvh_hits_equal_the_exact_test_of_every_triangle(
        seed in any::<u64>(),
        (count_a, count_b) in (1u32..6, 0u32..6),
        (scale, lift) in (1.0f64..30.0, -5.0f64..5.0),
        room in 40.0f64..80.0,
        rays in prop::collection::vec(
            ((0.0f64..1.0, -0.2f64..1.5, 0.0f64..1.0), (0.0f64..1.0, 0.0f64..1.0), (0.0f64..0.5, 0.5f64..3.0)),
            200,
        ),
    ) {
        let extent = room * scale;
        let spot = mesh("spot_triangulated.obj");
        let teapot = mesh("teapot.obj");
        let ground = |x: f64, z: f64| 0.05 * x - 0.03 * z;
        let place = |m: &Mesh, count: u32, salt: u64| -> Vec<hc_scene::Instance> {
            if count == 0 {
                return Vec::new();
            }
            let s = ObjectSpec {
                model: "m.obj".into(),
                texture: None,
                scale,
                yaw: 0.0,
                position: None,
                scatter: Some(Scatter { count, seed: seed ^ salt, min_gap: 0.0 }),
                lift,
            };
            s.place(1, [extent, extent], radius(m), &ground).unwrap()
        };
        let (ia, ib) = (place(&spot, count_a, 1), place(&teapot, count_b, 2));
        let objects = [Placed { mesh: &spot, instances: &ia }, Placed { mesh: &teapot, instances: &ib }];
        let bvh = SceneBvh::build(&objects).unwrap();
        let world = world_triangles(&objects);
        prop_assert_eq!(bvh.triangles(), world.len());
        let (lo, hi) = bvh.bounds();
        let size = (hi - lo).max_element();
        let (mut hits, mut ambiguous, mut stats) = (0, 0, BvhStats::default());
        for ((ex, ey, ez), (tx, tz), (t0, t1)) in &rays {
            let eye = lo + (hi - lo) * DVec3::new(*ex, *ey, *ez) - DVec3::new(0.2, 0.0, 0.2) * size;
            // Aimed at a random triangle (its centroid, moved by up to its own size), so most
            // rays hit and many graze.
            let (v, _) = world[((tx * world.len() as f64) as usize).min(world.len() - 1)];
            let c = (v[0] + v[1] + v[2]) / 3.0;
            let target = c + (v[1] - v[0]) * (tz - 0.5) * 2.0;
            let d = (target - eye).normalize();
            let (t_min, t_max) = (t0 * size, t1 * size * 2.0);
            let want = reference_hit(&world, eye, d, t_min, t_max);
            let got = bvh.intersect(eye, d, t_min, t_max, &mut stats);
            hits += usize::from(want.is_some());
            if same(want.map(|w| w.0), got.map(|g| g.t), size) {
                if let (Some((_, wt)), Some(g)) = (want, got) {
                    // The same triangle, or one the ray meets as near (a shared edge).
                    let at = reference_hit(&world, eye, d, g.t - 1e-4 * size, g.t + 1e-4 * size);
                    prop_assert!(g.tri == wt || at.is_some(), "{:?} vs {:?}", g.tri, wt);
                    prop_assert!(g.uv[0] >= 0.0 && g.uv[1] >= 0.0 && g.uv[0] + g.uv[1] <= 1.0 + 1e-6);
                }
                continue;
            }
            // Rounding's size: does a nudged ray give the BVH's answer exactly?
            let eps = 1e-5 * size;
            let nudged = [DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z].iter().any(|&n| {
                let r = reference_hit(&world, eye + n * eps, d, t_min, t_max);
                same(r.map(|w| w.0), got.map(|g| g.t), size)
            }) || [t_min - eps, t_min + eps].iter().zip([t_max + eps, t_max - eps]).any(|(&a, b)| {
                same(reference_hit(&world, eye, d, a, b).map(|w| w.0), got.map(|g| g.t), size)
            });
            prop_assert!(nudged, "ray from {eye} along {d} in [{t_min}, {t_max}]: exact {want:?}, BVH {got:?}");
            ambiguous += 1;
        }
        prop_assert!(ambiguous * 100 <= rays.len(), "{ambiguous} of {} rays decided by rounding", rays.len());
        prop_assert!(stats.tests > 0 || hits == 0);
        prop_assert!(hits * 4 >= rays.len(), "only {hits} of {} rays hit: aim them better", rays.len());
    }
}
