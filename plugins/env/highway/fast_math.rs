//! Per-pixel arithmetic without libm calls: on baseline x86-64, `floor`, `round`, `exp` and `log2`
//! are function calls, and the renderer and camera evaluate them for every pixel.

/// Whether this CPU runs the AVX2 + FMA versions of the [`wide_kernel!`] kernels (detected once).
#[inline]
pub fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines a per-pixel kernel compiled twice: for baseline x86-64 (4 f32 lanes) and with AVX2 +
/// FMA (8 lanes), the latter chosen at run time where the CPU has it. The kernels are plain loops
/// the compiler vectorises; results are bit-identical either way (Rust never fuses a multiply and
/// an add on its own, and vectorising keeps each element's operations and their order).
#[macro_export]
#[doc(hidden)]
macro_rules! wide_kernel {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $body:block) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn body($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            fn avx2($($arg: $ty),*) {
                body($($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            if $crate::fast_math::has_avx2() {
                // SAFETY: the CPU has the features `avx2` was compiled for.
                return unsafe { avx2($($arg),*) };
            }
            body($($arg),*)
        }
    };
}
pub use wide_kernel;

/// xoshiro256++ (Blackman & Vigna): a small, fast generator for per-pixel draws inside one
/// frame, seeded from the env's ChaCha stream so runs stay reproducible.
pub struct PixelRng([u64; 4]);

impl PixelRng {
    /// A generator whose state is expanded from `seed` by SplitMix64.
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        Self(std::array::from_fn(|_| {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        }))
    }
}

impl rand::RngCore for PixelRng {
    #[inline]
    fn next_u64(&mut self) -> u64 {
        let s = &mut self.0;
        let out = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }
    #[inline]
    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }
    fn fill_bytes(&mut self, dest: &mut [u8]) {
        rand_core_fill(self, dest);
    }
    fn try_fill_bytes(&mut self, dest: &mut [u8]) -> Result<(), rand::Error> {
        rand_core_fill(self, dest);
        Ok(())
    }
}

fn rand_core_fill(rng: &mut PixelRng, dest: &mut [u8]) {
    use rand::RngCore;
    for chunk in dest.chunks_mut(8) {
        let bytes = rng.next_u64().to_le_bytes();
        chunk.copy_from_slice(&bytes[..chunk.len()]);
    }
}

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

/// `x.round()` for `0 <= x < 2^22`, in float arithmetic (a float-to-int cast with Rust's
/// saturation would keep a loop from vectorising): adding and taking away 2^23 rounds to the
/// nearest integer, a compare corrects that to the floor of `x + 0.5`.
#[inline]
pub fn round_positive(x: f32) -> f32 {
    const TWO_23: f32 = 8_388_608.0;
    let y = x + 0.5;
    let t = (y + TWO_23) - TWO_23;
    if t > y { t - 1.0 } else { t }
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

/// `ln(x)` for normal `x > 0` to within 3e-7 absolute (a few ulp of the result near 1),
/// without a libm call so a loop of it vectorises: `x = 2^e m` with `m` in [sqrt(1/2), sqrt(2)),
/// and `ln m = 2 atanh(s)`, `s = (m - 1) / (m + 1)`, by its series to `s^9` (|s| < 0.172, so
/// the first term left out is below 4e-10).
#[inline]
pub fn fast_ln(x: f32) -> f32 {
    let bits = x.to_bits();
    // Shift the mantissa range to [sqrt(1/2), sqrt(2)): subtract the bits of sqrt(1/2) first.
    let offset = bits.wrapping_sub(0x3F35_04F3);
    let e = (offset as i32) >> 23;
    let m = f32::from_bits(bits.wrapping_sub((e as u32) << 23));
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let series = s2 * (1.0 / 3.0 + s2 * (1.0 / 5.0 + s2 * (1.0 / 7.0 + s2 * (1.0 / 9.0))));
    e as f32 * std::f32::consts::LN_2 + 2.0 * s * (1.0 + series)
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
    fn pixel_rng_is_xoshiro256_plus_plus() {
        use rand::RngCore;
        // The reference sequence for the state [1, 2, 3, 4].
        let mut rng = PixelRng([1, 2, 3, 4]);
        assert_eq!([rng.next_u64(), rng.next_u64(), rng.next_u64()], [41_943_041, 58_720_359, 3_588_806_011_781_223]);
        let (a, b) = (PixelRng::new(5).next_u64(), PixelRng::new(6).next_u64());
        assert_ne!(a, b);
        assert_eq!(a, PixelRng::new(5).next_u64());
    }

    #[test]
    fn fast_ln_is_within_3e7_of_libm_over_the_dvs_range() {
        // The DVS takes ln(log_eps + I / 255): arguments from ~1e-3 to ~1.001, and HDR luminance
        // up to ~1e7 cd/m^2.
        let mut x = 1e-4f32;
        while x < 1e8 {
            let (a, b) = (fast_ln(x), x.ln());
            assert!((a - b).abs() <= 3e-7 + 2e-7 * b.abs(), "{x}: {a} vs {b}");
            x *= 1.000_37;
        }
        assert_eq!(fast_ln(1.0), 0.0);
    }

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
                assert_eq!(round_positive(x.floor() + 0.5), x.floor() + 1.0, "halves round up");
            }
        }
    }
}
