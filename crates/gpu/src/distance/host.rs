//! Pass 2 on the host: `distance.frag` over a whole frame on the CPU, from pass 1's surface
//! image (coverage and facing, dz/dx, dz/dy, depth) read back, equal bit for bit to its twin
//! [`crate::twin::distance_frag`] on every pixel (tested below on random images, borders,
//! back faces, clamped depths and uncovered texels included).
//!
//! Why: on a CPU implementation of Vulkan (lavapipe) pass 2 is a full-screen fragment shader
//! on the same cores as the casters, and its nine texel fetches a pixel through the generic
//! sampler path cost more than the rest of the module (measured: 2026-12-17, Puget Sound
//! flyover, level 3, 800x600, sequential: 58 ms a frame for the two passes against 30-35 for
//! pass 1 alone). Here each neighbour's depth is inverted once a pixel (not once a neighbour)
//! and the 3x3 minimum runs over rows the compiler vectorises. The neighbourhood, the
//! snapping guard and the margin are the shader's: this is where the work runs, not what it
//! computes.
//!
//! The arithmetic, term by term as the twin orders it: a neighbour `q` of pixel `p` offers
//! `((z_q + g_x ox) + g_y oy) - snap_q` with `(ox, oy) = p - q` in {-1, 0, 1}^2, so its
//! products are exact (`g * 1 = g`, `g * -1 = -g`, `z + g * 0 = z`): the sums below skip them
//! and get the same bits. Border pixels, whose neighbours the shader clamps, go through the
//! twin itself.

use glam::Vec3;

use crate::twin::{DistancePush, distance_frag};

/// One row of the surface image, laid out for the 3x3 minimum: per texel the view depth
/// lowered by its snapping guard (`z - snap`, +inf where not covered) split as `z` and
/// `snap`, the gradient, and flags (bit 0 covered, bit 1 covered with a clamped depth).
#[derive(Default)]
struct Row {
    z: Vec<f32>,
    snap: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
    flags: Vec<u8>,
}

const COVERED: u8 = 1;
const CLAMPED: u8 = 2;
/// The texel's own flag: its frontmost surface is a back face (the ray starts inside).
const BACK: u8 = 4;

impl Row {
    /// Makes the row `w` texels long.
    fn fit(&mut self, w: usize) {
        self.z.resize(w, 0.0);
        self.snap.resize(w, 0.0);
        self.gx.resize(w, 0.0);
        self.gy.resize(w, 0.0);
        self.flags.resize(w, 0);
    }

    /// Fills the row from `texels` (one image row) as `distance.frag` reads them.
    #[inline(always)]
    fn fill(&mut self, texels: &[[f32; 4]], pc: &DistancePush) {
        let (near, far, eq1, guard) = (pc.lens[2], pc.margin[2], pc.lens[3] > 0.5, pc.snap[0]);
        let n = texels.len();
        let (z, snap, gx, gy, flags) = (
            &mut self.z[..n],
            &mut self.snap[..n],
            &mut self.gx[..n],
            &mut self.gy[..n],
            &mut self.flags[..n],
        );
        for (i, s) in texels.iter().enumerate() {
            // All four loaded whatever the texel holds (the compiler then deinterleaves them
            // with shuffles instead of masked gathers).
            let [r, g1, g2, d] = *s;
            let covered = r > 0.5;
            let clamped = if eq1 { d <= 0.0 } else { d >= 1.0 };
            let depth = if eq1 {
                near * far / (far - d * (far - near))
            } else {
                near / d
            };
            let guarded = (g1.abs() + g2.abs()) * guard;
            // Not covered: +inf offers nothing to the minimum (its gradient is zeroed so that
            // inf + g stays inf), as the shader skips such a neighbour.
            z[i] = if covered { depth } else { f32::INFINITY };
            gx[i] = if covered { g1 } else { 0.0 };
            gy[i] = if covered { g2 } else { 0.0 };
            snap[i] = if covered { guarded } else { 0.0 };
            flags[i] = (u8::from(covered) * COVERED)
                | (u8::from(covered && clamped) * CLAMPED)
                | (u8::from(r > 1.5) * BACK);
        }
    }
}

