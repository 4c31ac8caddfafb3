//! A scene's objects loaded from `[[objects]]` entries: meshes and textures resolved against
//! the scene file's folder, errors naming the entry and the file, and the surface shading sees
//! at a hit (a unit normal facing the ray, the texel under the hit).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use glam::DVec3;
use hc_scene::{BvhStats, ObjectSpec, Scatter, Scene, world_triangles};

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data")
}

fn spec(model: &str, texture: Option<&str>, count: u32) -> ObjectSpec {
    ObjectSpec {
        model: model.into(),
        texture: texture.map(Into::into),
        scale: 12.0,
        yaw: 0.0,
        position: None,
        scatter: Some(Scatter {
            count,
            seed: 11,
            min_gap: 1.0,
        }),
        lift: 0.0,
    }
}

fn ground(x: f64, z: f64) -> f64 {
    0.02 * x + 0.01 * z
}

#[test]
fn objects_load_place_and_shade() {
    let specs = [
        spec(
            "meshes/spot_triangulated.obj",
            Some("meshes/spot_texture.png"),
            6,
        ),
        spec("meshes/teapot.obj", None, 3),
    ];
    let scene = Scene::load(&specs, &data(), [500.0, 500.0], &ground).unwrap();
    assert_eq!(scene.objects.len(), 2);
    assert_eq!(scene.objects[0].instances.len(), 6);
    assert!(scene.objects[0].texture.is_some() && scene.objects[1].texture.is_none());
    let bvh = scene.bvh.as_ref().unwrap();
    let placed = scene.placed();
    let world = world_triangles(&placed);
    assert_eq!(bvh.triangles(), 6 * 5856 + 3 * 6320);
    let eye = DVec3::new(-50.0, 80.0, -50.0);
    let (mut textured, mut plain) = (0, 0);
    for (v, r) in world.iter().step_by(53) {
        let d = ((v[0] + v[1] + v[2]) / 3.0 - eye).normalize();
        let Some(hit) = bvh.intersect(eye, d, 0.0, f64::INFINITY, &mut BvhStats::default()) else {
            continue;
        };
        let s = scene.surface(&hit, d);
        assert!(
            (s.normal.length() - 1.0).abs() < 1e-9 && s.normal.dot(d) <= 0.0,
            "{s:?}"
        );
        if hit.tri.object == 0 {
            textured += usize::from(s.texel.is_some());
        } else {
            assert!(s.texel.is_none());
            // No normals in the teapot: the face normal, across the triangle's edges.
            let (w, _) = world.iter().find(|(_, t)| *t == hit.tri).unwrap();
            for e in [w[1] - w[0], w[2] - w[0]] {
                assert!(s.normal.dot(e).abs() < 1e-6 * e.length(), "{s:?}");
            }
            plain += 1;
        }
        let _ = r;
    }
    assert!(
        textured > 100 && plain > 50,
        "{textured} textured and {plain} plain hits"
    );
}

#[test]
fn bad_entries_name_the_entry_and_the_file() {
    let cases = [
        (
            vec![
                spec("meshes/teapot.obj", None, 1),
                spec("meshes/missing.obj", None, 1),
            ],
            "object 2",
            "missing.obj",
        ),
        (
            vec![spec("meshes/teapot.obj", Some("meshes/none.png"), 1)],
            "object 1",
            "none.png",
        ),
        (
            vec![spec("meshes/teapot.obj", None, 0)],
            "object 1",
            "count",
        ),
    ];
    for (specs, entry, file) in cases {
        let e = Scene::load(&specs, &data(), [500.0, 500.0], &ground)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains(entry) && e.contains(file) && !e.contains('\n'),
            "{e}"
        );
    }
}

#[test]
fn vertex_normals_are_blended_turned_with_the_copy_and_face_the_ray() {
    let dir = tempfile::tempdir().unwrap();
    // A flat triangle whose vertex normals lean toward +x (all three alike).
    std::fs::write(
        dir.path().join("leaf.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 0 1\nvn 0.6 0.8 0\nf 1//1 2//1 3//1\n",
    )
    .unwrap();
    let s = ObjectSpec {
        model: "leaf.obj".into(),
        texture: None,
        scale: 10.0,
        yaw: 90.0,
        position: Some([50.0, 50.0]),
        scatter: None,
        lift: 0.0,
    };
    let scene = Scene::load(&[s], dir.path(), [100.0, 100.0], &|_, _| 0.0).unwrap();
    let bvh = scene.bvh.as_ref().unwrap();
    // Yaw 90: +x turns to -z, so the model's +z edge lies along +x; aim at the middle.
    let target = DVec3::new(52.0, 0.0, 48.0);
    for eye in [DVec3::new(52.0, 30.0, 48.0), DVec3::new(52.0, -30.0, 48.0)] {
        let d = (target - eye).normalize();
        let hit = bvh
            .intersect(eye, d, 0.0, 100.0, &mut BvhStats::default())
            .unwrap();
        assert!((hit.t - 30.0).abs() < 1e-4, "{hit:?}");
        let n = scene.surface(&hit, d).normal;
        // (0.6, 0.8, 0) turned by 90 degrees: (0, 0.8, -0.6), flipped to face the ray.
        let want = DVec3::new(0.0, 0.8, -0.6) * -d.y.signum();
        assert!((n - want).length() < 1e-6, "{n} vs {want}");
    }
}
