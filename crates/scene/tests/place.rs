//! Object placement: the scene schema, the yaw convention, positions on the ground, and
//! scatters that are deterministic, inside the field and keep their gap.
#![allow(clippy::unwrap_used)]

use glam::{DVec3, Vec3};
use hc_scene::{ObjectSpec, PlaceError};
use proptest::prelude::*;

#[derive(serde::Deserialize)]
struct Scene {
    objects: Vec<ObjectSpec>,
}

fn spec(text: &str) -> ObjectSpec {
    let s: Scene = toml::from_str(text).unwrap();
    s.objects.into_iter().next().unwrap()
}

fn ground(x: f64, z: f64) -> f64 {
    0.01 * x + 0.02 * z + 5.0
}

#[test]
fn the_documented_schema_parses_with_defaults() {
    let s = spec(
        r#"
        [[objects]]
        model = "../data/meshes/spot_triangulated.obj"
        scale = 40.0
        yaw = 30.0
        position = [100.0, 200.0]
        lift = 1.5
        "#,
    );
    assert_eq!(
        (s.scale, s.yaw, s.lift, s.position),
        (40.0, 30.0, 1.5, Some([100.0, 200.0]))
    );
    let s = spec("[[objects]]\nmodel = \"m.obj\"\nscatter = { count = 5, seed = 7 }\n");
    assert_eq!((s.scale, s.yaw, s.lift), (1.0, 0.0, 0.0));
    assert_eq!(s.scatter.unwrap().min_gap, 0.0);
    let bad: Result<Scene, _> = toml::from_str("[[objects]]\nmodel = \"m.obj\"\nsize = 3\n");
    assert!(bad.is_err(), "unknown keys are refused");
}

#[test]
fn yaw_turns_x_toward_minus_z_and_position_sits_on_the_ground() {
    let s = spec(
        "[[objects]]\nmodel = \"m.obj\"\nyaw = 90.0\nscale = 2.0\nposition = [10.0, 20.0]\nlift = 1.0\n",
    );
    let [i] = s.place(1, [100.0, 100.0], 1.0, &ground).unwrap()[..] else {
        panic!()
    };
    assert_eq!(i.position, DVec3::new(10.0, ground(10.0, 20.0) + 1.0, 20.0));
    let p = i.world(Vec3::X) - i.position;
    assert!((p - DVec3::new(0.0, 0.0, -2.0)).length() < 1e-12, "{p}");
    let n = i.world_dir(Vec3::Z);
    assert!((n - DVec3::X).length() < 1e-12, "+z turns toward +x: {n}");
}

#[test]
fn bad_entries_are_refused_by_index_and_model() {
    let cases = [
        (
            "position = [1.0, 1.0]\nscatter = { count = 2, seed = 1 }",
            "not both",
        ),
        ("", "position = [x, z]"),
        ("position = [1.0, 1.0]\nscale = 0.0", "scale"),
        ("position = [1.0, 1.0]\nscale = -2.0", "scale"),
        ("position = [500.0, 1.0]", "outside the field"),
        ("scatter = { count = 0, seed = 1 }", "count"),
        (
            "scatter = { count = 3, seed = 1, min_gap = -1.0 }",
            "min_gap",
        ),
        (
            "scatter = { count = 1000, seed = 1, min_gap = 50.0 }",
            "placed only",
        ),
    ];
    for (body, what) in cases {
        let s = spec(&format!("[[objects]]\nmodel = \"cow.obj\"\n{body}\n"));
        let e = s.place(3, [100.0, 100.0], 1.0, &ground).unwrap_err();
        let PlaceError::Bad { index, .. } = &e;
        assert_eq!(*index, 3);
        let msg = e.to_string();
        assert!(
            msg.contains("object 3 (cow.obj)") && msg.contains(what),
            "{body}: {msg}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn scatters_are_deterministic_inside_and_apart(
        count in 1u32..300,
        seed in any::<u64>(),
        gap in 0.0f64..3.0,
        radius in 0.0f64..1.0,
        scale in 0.1f64..2.0,
    ) {
        let s = spec(&format!(
            "[[objects]]\nmodel = \"m.obj\"\nscale = {scale}\nscatter = {{ count = {count}, seed = {seed}, min_gap = {gap} }}\n"
        ));
        let extent = [400.0, 300.0];
        let a = s.place(1, extent, radius, &ground).unwrap();
        let b = s.place(1, extent, radius, &ground).unwrap();
        prop_assert_eq!(&a, &b);
        prop_assert_eq!(a.len(), count as usize);
        let spacing = 2.0 * radius * scale + gap;
        for (i, p) in a.iter().enumerate() {
            let q = p.position;
            prop_assert!((0.0..=extent[0]).contains(&q.x) && (0.0..=extent[1]).contains(&q.z));
            prop_assert_eq!(q.y, ground(q.x, q.z));
            prop_assert!((0.0..std::f64::consts::TAU).contains(&p.yaw));
            for o in &a[..i] {
                let d = (o.position.x - q.x).hypot(o.position.z - q.z);
                prop_assert!(d >= spacing, "copies {} apart, spacing {}", d, spacing);
            }
        }
    }
}

#[test]
fn a_small_gap_on_a_large_field_places_every_copy_apart() {
    // 200 km a side and a 1 m gap: the neighbour grid is sized by the copies (a grid of the
    // gap's size would be 10^10 cells), and every pair still keeps its distance.
    let s = spec(
        "[[objects]]\nmodel = \"m.obj\"\nscatter = { count = 2000, seed = 5, min_gap = 1.0 }\n",
    );
    let a = s.place(1, [2e5, 2e5], 0.5, &ground).unwrap();
    assert_eq!(a.len(), 2000);
    for (i, p) in a.iter().enumerate() {
        for o in &a[..i] {
            assert!((o.position.x - p.position.x).hypot(o.position.z - p.position.z) >= 2.0);
        }
    }
}
