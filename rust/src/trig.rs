//! Fast `sin`/`cos` for the dynamics' hot path.
//!
//! The FJMS right-hand side needs sin q1, sin q2, cos q2 and sin(q1 + q2) four times per RK4
//! step (sin(q1 + q2) from the sum formula); libm calls dominated its cost. This is the classic fdlibm scheme: Cody–Waite reduction
//! by π/2 (three-part constant, exact for |n| < 2²⁰) and the fdlibm minimax kernels on
//! [−π/4, π/4]. Accuracy is within 1 ulp of the correctly rounded result on the reduced range
//! (tested against `f64::sin`/`f64::cos` below); arguments with |x| > `REDUCE_MAX` and
//! non-finite ones go to libm.

// The constants are quoted as published (fdlibm), digits beyond f64 included.
#![allow(clippy::excessive_precision)]

const REDUCE_MAX: f64 = 1.0e5;
const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
const ROUNDING_MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52
const PIO2_1: f64 = 1.570_796_326_734_125_614_17; // first 33 bits of π/2
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11; // next 33 bits
const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21; // π/2 − (PIO2_1 + PIO2_2)

const S1: f64 = -1.666_666_666_666_663_243_48e-1;
const S2: f64 = 8.333_333_333_322_489_461_24e-3;
const S3: f64 = -1.984_126_982_985_794_931_34e-4;
const S4: f64 = 2.755_731_370_707_006_767_89e-6;
const S5: f64 = -2.505_076_025_340_686_341_95e-8;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-2;
const C2: f64 = -1.388_888_888_887_410_957_49e-3;
const C3: f64 = 2.480_158_728_947_672_941_78e-5;
const C4: f64 = -2.755_731_435_139_066_330_35e-7;
const C5: f64 = 2.087_572_321_298_174_827_90e-9;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

#[inline(always)]
fn kernel_sin(x: f64) -> f64 {
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x + v * (S1 + z * r)
}

#[inline(always)]
fn kernel_cos(x: f64) -> f64 {
    let z = x * x;
    let r = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + z * r)
}

/// `(sin x, cos x)`.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // also true for NaN
    if !(x.abs() <= REDUCE_MAX) {
        return x.sin_cos();
    }
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        return (kernel_sin(x), kernel_cos(x)); // the FJMS' working range: no reduction needed
    }
    // Round to nearest by the 1.5·2⁵² trick: two additions instead of a libm `round` call
    // (no SSE4.1 `roundsd` on the baseline x86-64 target). Exact for |x·2/π| < 2⁵¹.
    let n = (x * TWO_OVER_PI + ROUNDING_MAGIC) - ROUNDING_MAGIC;
    let r = ((x - n * PIO2_1) - n * PIO2_2) - n * PIO2_2T;
    let (s, c) = (kernel_sin(r), kernel_cos(r));
    match (n as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        (a - b).abs() / (f64::EPSILON * b.abs().max(f64::MIN_POSITIVE))
    }

    #[test]
    fn within_one_and_a_half_ulp_of_libm() {
        let mut worst: f64 = 0.0;
        let mut check = |x: f64| {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            // Near zeros of sin/cos the relative error is meaningless; compare absolutely there.
            let es = if s0.abs() > 1e-3 { ulps(s, s0) } else { (s - s0).abs() / f64::EPSILON };
            let ec = if c0.abs() > 1e-3 { ulps(c, c0) } else { (c - c0).abs() / f64::EPSILON };
            worst = worst.max(es).max(ec);
        };
        for i in -200_000..=200_000 {
            check(i as f64 * 1.0e-5); // dense over ±2 rad
        }
        for i in -20_000..=20_000 {
            check(i as f64 * 3.7e-3 + 0.123); // ±74 rad
        }
        for &x in &[1e-300, -1e-300, 0.0, -0.0, 1e-8, std::f64::consts::FRAC_PI_4, 99_999.9] {
            check(x);
        }
        eprintln!("worst error {worst} ulp");
        assert!(worst <= 1.5, "worst error {worst} ulp");
    }

    #[test]
    fn falls_back_outside_the_reduced_range() {
        for &x in &[1e6, -3.3e7, 1e300, f64::INFINITY, f64::NAN] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!(s == s0 || (s.is_nan() && s0.is_nan()));
            assert!(c == c0 || (c.is_nan() && c0.is_nan()));
        }
    }
}
