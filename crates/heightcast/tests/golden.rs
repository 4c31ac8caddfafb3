//! Renders of the bundled real DEMs against small committed golden images, compared with a
//! tolerance. Regenerate deliberately with `HEIGHTCAST_UPDATE_GOLDEN=1 cargo test --test golden`.
#![allow(clippy::unwrap_used)] // test code

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_heightcast"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn read_rgba(path: &Path) -> (u32, u32, Vec<u8>) {
    let mut dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    // Opaque images are written as RGB: decode every image as RGBA.
    dec.set_transformations(png::Transformations::ALPHA);
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    assert_eq!(
        buf.len(),
        4 * info.width as usize * info.height as usize,
        "{path:?} as RGBA"
    );
    (info.width, info.height, buf)
}

/// Renders `pack` with `args` and compares with `tests/golden/NAME.png`: at most 1% of the
/// pixels may differ by more than 24 in any channel, and the mean difference must stay under 2
/// (rounding in shading, not a changed picture).
fn golden(name: &str, prep: &[&str], render: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let pack = dir.path().join("p.hcf");
    let img = dir.path().join("r.png");
    let (pack_s, img_s) = (pack.to_str().unwrap(), img.to_str().unwrap());
    let mut p = vec!["prep", "-q", "-o", pack_s];
    p.extend_from_slice(prep);
    run(&p);
    let mut r = vec!["render", pack_s, "-o", img_s, "--size", "200x150"];
    r.extend_from_slice(render);
    run(&r);
    let want_path = root().join("tests/golden").join(format!("{name}.png"));
    if std::env::var_os("HEIGHTCAST_UPDATE_GOLDEN").is_some() {
        std::fs::copy(&img, &want_path).unwrap();
        eprintln!("updated {}", want_path.display());
        return;
    }
    let (w1, h1, got) = read_rgba(&img);
    let (w2, h2, want) = read_rgba(&want_path);
    assert_eq!((w1, h1), (w2, h2));
    let mut far = 0usize;
    let mut sum = 0u64;
    for (a, b) in got.chunks_exact(4).zip(want.chunks_exact(4)) {
        let d = (0..3).map(|k| a[k].abs_diff(b[k])).max().unwrap_or(0);
        far += usize::from(d > 24);
        sum += u64::from(d);
    }
    let n = (w1 * h1) as usize;
    let mean = sum as f64 / n as f64;
    assert!(
        far * 100 <= n && mean < 2.0,
        "{name}: {far} of {n} pixels differ by more than 24, mean {mean:.2}"
    );
}

#[test]
fn puget_sound_default_view() {
    golden(
        "puget_sound",
        &["data/ps_height_1k.png", "--cell", "160", "--z-scale", "0.1"],
        &[],
    );
}

#[test]
fn half_dome_from_the_valley() {
    golden(
        "half_dome",
        &["data/half_dome_ned.asc"],
        &[
            "--eye",
            "6500,2300,11500",
            "--target",
            "12100,2000,13040",
            "--fov",
            "50",
        ],
    );
}

#[test]
fn threads_do_not_change_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let pack = dir.path().join("g.hcf");
    let pack_s = pack.to_str().unwrap();
    run(&["gen", "--size", "300x200", "--kind", "cliffs", "-o", pack_s]);
    let mut images = Vec::new();
    for threads in ["1", "2", "3"] {
        let img = dir.path().join(format!("t{threads}.png"));
        let dist = dir.path().join(format!("t{threads}.f32"));
        run(&[
            "render",
            pack_s,
            "-o",
            img.to_str().unwrap(),
            "--size",
            "160x120",
            "--method",
            "raster",
            "--threads",
            threads,
            "--tile",
            "13",
            "--dist-out",
            dist.to_str().unwrap(),
        ]);
        images.push((std::fs::read(&img).unwrap(), std::fs::read(&dist).unwrap()));
    }
    assert!(
        images.windows(2).all(|w| w[0] == w[1]),
        "renders differ between thread counts"
    );
}
