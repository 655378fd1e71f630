//! The dropout sites of one stochastic pass: MC dropout masks, and concrete dropout's logistic
//! noise (training) or relaxed masks (predictions), drawn from the learner's seeded streams.

use il_core::SeededRng;

use crate::config::DropoutConfig;
use crate::cpu::Kernel;
use crate::learner::NetLearner;
use crate::net::{Noise, Site};

impl NetLearner {
    /// The dropout sites of one pass over `rows` rows, drawn from `rng`. For training the
    /// concrete sites are the logistic noise, which the layer turns into masks with its rate as it
    /// is at that step (and their slopes, for the rate's gradient); for predictions (`train`
    /// false) they are the masks themselves.
    pub(crate) fn sample_noise(&self, rows: usize, rng: &mut SeededRng, train: bool) -> Noise {
        self.noise_of(rows, rng, train, true)
    }

    /// [`sample_noise`](Self::sample_noise) for predictions; without `log_var` the log-variance
    /// head's site (the last, drawn after every other) is left out.
    pub(crate) fn prediction_noise(&self, rows: usize, rng: &mut SeededRng, log_var: bool) -> Noise {
        self.noise_of(rows, rng, false, log_var)
    }

    fn noise_of(&self, rows: usize, rng: &mut SeededRng, train: bool, log_var: bool) -> Noise {
        let mut dense: Vec<usize> = self.model.dense().map(|d| d.input_dim()).collect();
        let skip_log_var = !log_var && self.model.log_var.is_some();
        if skip_log_var {
            dense.pop();
        }
        let n = self.model.trunk.len();
        match self.config().dropout {
            DropoutConfig::None => Noise::default(),
            DropoutConfig::Mc { rate: 0.0 } => Noise::default(),
            DropoutConfig::Mc { rate } => {
                let scale = 1.0 / (1.0 - rate);
                let mut mask = |width: usize| {
                    let mut m = uniforms(rng, rows * width);
                    for v in &mut m {
                        *v = if *v < rate { 0.0 } else { scale };
                    }
                    Site::Mask { values: m, rows }
                };
                // After every hidden layer: the inputs of trunk layers 1.. and of the heads, which
                // share one mask (it is one dropout layer on the last hidden layer).
                let mut sites: Vec<Option<Site>> = vec![None];
                for &w in &dense[1..=n] {
                    sites.push(Some(mask(w)));
                }
                if self.model.log_var.is_some() && !skip_log_var {
                    sites.push(sites[n].clone());
                }
                Noise {
                    sites,
                    temperature: 1.0,
                }
            }
            DropoutConfig::Concrete { temperature, eps, .. } => {
                let mut draws = |count: usize| concrete_draws(rng, count, eps);
                let sites = if train {
                    dense
                        .iter()
                        .map(|&w| {
                            Some(Site::Concrete {
                                z: draws(rows * w),
                                rows,
                                eps,
                            })
                        })
                        .collect()
                } else {
                    // The relaxed masks themselves, with each layer's rate (the plain buffers'
                    // copy of the logits, where the learner has one).
                    let logits: Vec<f32> = match &self.plain {
                        Some(plain) => plain.rate_logits.clone(),
                        None => self
                            .valid_net()
                            .dense()
                            .map(|l| {
                                l.rate_logit()
                                    .expect("every dense layer has a rate with concrete dropout")
                            })
                            .collect(),
                    };
                    logits
                        .iter()
                        .zip(&dense)
                        .map(|(&a, &w)| {
                            let rate = ConcreteRate::from_logit(a, temperature, eps);
                            let mut m = draws(rows * w);
                            rate.masks_in_place(&mut m);
                            Some(Site::Mask { values: m, rows })
                        })
                        .collect()
                };
                Noise { sites, temperature }
            }
        }
    }
}

/// One layer's concrete-dropout rate `p = sigmoid(a)` of logit `a`, for its relaxed masks
/// `m(z) = keep(d) / (1 - p)`: `keep(d) = sigmoid(-d)` (Gal et al.'s drop indicator is
/// `sigmoid(d)`), `d = (b + z) / t`, `b = log(p + eps) - log(1 - p + eps)` (the original's, `eps`
/// 1e-7), the temperature `t` and a logistic draw `z` ([`logistic`]).
pub(crate) struct ConcreteRate {
    /// `b`, and its derivative in `a`.
    b: f32,
    db: f32,
    p: f32,
    scale: f32,
    temperature: f32,
}

