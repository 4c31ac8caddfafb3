//! The sRGB transfer function (IEC 61966-2-1), the one place it is written: textures are
//! stored and images written in sRGB; filtering, shading and blending happen in linear light.

use std::sync::OnceLock;

/// An 8-bit sRGB channel in linear light (0..1), by a table of the 256 values.
#[inline]
pub fn to_linear(c: u8) -> f32 {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| decode(i as f32 / 255.0)))[usize::from(c)]
}

/// Linear light to an 8-bit sRGB channel, exactly (`powf`; clamped to 0..1 first, NaN to 0).
pub fn from_linear(l: f32) -> u8 {
    let l = l.clamp(0.0, 1.0);
    let c = if l <= 0.003_130_8 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    (c * 255.0 + 0.5) as u8
}

/// The decoding curve on 0..1.
fn decode(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::{from_linear, to_linear};

    #[test]
    fn every_byte_survives_the_round_trip_and_the_ends_hold() {
        for c in 0..=255u8 {
            assert_eq!(from_linear(to_linear(c)), c);
        }
        assert_eq!((to_linear(0), to_linear(255)), (0.0, 1.0));
        assert_eq!(
            (from_linear(-1.0), from_linear(7.0), from_linear(f32::NAN)),
            (0, 255, 0)
        );
        // The curve's linear toe and its knee.
        assert!((to_linear(10) - 10.0 / 255.0 / 12.92).abs() < 1e-9);
        assert_eq!(from_linear(0.5), 188);
    }
}
