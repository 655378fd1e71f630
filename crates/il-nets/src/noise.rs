//! The dropout sites of one stochastic pass: MC dropout masks, and concrete dropout's logistic
//! noise (training) or relaxed masks (predictions), drawn from the learner's seeded streams.

use burn::tensor::Device;
use il_core::SeededRng;
use rand::RngExt;

use crate::config::DropoutConfig;
use crate::learner::{NetLearner, tensor2};
use crate::net::{Noise, Site};

impl NetLearner {
    /// The dropout sites of one pass over `rows` rows, drawn from `rng`. For training the
    /// concrete sites are the logistic noise, which the layer turns into masks with its rate as it
    /// is at that step (and their slopes, for the rate's gradient); for predictions (`train`
    /// false) they are the masks themselves.
    pub(crate) fn sample_noise(&self, rows: usize, rng: &mut SeededRng, device: &Device, train: bool) -> Noise {
        let dense: Vec<usize> = self.model.dense().map(|d| d.input_dim()).collect();
        let n = self.model.trunk.len();
        match self.config().dropout {
            DropoutConfig::None => Noise::default(),
            DropoutConfig::Mc { rate: 0.0 } => Noise::default(),
            DropoutConfig::Mc { rate } => {
                let scale = 1.0 / (1.0 - rate);
                let mut mask = |width: usize| {
                    let m: Vec<f32> = (0..rows * width)
                        .map(|_| if rng.random::<f32>() < rate { 0.0 } else { scale })
                        .collect();
                    Site::Mask(tensor2(m, rows, width, device))
                };
                // After every hidden layer: the inputs of trunk layers 1.. and of the heads, which
                // share one mask (it is one dropout layer on the last hidden layer).
                let mut sites: Vec<Option<Site>> = vec![None];
                for &w in &dense[1..=n] {
                    sites.push(Some(mask(w)));
                }
                if self.model.log_var.is_some() {
                    sites.push(sites[n].clone());
                }
                Noise {
                    sites,
                    temperature: 1.0,
                }
            }
            DropoutConfig::Concrete { temperature, eps, .. } => {
                let mut draws =
                    |count: usize| -> Vec<f32> { (0..count).map(|_| logistic(rng.random::<f32>(), eps)).collect() };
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
                    // The relaxed masks themselves, with each layer's rate.
                    self.valid_net()
                        .dense()
                        .zip(&dense)
                        .map(|(layer, &w)| {
                            let a = layer
                                .rate_logit()
                                .expect("every dense layer has a rate with concrete dropout");
                            let rate = ConcreteRate::from_logit(a, temperature, eps);
                            let m = draws(rows * w).into_iter().map(|z| rate.mask(z)).collect();
                            Some(Site::Mask(tensor2(m, rows, w, device)))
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
/// original's (infinite, and harmless, for `u = 0` without `eps`).
pub(crate) fn logistic(u: f32, eps: f32) -> f32 {
    ((u + eps) / (1.0 - u + eps)).ln()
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
    fn d(&self, z: f32) -> f32 {
        (self.b + z) / self.temperature
    }

    /// `(keep, drop)` = `(sigmoid(-d), sigmoid(d))`, each from the exponential of the
    /// non-positive side so that nothing overflows and `drop` keeps its digits when it is tiny.
    fn keep_and_drop(d: f32) -> (f32, f32) {
        // Below -87 `expf` is under f32's least normal number and takes libm's underflow path
        // (errno), common once the rates have fallen near 0; 0 is its value to within 1e-38.
        let exp = |x: f32| if x < -87.0 { 0.0 } else { x.exp() };
        if d <= 0.0 {
            let e = exp(d);
            let keep = 1.0 / (1.0 + e);
            (keep, e * keep)
        } else {
            let e = exp(-d);
            let drop = 1.0 / (1.0 + e);
            (e * drop, drop)
        }
    }

    /// The relaxed mask `m(z)`. Below `d = -17`, `exp(d) < 2^-24` and `1 + exp(d)` rounds to 1:
    /// the mask is the scale itself, the same bits without the exponential (most draws of a
    /// committee once the rates are small).
    pub(crate) fn mask(&self, z: f32) -> f32 {
        let d = self.d(z);
        if d < -17.0 {
            return self.scale;
        }
        Self::keep_and_drop(d).0 * self.scale
    }

    /// The mask and its derivative in the logit, `dm/da = m (p - sigmoid(d) b' / t)` (the
    /// scale's derivative is `p / (1 - p)`, the keep indicator's `-keep drop b' / t`).
    pub(crate) fn mask_and_slope(&self, z: f32) -> (f32, f32) {
        let (keep, drop) = Self::keep_and_drop(self.d(z));
        let m = keep * self.scale;
        (m, m * (self.p - drop * self.db / self.temperature))
    }
}