/// `log(u + eps) - log(1 - u + eps)` of a uniform `u` in [0, 1): a logistic draw, as the
/// original's (`-inf`, and harmless, for `u = 0` without `eps`).
#[inline(always)]
pub(crate) fn logistic(u: f32, eps: f32) -> f32 {
    ln_positive((u + eps) / (1.0 - u + eps))
}

/// `count` logistic draws ([`logistic`]) of uniforms from `rng`.
pub(crate) fn concrete_draws(rng: &mut SeededRng, count: usize, eps: f32) -> Vec<f32> {
    let mut z = uniforms(rng, count);
    logistic_in_place(&mut z, eps);
    z
}

/// `count` uniforms in [0, 1) from `rng`: the values of as many `rng.random::<f32>()` calls (the
/// top 24 bits of one `u32` each, times 2^-24), the `u32`s drawn in one bulk fill, which takes
/// the stream's words in the same order (`uniforms_are_one_random_f32_per_word_in_order`), sixteen
/// blocks of the stream at a time (`chacha.rs`).
pub(crate) fn uniforms(rng: &mut SeededRng, count: usize) -> Vec<f32> {
    let scale = 1.0 / (1u32 << 24) as f32;
    let mut out = Vec::with_capacity(count);
    // `w >> 8` is below 2^24, so through `i32` it converts exactly as through `u32`, and the
    // signed conversion is one SIMD instruction where the unsigned one is not.
    crate::chacha::for_each_word_run(rng, count, |words| {
        out.extend(words.iter().map(|&w| scale * ((w >> 8) as i32) as f32))
    });
    out
}

/// [`logistic`] of every value of `u`, in place.
pub(crate) fn logistic_in_place(u: &mut [f32], eps: f32) {
    crate::cpu::with_simd(Logistic { u, eps })
}

/// [`logistic_in_place`]'s arguments, for `cpu::with_simd`.
struct Logistic<'a> {
    u: &'a mut [f32],
    eps: f32,
}

impl Kernel for Logistic<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        for v in self.u {
            *v = logistic(*v, self.eps);
        }
    }
}

/// `ln x` for a positive normal `x` (and `-inf` for 0): Cephes' `logf` (S. L. Moshier), its
/// reduction to `[sqrt(1/2), sqrt(2))` and polynomial, within 1 ulp of the exact value
/// (`noise_tests.rs`). Written without branches or calls, so that a loop over a buffer of draws
/// runs in SIMD registers where libm's `logf` is one call per value.
#[inline(always)]
#[allow(clippy::excessive_precision)]
pub(crate) fn ln_positive(x: f32) -> f32 {
    const SQRT_HALF: f32 = 0.707_106_781_186_547_5;
    let bits = x.to_bits();
    // x = m 2^e with m in [0.5, 1), then m in [sqrt(1/2), sqrt(2)).
    // Wrapping arithmetic: no overflow check (the dev profile checks), so loops vectorise.
    let e = ((bits >> 23) as i32).wrapping_sub(126);
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f00_0000);
    let small = m < SQRT_HALF;
    let e = e.wrapping_sub(i32::from(small)) as f32;
    let f = if small { m + m - 1.0 } else { m - 1.0 };
    let z = f * f;
    let p = (((((((7.037_683_629_2e-2 * f - 1.151_461_031_0e-1) * f + 1.167_699_874_0e-1) * f - 1.242_014_084_6e-1)
        * f
        + 1.424_932_278_7e-1)
        * f
        - 1.666_805_766_5e-1)
        * f
        + 2.000_071_476_5e-1)
        * f
        - 2.499_999_399_3e-1)
        * f
        + 3.333_333_117_4e-1;
    let y = f * z * p + -2.121_944_40e-4 * e - 0.5 * z;
    let ln = f + y + 0.693_359_375 * e;
    if x == 0.0 { f32::NEG_INFINITY } else { ln }
}

