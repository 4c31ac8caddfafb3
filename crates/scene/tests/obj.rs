//! OBJ loading: the bundled meshes load whole; every kind of bad file is one error that names
//! the file, never a partial mesh.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use hc_scene::{Mesh, MeshError};

fn bundled(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/meshes")
        .join(name)
}

#[test]
fn bundled_meshes_load_whole() {
    let spot = Mesh::load_obj(&bundled("spot_triangulated.obj")).unwrap();
    assert_eq!(spot.triangles.len(), 5856);
    assert_eq!(
        spot.uvs.len(),
        spot.positions.len(),
        "spot has UVs at every corner"
    );
    assert!(spot.normals.is_empty() && spot.texture.is_none());
    let (lo, hi) = spot.bounds();
    assert!(
        lo.cmplt(hi).all() && (hi - lo).max_element() < 3.0,
        "{lo} {hi}"
    );
    let teapot = Mesh::load_obj(&bundled("teapot.obj")).unwrap();
    assert_eq!(teapot.triangles.len(), 6320);
    assert!(teapot.uvs.is_empty() && teapot.normals.is_empty());
    for m in [&spot, &teapot] {
        let n = m.positions.len() as u32;
        assert!(m.triangles.iter().flatten().all(|&i| i < n));
    }
}

/// Writes `files` (name, contents) into a fresh directory and loads `main.obj` from it.
fn load(files: &[(&str, &[u8])]) -> (tempfile::TempDir, Result<Mesh, MeshError>) {
    let dir = tempfile::tempdir().unwrap();
    for (name, data) in files {
        std::fs::write(dir.path().join(name), data).unwrap();
    }
    let r = Mesh::load_obj(&dir.path().join("main.obj"));
    (dir, r)
}

/// `r` is an error whose message names `main.obj` and contains `what`.
fn refused(r: Result<Mesh, MeshError>, what: &str) {
    let Err(e) = r else {
        panic!("a bad file must not load ({what})");
    };
    let msg = e.to_string();
    println!("refused: {msg}");
    assert!(msg.contains("main.obj"), "the error names the file: {msg}");
    assert!(msg.contains(what), "the error says '{what}': {msg}");
    assert!(!msg.contains('\n'), "one line: {msg}");
}

const SQUARE: &[u8] = b"v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\n";

#[test]
fn quads_are_triangulated_and_models_merged() {
    let obj = [
        SQUARE,
        b"f 1 2 3 4\no second\nv 5 0 5\nv 6 0 5\nv 6 1 5\nf 5 6 7\n",
    ]
    .concat();
    let (_d, r) = load(&[("main.obj", &obj)]);
    let m = r.unwrap();
    assert_eq!(m.triangles.len(), 3);
    assert_eq!(m.positions.len(), 7);
    assert!(m.triangles.iter().flatten().all(|&i| i < 7));
}

#[test]
fn bad_files_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    refused(Mesh::load_obj(&dir.path().join("main.obj")), "no such file");
    let (_d, r) = load(&[("main.obj", &[SQUARE, b"f 1 2 9\n"].concat())]);
    refused(r, "main.obj");
    let (_d, r) = load(&[("main.obj", SQUARE)]);
    refused(r, "no faces");
    let (_d, r) = load(&[("main.obj", b"v 0 0 0\nv nan 0 0\nv 0 0 1\nf 1 2 3\n")]);
    refused(r, "not finite");
    let (_d, r) = load(&[("main.obj", b"v 0 0 0\nv inf 0 0\nv 0 0 1\nf 1 2 3\n")]);
    refused(r, "not finite");
    let (_d, r) = load(&[("main.obj", b"this is not an obj file\nf x y z\n")]);
    refused(r, "main.obj");
}

#[test]
fn a_missing_material_library_or_texture_is_an_error() {
    let obj = [
        b"mtllib main.mtl\n".as_slice(),
        SQUARE,
        b"usemtl skin\nf 1 2 3\n",
    ]
    .concat();
    let (_d, r) = load(&[("main.obj", &obj)]);
    refused(r, "material library");
    let mtl = b"newmtl skin\nKd 1 1 1\nmap_Kd missing.png\n";
    let (_d, r) = load(&[("main.obj", &obj), ("main.mtl", mtl)]);
    refused(r, "missing.png");
    let (_d, r) = load(&[
        ("main.obj", &obj),
        ("main.mtl", mtl),
        ("missing.png", b"not a png"),
    ]);
    refused(r, "missing.png");
}

#[test]
fn a_material_texture_loads() {
    let mut png = Vec::new();
    image::RgbaImage::from_fn(3, 2, |x, y| {
        image::Rgba([x as u8 * 80, y as u8 * 200, 7, 255])
    })
    .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
    .unwrap();
    let obj = [
        b"mtllib main.mtl\n".as_slice(),
        SQUARE,
        b"vt 0 0\nvt 1 0\nvt 1 1\nusemtl skin\nf 1/1 2/2 3/3\n",
    ]
    .concat();
    let mtl = b"newmtl skin\nmap_Kd tex.png\n";
    let (_d, r) = load(&[("main.obj", &obj), ("main.mtl", mtl), ("tex.png", &png)]);
    let m = r.unwrap();
    let t = m.texture.unwrap();
    assert_eq!((t.width, t.height), (3, 2));
    // v = 1 is the top row (y = 0), v = 0 the bottom; u picks the column.
    assert_eq!(t.nearest(glam::Vec2::new(0.9, 0.9)), [160, 0, 7, 255]);
    assert_eq!(t.nearest(glam::Vec2::new(0.1, 0.1)), [0, 200, 7, 255]);
    assert_eq!(m.uvs.len(), m.positions.len());
}
