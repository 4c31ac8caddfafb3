//! Filling no-data samples from their valid neighbours.
//!
//! Voids are filled ring by ring from the valid data inward (a breadth-first search over the
//! 8-neighbourhood): a void sample takes the mean of its neighbours that are valid or lie on an
//! earlier ring. Each sample is visited a bounded number of times, so large voids (an ocean, a
//! radar shadow) cost O(samples), unlike repeated smoothing passes.

use std::collections::VecDeque;

use super::Values;

/// Fills every `mask[i] == true` sample; at least one sample must be valid.
pub(crate) fn fill(width: u32, depth: u32, values: &mut Values, mask: &[bool]) {
    let (w, d) = (width as usize, depth as usize);
    let mut ring = vec![u32::MAX; w * d];
    let mut queue = VecDeque::new();
    for i in 0..w * d {
        if !mask[i] {
            ring[i] = 0;
            if neighbours(i, w, d).any(|n| mask[n]) {
                queue.push_back(i);
            }
        }
    }
    let mut order = Vec::new();
    while let Some(i) = queue.pop_front() {
        for n in neighbours(i, w, d) {
            if ring[n] == u32::MAX {
                ring[n] = ring[i] + 1;
                order.push(n);
                queue.push_back(n);
            }
        }
    }
    // `order` is sorted by ring, so all earlier-ring neighbours are final when a sample is filled.
    match values {
        Values::Float(v) => {
            for &i in &order {
                let (sum, count) = neighbours(i, w, d)
                    .filter(|&n| ring[n] < ring[i])
                    .fold((0.0f64, 0u32), |(s, c), n| (s + f64::from(v[n]), c + 1));
                v[i] = (sum / f64::from(count)) as f32;
            }
        }
        Values::Int { q, .. } => {
            for &i in &order {
                let (sum, count) = neighbours(i, w, d)
                    .filter(|&n| ring[n] < ring[i])
                    .fold((0u64, 0u64), |(s, c), n| (s + u64::from(q[n]), c + 1));
                q[i] = ((sum + count / 2) / count) as u16;
            }
        }
    }
}

fn neighbours(i: usize, w: usize, d: usize) -> impl Iterator<Item = usize> {
    let (c, r) = ((i % w) as isize, (i / w) as isize);
    (-1isize..=1)
        .flat_map(move |dr| (-1isize..=1).map(move |dc| (c + dc, r + dr)))
        .filter(move |&(x, z)| {
            (x, z) != (c, r) && x >= 0 && z >= 0 && (x as usize) < w && (z as usize) < d
        })
        .map(move |(x, z)| z as usize * w + x as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_a_hole_from_its_ring() {
        let mut v = Values::Float(vec![1.0, 1.0, 1.0, 1.0, f32::NAN, 1.0, 3.0, 3.0, 3.0]);
        let mask: Vec<bool> = (0..9).map(|i| i == 4).collect();
        fill(3, 3, &mut v, &mask);
        let Values::Float(v) = v else { unreachable!() };
        assert!((v[4] - 1.75).abs() < 1e-6, "{}", v[4]);
    }

    #[test]
    fn fills_a_large_void_completely() {
        let (w, d) = (40u32, 30u32);
        let mut q = vec![0u16; (w * d) as usize];
        let mut mask = vec![true; (w * d) as usize];
        q[0] = 100;
        mask[0] = false;
        let mut v = Values::Int { q, base: 0 };
        fill(w, d, &mut v, &mask);
        let Values::Int { q, .. } = v else {
            unreachable!()
        };
        assert!(q.iter().all(|&x| x == 100));
    }
}
