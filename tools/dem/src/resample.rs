//! Geographic grids: metres per degree, and resampling to square cells.

use super::Values;

/// Metres per degree of longitude and of latitude at `lat_deg` on the WGS 84 ellipsoid
/// (the usual series in the latitude; error well under a metre per degree).
pub(crate) fn metres_per_degree(lat_deg: f64) -> (f64, f64) {
    let phi = lat_deg.to_radians();
    let lon = 111_412.84 * phi.cos() - 93.5 * (3.0 * phi).cos() + 0.118 * (5.0 * phi).cos();
    let lat = 111_132.92 - 559.82 * (2.0 * phi).cos() + 1.175 * (4.0 * phi).cos()
        - 0.0023 * (6.0 * phi).cos();
    (lon, lat)
}

/// Size of `size` resampled to square cells of the finer of `dx` and `dz`.
pub(crate) fn square_size((width, depth): (u32, u32), dx: f64, dz: f64) -> (u32, u32) {
    if dz > dx {
        (width, (f64::from(depth - 1) * dz / dx).floor() as u32 + 1)
    } else {
        ((f64::from(width - 1) * dx / dz).floor() as u32 + 1, depth)
    }
}

/// Resamples a grid with spacing `dx` (columns) by `dz` (rows) to square cells of the finer
/// spacing, interpolating linearly along the coarser axis. Returns `(cell, values, W, D)`.
pub(crate) fn to_square(
    width: u32,
    depth: u32,
    values: &Values,
    dx: f64,
    dz: f64,
) -> (f64, Vec<f32>, u32, u32) {
    let get = |c: usize, r: usize| -> f64 {
        let i = r * width as usize + c;
        match values {
            Values::Int { q, base } => f64::from(*base) + f64::from(q[i]),
            Values::Float(v) => f64::from(v[i]),
        }
    };
    let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
    if dz > dx {
        // Rows are farther apart: more rows.
        let new_d = square_size((width, depth), dx, dz).1;
        let mut out = Vec::with_capacity(width as usize * new_d as usize);
        for r in 0..new_d {
            let z = f64::from(r) * dx / dz;
            let r0 = (z.floor() as usize).min(depth as usize - 1);
            let r1 = (r0 + 1).min(depth as usize - 1);
            let t = z - r0 as f64;
            out.extend((0..width as usize).map(|c| lerp(get(c, r0), get(c, r1), t) as f32));
        }
        (dx, out, width, new_d)
    } else {
        let new_w = square_size((width, depth), dx, dz).0;
        let mut out = Vec::with_capacity(new_w as usize * depth as usize);
        for r in 0..depth as usize {
            out.extend((0..new_w).map(|c| {
                let x = f64::from(c) * dz / dx;
                let c0 = (x.floor() as usize).min(width as usize - 1);
                let c1 = (c0 + 1).min(width as usize - 1);
                lerp(get(c0, r), get(c1, r), x - c0 as f64) as f32
            }));
        }
        (dz, out, new_w, depth)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degree_lengths_are_plausible() {
        let (lon, lat) = metres_per_degree(0.0);
        assert!((lon - 111_319.5).abs() < 1.0 && (lat - 110_574.0).abs() < 2.0);
        let (lon60, _) = metres_per_degree(60.0);
        assert!((lon60 - 55_800.0).abs() < 100.0);
    }

    #[test]
    fn resampling_keeps_the_surface_along_the_axis() {
        let v = Values::Float(vec![0.0, 10.0, 20.0, 30.0, 40.0, 50.0]); // 2 columns x 3 rows
        let (cell, out, w, d) = to_square(2, 3, &v, 1.0, 2.0);
        assert_eq!((cell, w, d), (1.0, 2, 5));
        assert_eq!(
            out,
            vec![0.0, 10.0, 10.0, 20.0, 20.0, 30.0, 30.0, 40.0, 40.0, 50.0]
        );
    }
}
