//! The BVH against its exact twin: random scenes of the bundled meshes scattered at random
//! scales and yaws, random rays between random start and end distances; every ray's hit or
//! miss and nearest distance agree with the f64 test of every triangle, except where rounding
//! alone decides (the ray grazes an edge: moving it by rounding's size changes the exact
//! answer), and such rays must stay rare.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use glam::DVec3;
use hc_scene::{
    BvhStats, Mesh, ObjectSpec, Placed, Scatter, SceneBvh, box_entry, oriented_proxies,
    reference_hit, world_triangles,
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

/// `count` copies of a model at `scale` and `lift`, scattered from `seed` with no gap.
fn scatter(scale: f64, lift: f64, count: u32, seed: u64) -> ObjectSpec {
    ObjectSpec {
        model: "m.obj".into(),
        texture: None,
        scale,
        yaw: 0.0,
        position: None,
        scatter: Some(Scatter {
            count,
            seed,
            min_gap: 0.0,
        }),
        lift,
    }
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
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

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
            scatter(scale, lift, count, seed ^ salt).place(1, [extent, extent], radius(m), &ground).unwrap()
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
            // A distance is as exact as the triangle's plane is in f32, over the sine of the
            // angle the ray meets it at. Not capped near 0 at a thousand: a ray 1.9e-5 rad off
            // the plane of a 4-unit face of Spot at scale 21, 800 units from the corner, stays
            // within f32's rounding of the plane across the whole face (4 x 1.9e-5 against an
            // ulp of 6e-5), so where it "crosses" is rounding alone (found: the exact test hit it
            // 0.26 inside the face, the BVH missed; the cap had held the slack at 0.1).
            let grazing = |r: hc_scene::TriRef| 1.0 / facing(&world, d, r).max(1e-6);
            let k = want.map(|w| grazing(w.1)).into_iter().chain(got.map(|g| grazing(g.tri))).fold(1.0, f64::max);
            let size_k = size * k;
            if same(want.map(|w| w.0), got.map(|g| g.t), size_k) {
                if let (Some((_, wt)), Some(g)) = (want, got) {
                    // The same triangle, or another the exact ray crosses (within rounding of
                    // its edges) as near: a shared edge, or a coincident face. Where the ray
                    // grazes the face, where it crosses the plane moves along the plane by the
                    // plane's rounding over the cosine, so the edges' rounding widens as much
                    // (found: a ray at cos 1.3e-4 to a teapot face crossed the neighbour of
                    // the exact triangle, 0.106 outside it in barycentric units).
                    let (v, _) = world.iter().find(|(_, r)| *r == g.tri).unwrap();
                    let edge = 1e-4 / facing(&world, d, g.tri).max(1e-6);
                    let on = barycentric(v, eye, d).is_some_and(|(tt, m)| m >= -edge && same(Some(tt), Some(g.t), size_k));
                    prop_assert!(g.tri == wt || on, "{:?} vs {:?}: BVH at {} (uv {:?}), exact {:?}; the BVH's triangle exactly {:?}, facing {}", g.tri, wt, g.t, g.uv, want, barycentric(v, eye, d), facing(&world, d, g.tri));
                    prop_assert!(g.uv[0] >= 0.0 && g.uv[1] >= 0.0 && g.uv[0] + g.uv[1] <= 1.0 + 1e-6);
                }
                continue;
            }
            // Decided by rounding: the exact test with every triangle grown by rounding's size
            // (in barycentric units, and the interval's ends by as much) gives the BVH's answer,
            // or the exact hit lies that close to its triangle's edge. Rounding's size grows as
            // the ray grazes the face, as above (found: a ray at 1.2 degrees to a face of Spot,
            // the BVH's hit 0.0016 inside its triangle, the exact test's just outside).
            let eps = 1e-4 * k;
            let slack = 1e-5 * size;
            let fat = fat_hit(&world, eye, d, t_min - slack, t_max + slack, eps);
            let nudged = match (want, got) {
                (_, Some(g)) if fat.is_some_and(|f| same(Some(f.0), Some(g.t), size_k)) => true,
                (Some(w), _) => w.0 - t_min < slack || t_max - w.0 < slack || edge_margin(&world, eye, d, w.1) < eps,
                _ => false,
            };
            prop_assert!(nudged, "ray from {eye} along {d} in [{t_min}, {t_max}]: exact {want:?}, BVH {got:?}, grazing factor {k}");
            ambiguous += 1;
        }
        prop_assert!(ambiguous * 100 <= rays.len(), "{ambiguous} of {} rays decided by rounding", rays.len());
        prop_assert!(stats.tests > 0 || hits == 0);
        prop_assert!(hits * 4 >= rays.len(), "only {hits} of {} rays hit: aim them better", rays.len());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 8, ..ProptestConfig::default() })]

    /// The proxies a triangle budget allows are conservative: every placed vertex lies in a
    /// box, and every ray that hits an object enters a box no later than the hit (so a
    /// distance buffer drawn from them never starts a ray past an object).
    #[test]
    fn proxy_boxes_cover_every_triangle_and_every_hit(
        seed in any::<u64>(),
        count in 1u32..8,
        scale in 1.0f64..30.0,
        budget in prop::sample::select(vec![0usize, 12, 36, 72, 100, 1000, 20_000, 1_000_000]),
        rays in prop::collection::vec(((0.0f64..1.0, 0.0f64..1.5, 0.0f64..1.0), (0.0f64..1.0, 0.0f64..1.0)), 100),
    ) {
        let spot = mesh("spot_triangulated.obj");
        let inst = scatter(scale, 0.0, count, seed).place(1, [60.0 * scale, 60.0 * scale], radius(&spot), &|x, z| 0.1 * x + 0.2 * z).unwrap();
        let objects = [Placed { mesh: &spot, instances: &inst }];
        let bvh = SceneBvh::build(&objects).unwrap();
        let world = world_triangles(&objects);
        let boxes = bvh.proxy_boxes(budget);
        prop_assert!(!boxes.is_empty() && boxes.len() <= (budget / 12).max(1));
        let turned = oriented_proxies(&objects, budget);
        prop_assert!(!turned.is_empty() && turned.len() <= (budget / 12 / inst.len()).max(1) * inst.len());
        for (v, _) in world.iter().step_by(7) {
            for p in v {
                prop_assert!(boxes.iter().any(|(lo, hi)| p.cmpge(*lo).all() && p.cmple(*hi).all()), "vertex {p} outside every box");
                prop_assert!(turned.iter().any(|b| b.entry(*p, DVec3::Y) == Some(0.0)), "vertex {p} outside every turned box");
            }
        }
        let (lo, hi) = bvh.bounds();
        let size = (hi - lo).max_element();
        for ((ex, ey, ez), (tx, tz)) in &rays {
            let eye = lo + (hi - lo) * DVec3::new(*ex, *ey, *ez) - DVec3::new(0.3, 0.0, 0.3) * size;
            let (v, _) = world[((tx * world.len() as f64) as usize).min(world.len() - 1)];
            let target = (v[0] + v[1] + v[2]) / 3.0 + (v[2] - v[0]) * (tz - 0.5);
            let d = (target - eye).normalize();
            if let Some((t, _)) = reference_hit(&world, eye, d, 0.0, f64::INFINITY) {
                let entry = boxes.iter().filter_map(|&b| box_entry(eye, d, b)).fold(f64::INFINITY, f64::min);
                prop_assert!(entry <= t, "ray from {eye} along {d}: hit at {t}, first proxy at {entry}");
                let turned_entry = turned.iter().filter_map(|b| b.entry(eye, d)).fold(f64::INFINITY, f64::min);
                prop_assert!(turned_entry <= t, "ray from {eye} along {d}: hit at {t}, first turned proxy at {turned_entry}");
                // Both faces' triangles bound the same box: the nearest face crossed is the entry.
                if let Some(b) = turned.iter().find(|b| b.entry(eye, d) == Some(turned_entry)) && turned_entry > 0.0 {
                    let tris: Vec<([DVec3; 3], hc_scene::TriRef)> = b.triangles().iter().map(|v| (*v, hc_scene::TriRef { object: 0, instance: 0, triangle: 0 })).collect();
                    let face = reference_hit(&tris, eye, d, 0.0, f64::INFINITY).map(|h| h.0);
                    prop_assert!(face.is_some_and(|f| (f - turned_entry).abs() <= 1e-6 * (1.0 + f)), "faces {face:?}, entry {turned_entry}");
                }
            }
        }
        // The budget is spent even where it is fewer boxes than a node's eight children:
        // Spot's BVH has far more leaves than 83 boxes.
        if budget <= 1000 {
            let per_copy = (budget / 12 / inst.len()).max(1);
            prop_assert_eq!(boxes.len(), (budget / 12).max(1), "world boxes within {}", budget);
            prop_assert_eq!(turned.len(), per_copy * inst.len(), "turned boxes within {}", budget);
        }
        if budget >= 1_000_000 {
            // Down to the leaves: the boxes hold a few triangles each.
            prop_assert!(boxes.len() * 3 >= world.len() / 8, "{} boxes for {} triangles", boxes.len(), world.len());
        }
    }
}