/// The three terms a neighbour row offers the pixels of the row `oy` below it (`oy` = +1: the
/// row above; 0: the pixel's own row; -1: the row below), for the `n` interior pixels
/// `1..=n`, folded into `lo` (minimum) and `fl` (flags, or-ed).
#[inline(always)]
fn fold_row(r: &Row, oy: f32, lo: &mut [f32], fl: &mut [u8]) {
    let n = lo.len();
    let fl = &mut fl[..n];
    // Neighbour x - 1 has ox = +1, x has 0, x + 1 has -1.
    let (zl, zc, zr) = (&r.z[..n], &r.z[1..=n], &r.z[2..n + 2]);
    let (xl, xr) = (&r.gx[..n], &r.gx[2..n + 2]);
    let (yl, yc, yr) = (&r.gy[..n], &r.gy[1..=n], &r.gy[2..n + 2]);
    let (sl, sc, sr) = (&r.snap[..n], &r.snap[1..=n], &r.snap[2..n + 2]);
    let (fa, fb, fc) = (&r.flags[..n], &r.flags[1..=n], &r.flags[2..n + 2]);
    for i in 0..n {
        // `z + g_y * oy` with oy in {-1, 0, 1} is `z - g_y`, `z` or `z + g_y`, bit for bit.
        let (l, c, rt) = if oy > 0.5 {
            (
                ((zl[i] + xl[i]) + yl[i]) - sl[i],
                (zc[i] + yc[i]) - sc[i],
                ((zr[i] - xr[i]) + yr[i]) - sr[i],
            )
        } else if oy < -0.5 {
            (
                ((zl[i] + xl[i]) - yl[i]) - sl[i],
                (zc[i] - yc[i]) - sc[i],
                ((zr[i] - xr[i]) - yr[i]) - sr[i],
            )
        } else {
            (
                (zl[i] + xl[i]) - sl[i],
                zc[i] - sc[i],
                (zr[i] - xr[i]) - sr[i],
            )
        };
        lo[i] = lo[i].min(l).min(c).min(rt);
        fl[i] |= fa[i] | fb[i] | fc[i];
    }
}

/// The buffers [`distance_image`] works in, kept from frame to frame by its caller (sized on
/// first use and when the width changes: no allocation a frame).
#[derive(Default)]
pub struct Scratch {
    /// Rows y - 1, y and y + 1 of the surface image, rolling.
    rows: [Row; 3],
    /// `x tan_x` of each interior column's ray direction.
    xs: Vec<f32>,
    /// The 3x3 minimum and the or-ed flags of one row's interior pixels.
    lo: Vec<f32>,
    fl: Vec<u8>,
}

