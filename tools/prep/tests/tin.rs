//! The conservative TIN (issue 15): on random fields of every generated kind and odd sizes, at
//! random budgets and error bounds, every point of the bilinear and the triangles surface is on
//! or below the TIN
//! (checked densely inside every triangle, cell by cell), the TIN covers the field exactly, and
//! the limits hold.
#![allow(clippy::unwrap_used)] // test code

use hc_field::{Grid, HeightField, Quant};
use hc_prep::{TinLimit, build_tin};

fn field(kind: hc_gen::Kind, w: u32, d: u32, seed: u64) -> HeightField {
    let t = hc_gen::generate(kind, w, d, seed);
    let q = Quant {
        scale: hc_gen::Z_SCALE as f32,
        offset: 0.0,
    };
    HeightField::new(Grid::from_row_major_u16(w, d, &t.decimetres, q, 4), 10.0)
}

fn bilinear(f: &HeightField, x: f64, z: f64) -> f64 {
    let g = f.grid();
    let c = (x.floor() as u32).min(f.width() - 2);
    let r = (z.floor() as u32).min(f.depth() - 2);
    let (u, v) = (x - f64::from(c), z - f64::from(r));
    let h = |dc, dr| f64::from(g.get(c + dc, r + dr));
    h(0, 0) * (1.0 - u) * (1.0 - v)
        + h(1, 0) * u * (1.0 - v)
        + h(0, 1) * (1.0 - u) * v
        + h(1, 1) * u * v
}

/// The triangles surface (each cell split on its (c, r)-(c+1, r+1) diagonal).
fn triangles(f: &HeightField, x: f64, z: f64) -> f64 {
    let g = f.grid();
    let c = (x.floor() as u32).min(f.width() - 2);
    let r = (z.floor() as u32).min(f.depth() - 2);
    let (u, v) = (x - f64::from(c), z - f64::from(r));
    let h = |dc, dr| f64::from(g.get(c + dc, r + dr));
    if u >= v {
        h(0, 0) + (h(1, 0) - h(0, 0)) * u + (h(1, 1) - h(1, 0)) * v
    } else {
        h(0, 0) + (h(1, 1) - h(0, 1)) * u + (h(0, 1) - h(0, 0)) * v
    }
}

/// The worst excess of either surface (bilinear, triangles) over the TIN at dense points of every triangle: a
/// barycentric lattice, plus a 9 x 9 lattice of every cell under the triangle's box that falls
/// inside it. Also returns the TIN's area.
fn worst_excess(f: &HeightField, tin: &hc_field::Tin) -> (f64, f64) {
    let (mut worst, mut area) = (f64::NEG_INFINITY, 0.0);
    for t in &tin.triangles {
        let p = t.map(|i| tin.vertices[i as usize].map(f64::from));
        let cross =
            (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
        area += cross.abs() / 2.0;
        let bary = |x: f64, z: f64| {
            let l1 =
                ((x - p[0][0]) * (p[2][1] - p[0][1]) - (z - p[0][1]) * (p[2][0] - p[0][0])) / cross;
            let l2 =
                ((p[1][0] - p[0][0]) * (z - p[0][1]) - (p[1][1] - p[0][1]) * (x - p[0][0])) / cross;
            [1.0 - l1 - l2, l1, l2]
        };
        let mut check = |x: f64, z: f64| {
            let l = bary(x, z);
            if l.iter().all(|&v| v >= -1e-12) {
                let y = l[0] * p[0][2] + l[1] * p[1][2] + l[2] * p[2][2];
                worst = worst.max(bilinear(f, x, z).max(triangles(f, x, z)) - y);
            }
        };
        let n = 24;
        for i in 0..=n {
            for j in 0..=n - i {
                let (a, b) = (f64::from(i) / f64::from(n), f64::from(j) / f64::from(n));
                check(
                    p[0][0] + a * (p[1][0] - p[0][0]) + b * (p[2][0] - p[0][0]),
                    p[0][1] + a * (p[1][1] - p[0][1]) + b * (p[2][1] - p[0][1]),
                );
            }
        }
        let lo = |k: usize| p.iter().map(|q| q[k]).fold(f64::INFINITY, f64::min);
        let hi = |k: usize| p.iter().map(|q| q[k]).fold(f64::NEG_INFINITY, f64::max);
        for r in lo(1).floor() as u32..hi(1).ceil() as u32 {
            for c in lo(0).floor() as u32..hi(0).ceil() as u32 {
                for i in 0..=8 {
                    for j in 0..=8 {
                        check(
                            f64::from(c) + f64::from(i) / 8.0,
                            f64::from(r) + f64::from(j) / 8.0,
                        );
                    }
                }
            }
        }
    }
    (worst, area)
}

#[test]
fn the_tin_is_on_or_above_the_surface_covers_the_field_and_keeps_its_limits() {
    let seed = std::env::var("HC_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(3, |d| d.as_nanos() as u64)
        });
    println!("seed {seed} (HC_SEED replays it)");
    let mut s = seed | 1;
    let mut next = move |n: u64| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s % n
    };
    let mut lifted = 0;
    for (k, kind) in hc_gen::Kind::ALL.into_iter().enumerate() {
        for round in 0..3 {
            let (w, d) = (2 + next(60) as u32, 2 + next(60) as u32);
            let f = field(kind, w, d, seed.wrapping_add(k as u64 * 7 + round));
            let limit = if round == 2 {
                TinLimit::Error(next(200) as f64)
            } else {
                TinLimit::Triangles(2 + next(300) as usize)
            };
            let tin = build_tin(&f, limit);
            let (worst, area) = worst_excess(&f, &tin);
            let what = format!("seed {seed} {kind:?} {w}x{d} {limit:?}");
            assert_eq!(
                tin.check(w, d),
                Ok(()),
                "{what}: the stored form's check refuses it"
            );
            assert!(
                worst <= 1e-6,
                "{what}: the surface is {worst} above the TIN"
            );
            let full = f64::from(w - 1) * f64::from(d - 1);
            assert!(
                (area - full).abs() < 1e-6 * full,
                "{what}: area {area} of {full}"
            );
            match limit {
                TinLimit::Triangles(n) => assert!(
                    tin.triangles.len() <= n.max(2),
                    "{what}: {}",
                    tin.triangles.len()
                ),
                TinLimit::Error(e) => {
                    assert!(
                        f64::from(tin.max_error) <= e,
                        "{what}: error {}",
                        tin.max_error
                    )
                }
            }
            if tin.max_lift > 0.0 {
                lifted += 1;
            }
        }
    }
    // The lift is what makes it conservative: most TINs needed one.
    assert!(lifted >= 6, "only {lifted} TINs were lifted");
}
