//! Fast `ln` and `exp` for `f64`, written so that a loop over a slice vectorises
//! (no table look-ups, no int↔float conversion instruction, selects instead of
//! branches).
//!
//! Why by hand: `f64::ln` calls libm once per sample and does not vectorise;
//! the log of every sample is a third of the OLS fit's cost. The algorithm is
//! fdlibm's `e_log.c` (Sun Microsystems, 1993): `x = 2^k (1 + f)` with
//! `sqrt(2)/2 <= 1 + f < sqrt(2)`, `s = f / (2 + f)`, `log(1+f) = f - f²/2 +
//! s (f²/2 + R(s²))` with fdlibm's degree-14 minimax polynomial `R` (coefficients
//! Lg1..Lg7), and `k ln 2` split into a high and a low part. fdlibm bounds the
//! error by 1 ulp; the test `fastlog_max_relative_error` measures it.
//!
//! Domain: the callers clamp samples to a positive floor (`min_signal`) first, so
//! zero, negative, subnormal, NaN and infinite inputs never reach it; for those
//! the result is meaningless (not an error).

// fdlibm's constants, kept digit for digit as published.
#![allow(clippy::excessive_precision)]

const LG1: f64 = 6.666666666666735130e-01;
const LG2: f64 = 3.999999999940941908e-01;
const LG3: f64 = 2.857142874366239149e-01;
const LG4: f64 = 2.222219843214978396e-01;
const LG5: f64 = 1.818357216161805012e-01;
const LG6: f64 = 1.531383769920937332e-01;
const LG7: f64 = 1.479819860511658591e-01;
const LN2_HI: f64 = 6.93147180369123816490e-01;
const LN2_LO: f64 = 1.90821492927058770002e-10;

/// `ln(x)` for positive normal finite `x`, within about 1 ulp.
#[inline(always)]
pub fn fast_ln(x: f64) -> f64 {
    let bits = x.to_bits();
    // Exponent as a float without an int→float instruction: put the biased
    // exponent into the mantissa of 2^52 and subtract.
    let e_biased = f64::from_bits(0x4330_0000_0000_0000 | (bits >> 52)) - 4_503_599_627_370_496.0;
    // Mantissa in [1, 2).
    let m = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | 0x3FF0_0000_0000_0000);
    let big = m > std::f64::consts::SQRT_2;
    let m = if big { m * 0.5 } else { m };
    let k = e_biased - 1023.0 + if big { 1.0 } else { 0.0 };
    let f = m - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    k * LN2_HI - ((hfsq - (s * (hfsq + r) + k * LN2_LO)) - f)
}

const LOG2E: f64 = std::f64::consts::LOG2_E;
/// 1.5 · 2^52: adding it rounds a float of magnitude < 2^51 to an integer held
/// in the low mantissa bits.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// `exp(x)` for `x` in [−708, 709], within about 2 ulp; outside that range the
/// argument is clamped (result saturates to ~1e-308 / ~8e307). Used for the WLS
/// weights. Cody–Waite reduction `x = n ln2 + r`, |r| ≤ ln2/2, then the degree-13
/// Taylor polynomial of `e^r` (truncation < 2e-17), then `2^n` by building the
/// exponent bits.
#[inline(always)]
pub fn fast_exp(x: f64) -> f64 {
    let x = x.clamp(-708.0, 709.0);
    let t = x * LOG2E + ROUND_MAGIC;
    let n = t - ROUND_MAGIC; // round(x / ln 2) as a float
    let bits_n = t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits()); // the same integer, as bits
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 6_227_020_800.0; // 1/13!
    for k in (1..13).rev() {
        p = p * r + INV_FACT[k];
    }
    let er = p * r + 1.0;
    let scale = f64::from_bits(bits_n.wrapping_add(1023) << 52);
    er * scale
}

const INV_FACT: [f64; 13] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fastlog_max_relative_error() {
        // Dense sweep over the ranges met in practice (1e-4 .. 1e5, signal
        // intensities) plus the extremes of the normal range and exact powers
        // of two, against libm's ln (itself correctly rounded to < 1 ulp).
        let mut worst: f64 = 0.0;
        let mut check = |x: f64| {
            let a = fast_ln(x);
            let b = x.ln();
            let err = if b == 0.0 {
                (a - b).abs()
            } else {
                ((a - b) / b).abs()
            };
            worst = worst.max(err);
        };
        let n = 2_000_000;
        for i in 0..n {
            let t = i as f64 / n as f64;
            check(10f64.powf(-4.0 + 9.0 * t));
        }
        for i in 0..100_000 {
            check(1.0 + (i as f64 - 50_000.0) * 1e-7); // near 1, where ln is tiny
        }
        for e in -1020..1020 {
            check(2f64.powi(e));
            check(2f64.powi(e) * std::f64::consts::SQRT_2);
            check(2f64.powi(e) * 1.999_999_999);
        }
        check(f64::MIN_POSITIVE);
        check(f64::MAX);
        assert!(worst < 4.0 * f64::EPSILON, "max relative error {worst:e}");
        assert_eq!(fast_ln(1.0), 0.0);
    }

    #[test]
    fn fastexp_max_relative_error() {
        let mut worst: f64 = 0.0;
        let n = 2_000_000;
        for i in 0..=n {
            let x = -700.0 + 1400.0 * i as f64 / n as f64;
            let (a, b) = (fast_exp(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        for i in 0..100_000 {
            let x = (i as f64 - 50_000.0) * 1e-5;
            let (a, b) = (fast_exp(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 4.0 * f64::EPSILON, "max relative error {worst:e}");
        assert_eq!(fast_exp(0.0), 1.0);
    }
}
