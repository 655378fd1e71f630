//! The concrete noise's logarithm and exponential (`noise.rs`) against f64's, in ulps, over the
//! ranges the draws and masks use.

use crate::noise::{exp_nonpositive, ln_positive, logistic, uniforms};

/// `got`'s distance from `want` in units of f32's spacing at `want`.
fn ulps(got: f32, want: f64) -> f64 {
    let w = want as f32;
    let spacing = f64::from(f32::from_bits(w.abs().to_bits() + 1) - w.abs());
    (f64::from(got) - want).abs() / spacing
}

#[test]
fn the_logarithm_is_within_1_ulp_from_the_least_normal_float_to_the_largest() {
    let mut worst = (0.0f64, 0.0f32);
    // Every 97th f32 bit pattern of the positive normal range, and a dense grid around 1.
    let patterns = (f32::MIN_POSITIVE.to_bits()..f32::MAX.to_bits())
        .step_by(97)
        .map(f32::from_bits);
    let near_one = (0..200_000).map(|i| 0.5 + i as f32 * 1e-5);
    for x in patterns.chain(near_one) {
        let e = ulps(ln_positive(x), f64::from(x).ln());
        if e > worst.0 {
            worst = (e, x);
        }
    }
    assert!(worst.0 <= 1.0, "{} ulp at {}", worst.0, worst.1);
    assert_eq!(ln_positive(1.0), 0.0);
    assert_eq!(ln_positive(0.0), f32::NEG_INFINITY);
}

#[test]
fn the_exponential_is_within_1_ulp_on_minus_87_to_0_and_0_below() {
    let mut worst = (0.0f64, 0.0f32);
    for i in 0..=2_000_000 {
        let x = -87.0 * i as f32 / 2_000_000.0;
        let e = ulps(exp_nonpositive(x), f64::from(x).exp());
        if e > worst.0 {
            worst = (e, x);
        }
    }
    assert!(worst.0 <= 1.0, "{} ulp at {}", worst.0, worst.1);
    assert_eq!(exp_nonpositive(0.0), 1.0);
    assert_eq!(exp_nonpositive(-87.5), 0.0);
    assert_eq!(exp_nonpositive(f32::NEG_INFINITY), 0.0);
}

#[test]
fn a_logistic_draw_is_the_original_formula() {
    // log(u + eps) - log(1 - u + eps), the original's `eps` 1e-7 and none, over [0, 1).
    for eps in [1e-7f32, 0.0] {
        for i in 0..100_000 {
            let u = i as f32 / 100_000.0;
            let (u64_, e64) = (f64::from(u), f64::from(eps));
            let want = (u64_ + e64).ln() - (1.0 - u64_ + e64).ln();
            let got = logistic(u, eps);
            if eps == 0.0 && u == 0.0 {
                assert_eq!(got, f32::NEG_INFINITY);
                continue;
            }
            // The quotient's rounding (half an ulp of a value near 1 / (1 - u)) comes first.
            assert!(
                (f64::from(got) - want).abs() <= 4e-7 * want.abs().max(1.0),
                "eps {eps}, u {u}: {got} against {want}"
            );
        }
    }
}

#[test]
fn uniforms_are_one_random_f32_per_word_in_order() {
    use il_core::SeededRng;
    use rand::{Rng, RngExt, SeedableRng};
    // From the stream's start and after draws of other widths (a u64 spans two words).
    for skip in [0usize, 1, 3, 15, 16, 17] {
        let (mut a, mut b) = (SeededRng::seed_from_u64(7), SeededRng::seed_from_u64(7));
        for _ in 0..skip {
            a.next_u32();
            b.next_u32();
        }
        let _ = (a.next_u64(), b.next_u64());
        for count in [0usize, 1, 5, 64, 1001] {
            let want: Vec<u32> = (0..count).map(|_| a.random::<f32>().to_bits()).collect();
            let got: Vec<u32> = uniforms(&mut b, count).into_iter().map(f32::to_bits).collect();
            assert_eq!(got, want, "{count} after {skip} words");
            assert_eq!(a.next_u32(), b.next_u32(), "the stream goes on alike");
        }
    }
}