/// `distance.frag` for every pixel of a `width x height` frame from pass 1's `surface`
/// image (row-major), into `out`: bit for bit what [`distance_frag`] gives each pixel.
pub fn distance_image(
    surface: &[[f32; 4]],
    width: u32,
    height: u32,
    pc: &DistancePush,
    out: &mut [f32],
    scratch: &mut Scratch,
) {
    assert!(
        surface.len() >= width as usize * height as usize
            && out.len() >= width as usize * height as usize,
        "distance_image: buffers smaller than the frame"
    );
    // The same code compiled for the widest vectors the CPU has (no fused multiply-adds:
    // Rust never contracts, so every variant gives the same bits).
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F.
            return unsafe { image_avx512(surface, width, height, pc, out, scratch) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { image_avx2(surface, width, height, pc, out, scratch) };
        }
    }
    image(surface, width, height, pc, out, scratch);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn image_avx512(
    s: &[[f32; 4]],
    w: u32,
    h: u32,
    pc: &DistancePush,
    out: &mut [f32],
    scratch: &mut Scratch,
) {
    image(s, w, h, pc, out, scratch);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn image_avx2(
    s: &[[f32; 4]],
    w: u32,
    h: u32,
    pc: &DistancePush,
    out: &mut [f32],
    scratch: &mut Scratch,
) {
    image(s, w, h, pc, out, scratch);
}

#[inline(always)]
fn image(
    surface: &[[f32; 4]],
    width: u32,
    height: u32,
    pc: &DistancePush,
    out: &mut [f32],
    scratch: &mut Scratch,
) {
    let (w, h) = (width as usize, height as usize);
    let twin = |out: &mut [f32], x: usize, y: usize| {
        out[y * w + x] = distance_frag(surface, width, x as u32, y as u32, pc);
    };
    if w < 3 || h < 3 {
        for y in 0..h {
            for x in 0..w {
                twin(out, x, y);
            }
        }
        return;
    }
    // The border, whose neighbours the shader clamps: the twin, pixel by pixel.
    for x in 0..w {
        twin(out, x, 0);
        twin(out, x, h - 1);
    }
    for y in 1..h - 1 {
        twin(out, 0, y);
        twin(out, w - 1, y);
    }
    let n = w - 2;
    // `x tan_x` of each interior column's ray direction `(x tan_x, y tan_y, 1)`, as the
    // shader forms it.
    let Scratch { rows, xs, lo, fl } = scratch;
    xs.clear();
    xs.extend((1..=n).map(|px| ((px as f32 + 0.5) * pc.pixel[0] - 1.0) * pc.lens[0]));
    lo.resize(n, 0.0);
    fl.resize(n, 0);
    for r in rows.iter_mut() {
        r.fit(w);
    }
    let texels = |y: usize| &surface[y * w..(y + 1) * w];
    rows[0].fill(texels(0), pc);
    rows[1].fill(texels(1), pc);
    let (m_rel, m_abs, m_quad) = (pc.margin[0], pc.margin[1], pc.margin[3]);
    for y in 1..h - 1 {
        // rows[(y - 1) % 3], rows[y % 3] and rows[(y + 1) % 3] hold rows y - 1, y, y + 1.
        rows[(y + 1) % 3].fill(texels(y + 1), pc);
        lo.fill(f32::INFINITY);
        fl.fill(0);
        fold_row(&rows[(y - 1) % 3], 1.0, lo, fl);
        fold_row(&rows[y % 3], 0.0, lo, fl);
        fold_row(&rows[(y + 1) % 3], -1.0, lo, fl);
        let yv = ((y as f32 + 0.5) * pc.pixel[1] - 1.0) * pc.lens[1];
        let own = &rows[y % 3].flags[1..=n];
        let dst = &mut out[y * w + 1..y * w + 1 + n];
        let (lo, fl, xs) = (&lo[..n], &fl[..n], &xs[..n]);
        for i in 0..n {
            let t = lo[i] * Vec3::new(xs[i], yv, 1.0).length();
            let start = (t - (m_rel * t + m_abs + m_quad * t * t)).max(0.0);
            let f = fl[i];
            dst[i] = if own[i] & BACK != 0 {
                -1.0
            } else if f & COVERED == 0 {
                f32::INFINITY
            } else if f & CLAMPED != 0 || own[i] & COVERED == 0 {
                0.0
            } else {
                start
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::distance_image;
    use crate::twin::{DepthMode, DistancePush, distance_frag};
    use glam::DVec3;
    use hc_cast::Camera;

    /// xorshift64*: fresh inputs each run (seeded from the clock, printed to replay).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn unit(&mut self) -> f32 {
            (self.next() >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    /// A surface image like pass 1's: patches of planes (smooth depth, constant gradient)
    /// with uncovered holes, back faces, depths clamped at the far or near end, and a few
    /// texels of noise — every branch of the shader on some pixel.
    fn surface(rng: &mut Rng, w: usize, h: usize, eq1: bool) -> Vec<[f32; 4]> {
        let mut s = vec![[0f32; 4]; w * h];
        let patches = 1 + (rng.next() % 6) as usize;
        for _ in 0..patches {
            let (x0, y0) = ((rng.next() as usize) % w, (rng.next() as usize) % h);
            let (pw, ph) = (1 + (rng.next() as usize) % w, 1 + (rng.next() as usize) % h);
            let base = 0.02 + rng.unit() * 0.9;
            let (gx, gy) = ((rng.unit() - 0.5) * 40.0, (rng.unit() - 0.5) * 40.0);
            let back = rng.next().is_multiple_of(7);
            for y in y0..(y0 + ph).min(h) {
                for x in x0..(x0 + pw).min(w) {
                    let d = base + 1e-3 * (rng.unit() - 0.5);
                    s[y * w + x] = [if back { 2.0 } else { 1.0 }, gx, gy, d];
                }
            }
        }
        for t in s.iter_mut() {
            match rng.next() % 97 {
                0 => *t = [0.0; 4],
                1 => t[3] = if eq1 { 0.0 } else { 1.0 },
                2 => *t = [1.0, (rng.unit() - 0.5) * 1e4, rng.unit() * 1e-6, rng.unit()],
                _ => {}
            }
        }
        s
    }

    #[test]
    fn host_pass_2_equals_the_twin_on_every_pixel() {
        let seed = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(11, |d| d.as_nanos() as u64)
            | 1;
        println!("seed {seed}");
        let mut rng = Rng(seed);
        let mut checked = 0usize;
        // One scratch for every frame size, as the module keeps one.
        let mut scratch = super::Scratch::default();
        for round in 0..60 {
            let (w, h) = (1 + (rng.next() % 70) as u32, 1 + (rng.next() % 50) as u32);
            let eq1 = round % 3 == 2;
            let cam = Camera::look_at(
                DVec3::new(0.0, 50.0, 0.0),
                DVec3::new(30.0, 0.0, 80.0),
                20.0 + 60.0 * f64::from(rng.unit()),
                w,
                h,
            )
            .unwrap();
            let mode = if eq1 {
                DepthMode::Eq1 {
                    near: 0.5,
                    far: 1e5,
                }
            } else {
                DepthMode::ReverseZ { near: 1e-2 }
            };
            let mut pc = DistancePush::new(&cam, mode, 1e-4 * rng.unit(), rng.unit(), 8);
            pc.margin[3] = 1e-7 * rng.unit();
            let s = surface(&mut rng, w as usize, h as usize, eq1);
            let mut out = vec![f32::NAN; (w * h) as usize];
            distance_image(&s, w, h, &pc, &mut out, &mut scratch);
            for py in 0..h {
                for px in 0..w {
                    let want = distance_frag(&s, w, px, py, &pc);
                    let got = out[(py * w + px) as usize];
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "seed {seed} round {round} ({w}x{h}) pixel ({px}, {py}): host {got}, twin {want}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 10_000, "only {checked} pixels compared");
    }
}
