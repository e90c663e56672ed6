//! Per-pixel arithmetic without libm calls: on baseline x86-64, `floor`, `round`, `exp` and `log2`
//! are function calls, and the renderer and camera evaluate them for every pixel.

/// `x.floor()` for |x| < 2^31.
#[inline]
pub fn fast_floor(x: f32) -> f32 {
    let t = x as i32 as f32;
    if t > x { t - 1.0 } else { t }
}

/// `x.rem_euclid(m)` for `m > 0` and |x / m| < 2^31.
#[inline]
pub fn fast_rem(x: f32, m: f32) -> f32 {
    x - m * fast_floor(x / m)
}

/// Hermite step: 0 below `e0`, 1 above `e1`, smooth between.
#[inline]
pub fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// `x.round()` for `x >= 0`.
#[inline]
pub fn round_positive(x: f32) -> f32 {
    (x + 0.5) as u32 as f32
}

/// `e^x` for `x <= 0` to about 2e-4 relative error, without a libm call (fog is evaluated per pixel).
#[inline]
pub fn fast_exp(x: f32) -> f32 {
    if x < -80.0 {
        return 0.0;
    }
    // 2^(x log2 e) = 2^i * 2^f with f in [0, 1): a cubic for 2^f, the exponent set by bits.
    let y = x * std::f32::consts::LOG2_E;
    let i = fast_floor(y);
    let f = y - i;
    let p = 1.0 + f * (0.695_976_1 + f * (0.224_940_2 + f * 0.079_083_8));
    f32::from_bits(((i as i32 + 127) as u32) << 23) * p
}

/// `log2(x)` for `x > 0` to about 0.01 (a histogram bin is 0.28 EV), from the float's bits.
#[inline]
pub fn fast_log2(x: f32) -> f32 {
    let bits = x.to_bits();
    let exponent = ((bits >> 23) & 255) as f32 - 127.0;
    let m = f32::from_bits((bits & 0x007F_FFFF) | 0x3F80_0000);
    exponent + (m - 1.0) * (1.346_4 - 0.346_4 * (m - 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_matches_its_libm_counterpart() {
        for i in -3000..3000 {
            let x = i as f32 * 0.0137;
            assert_eq!(fast_floor(x), x.floor(), "{x}");
            assert!((fast_rem(x, 4.0) - x.rem_euclid(4.0)).abs() < 1e-4, "{x}");
            if x <= 0.0 {
                let (a, b) = (fast_exp(x), x.exp());
                assert!((a - b).abs() <= 3e-4 * b + 1e-30, "{x}: {a} vs {b}");
            } else {
                assert!((fast_log2(x) - x.log2()).abs() < 0.02, "{x}");
                assert_eq!(round_positive(x), x.round());
            }
        }
    }
}