/// `e^x` for `x <= 0`, 0 below -87 (where it leaves f32's normal range): Cephes' `expf` (S. L.
/// Moshier), `x = n ln 2 + r` and a polynomial in `r`, within 1 ulp of the exact value
/// (`noise_tests.rs`). Without branches or calls, as [`ln_positive`].
#[inline(always)]
#[allow(clippy::excessive_precision)]
pub(crate) fn exp_nonpositive(x: f32) -> f32 {
    // Adding and subtracting 1.5 * 2^23 rounds to the nearest integer.
    const ROUND: f32 = 12_582_912.0;
    let clamped = x.max(-87.0);
    let n = (clamped * std::f32::consts::LOG2_E + ROUND) - ROUND;
    let r = clamped - n * 0.693_359_375 - n * -2.121_944_40e-4;
    let p = ((((1.987_569_150_0e-4 * r + 1.398_199_950_7e-3) * r + 8.333_451_907_3e-3) * r + 4.166_579_589_4e-2) * r
        + 1.666_666_545_9e-1)
        * r
        + 5.000_000_120_1e-1;
    let y = p * (r * r) + r + 1.0;
    // n is in [-126, 0]; wrapping arithmetic as in `ln_positive`.
    let scale = f32::from_bits(((n as i32).wrapping_add(127) as u32) << 23);
    if x < -87.0 { 0.0 } else { y * scale }
}

impl ConcreteRate {
    pub(crate) fn from_logit(a: f32, temperature: f32, eps: f32) -> Self {
        let ea = a.exp();
        let p = 1.0 / (1.0 + (-a).exp());
        let q = 1.0 / (1.0 + ea);
        let (b, db) = if eps == 0.0 {
            (a, 1.0)
        } else {
            // d/da log(p + eps) = p q / (p + eps), d/da log(q + eps) = -p q / (q + eps).
            (
                ((p + eps) / (q + eps)).ln(),
                p * q * (1.0 / (p + eps) + 1.0 / (q + eps)),
            )
        };
        ConcreteRate {
            b,
            db,
            p,
            scale: 1.0 + ea,
            temperature,
        }
    }

    /// `d = (b + z) / t` of the draw `z`.
    #[inline(always)]
    fn d(&self, z: f32) -> f32 {
        (self.b + z) / self.temperature
    }

    /// `(keep, drop)` = `(sigmoid(-d), sigmoid(d))`, both from `e = exp(-|d|)` so that nothing
    /// overflows and `drop` keeps its digits when it is tiny.
    #[inline(always)]
    fn keep_and_drop(d: f32) -> (f32, f32) {
        let e = exp_nonpositive(-d.abs());
        let near = 1.0 / (1.0 + e);
        let far = e * near;
        if d <= 0.0 { (near, far) } else { (far, near) }
    }

    /// The relaxed mask `m(z)`.
    #[inline(always)]
    pub(crate) fn mask(&self, z: f32) -> f32 {
        Self::keep_and_drop(self.d(z)).0 * self.scale
    }

    /// [`mask`](Self::mask) of every draw of `z`, in place.
    pub(crate) fn masks_in_place(&self, z: &mut [f32]) {
        crate::cpu::with_simd(Masks { rate: self, z })
    }

    /// The mask and its derivative in the logit, `dm/da = m (p - sigmoid(d) b' / t)` (the
    /// scale's derivative is `p / (1 - p)`, the keep indicator's `-keep drop b' / t`).
    #[inline(always)]
    pub(crate) fn mask_and_slope(&self, z: f32) -> (f32, f32) {
        let (keep, drop) = Self::keep_and_drop(self.d(z));
        let m = keep * self.scale;
        (m, m * (self.p - drop * self.db / self.temperature))
    }

    /// [`mask_and_slope`](Self::mask_and_slope) of every draw of `z`, into `masks` and `slopes`.
    /// Inlined into the training step (`fused.rs`), which runs in the widest registers.
    #[inline(always)]
    pub(crate) fn masks_and_slopes(&self, z: &[f32], masks: &mut [f32], slopes: &mut [f32]) {
        for ((m, s), &z) in masks.iter_mut().zip(slopes.iter_mut()).zip(z) {
            (*m, *s) = self.mask_and_slope(z);
        }
    }
}

/// [`ConcreteRate::masks_in_place`]'s arguments, for `cpu::with_simd`.
struct Masks<'a> {
    rate: &'a ConcreteRate,
    z: &'a mut [f32],
}

impl Kernel for Masks<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        for v in self.z {
            *v = self.rate.mask(*v);
        }
    }
}