/// `reference_hit` with every triangle grown by `eps` in barycentric units: `(t, margin)`.
fn fat_hit(
    world: &[([DVec3; 3], hc_scene::TriRef)],
    o: DVec3,
    d: DVec3,
    t_min: f64,
    t_max: f64,
    eps: f64,
) -> Option<(f64, f64)> {
    let mut best: Option<(f64, f64)> = None;
    for (v, _) in world {
        if let Some((t, m)) = barycentric(v, o, d)
            && m >= -eps
            && t >= t_min
            && t <= t_max
            && best.is_none_or(|b| t < b.0)
        {
            best = Some((t, m));
        }
    }
    best
}

/// How far inside its triangle (barycentric units) the ray crosses `tri`'s plane.
fn edge_margin(
    world: &[([DVec3; 3], hc_scene::TriRef)],
    o: DVec3,
    d: DVec3,
    tri: hc_scene::TriRef,
) -> f64 {
    world
        .iter()
        .find(|(_, r)| *r == tri)
        .and_then(|(v, _)| barycentric(v, o, d))
        .map_or(0.0, |(_, m)| m)
}

/// Where the ray crosses the triangle's plane: `(t, the smallest barycentric coordinate)`.
fn barycentric(v: &[DVec3; 3], o: DVec3, d: DVec3) -> Option<(f64, f64)> {
    let (e1, e2) = (v[1] - v[0], v[2] - v[0]);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - v[0];
    let u = s.dot(p) * inv;
    let q = s.cross(e1);
    let w = d.dot(q) * inv;
    Some((e2.dot(q) * inv, u.min(w).min(1.0 - u - w)))
}

/// `|cos|` of the angle between the ray and triangle `tri`'s normal.
fn facing(world: &[([DVec3; 3], hc_scene::TriRef)], d: DVec3, tri: hc_scene::TriRef) -> f64 {
    world.iter().find(|(_, r)| *r == tri).map_or(1.0, |(v, _)| {
        (v[1] - v[0])
            .cross(v[2] - v[0])
            .normalize_or_zero()
            .dot(d)
            .abs()
    })
}
