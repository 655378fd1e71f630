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
    /// concrete sites are the logistic noise (the rates' gradients flow through the masks); for
    /// predictions (`train` false) they are the masks themselves, computed here in one pass.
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
            DropoutConfig::Concrete { temperature, .. } => {
                // `logit(u)` of a uniform `u`: a standard logistic draw.
                let mut logistic = |count: usize| -> Vec<f32> {
                    (0..count)
                        .map(|_| {
                            let u = rng.random::<f32>().clamp(1e-7, 1.0 - 1e-7);
                            (u / (1.0 - u)).ln()
                        })
                        .collect()
                };
                let sites = if train {
                    dense
                        .iter()
                        .map(|&w| Some(Site::Concrete(tensor2(logistic(rows * w), rows, w, device))))
                        .collect()
                } else {
                    // The relaxed keep mask `sigmoid(-(logit p + z) / t) / (1 - p)` of each layer.
                    self.valid_net()
                        .dense()
                        .zip(&dense)
                        .map(|(layer, &w)| {
                            let p = layer
                                .rate()
                                .expect("every dense layer has a rate with concrete dropout");
                            let (a, keep) = ((p / (1.0 - p)).ln(), 1.0 / (1.0 - p));
                            let m = logistic(rows * w)
                                .into_iter()
                                .map(|z| relaxed_keep_mask(keep, a, z, temperature))
                                .collect();
                            Some(Site::Mask(tensor2(m, rows, w, device)))
                        })
                        .collect()
                };
                Noise { sites, temperature }
            }
        }
    }
}

/// A prediction's relaxed keep mask, `keep / (1 + exp((a + z) / t))` for `a = logit p`,
/// `keep = 1 / (1 - p)` and a logistic draw `z`. Below -20, `1 + exp(d)` rounds to 1 in f32, so
/// the mask is `keep` itself: the same value without `expf` (and its underflow path, common once
/// the rates have fallen near 0).
pub(crate) fn relaxed_keep_mask(keep: f32, a: f32, z: f32, temperature: f32) -> f32 {
    let d = (a + z) / temperature;
    if d < -20.0 { keep } else { keep / (1.0 + d.exp()) }
}
