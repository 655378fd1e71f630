//! A learner's predictions: the deterministic net, committees of dropout passes and greedy
//! actions, on the plain buffers of `plain.rs` where the learner has them, else through burn's
//! net without autodiff.

use burn::tensor::Tensor;
use burn::tensor::activation::softmax;
use il_core::{Action, CategoricalCommittee, Committee, GaussianCommittee, Observation, SeededRng};
use rand::SeedableRng;

use crate::config::DropoutConfig;
use crate::error::NetsError;
use crate::learner::{NetLearner, tensor2, to_vec};
use crate::net::{Noise, gaussian_mean};

/// Most rows (states x passes) one committee forward takes; larger requests are split.
const MAX_COMMITTEE_ROWS: usize = 8192;

/// Deterministic predictions (dropout off) for a batch of states.
#[derive(Clone, Debug, PartialEq)]
pub struct Predictions {
    /// Number of states.
    pub states: usize,
    /// Classes (categorical) or action dimensions (Gaussian).
    pub dims: usize,
    /// Class probabilities or action means, `[state][dim]`.
    pub values: Vec<f32>,
    /// Log-variances `[state][dim]` of a heteroscedastic head.
    pub log_vars: Option<Vec<f32>>,
}

/// SplitMix64's finaliser, to derive the act passes' seeds.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl NetLearner {
    /// Deterministic predictions (dropout off) for `states`: class probabilities or action means
    /// (and log-variances).
    pub fn predict(&self, states: &[&Observation]) -> Result<Predictions, NetsError> {
        let _flush = crate::cpu::FlushDenormals::new();
        let s = states.len();
        if let Some(plain) = &self.plain {
            let out = plain.forward(self.gather_refs(states)?, s, &Noise::default(), true);
            return Ok(Predictions {
                states: s,
                dims: self.params.out_dim(),
                values: out.values,
                log_vars: out.log_vars,
            });
        }
        let x = tensor2(self.gather_refs(states)?, s, self.params.obs_len(), &self.valid_device);
        let out = self.valid.forward_dense(
            self.valid.features(x, &self.config().obs_shape),
            Noise::default(),
            self.params.log_var_min(),
        );
        let values = match &self.max_action {
            None => to_vec(softmax(out.out, 1)),
            Some((_, max_a)) => to_vec(gaussian_mean(out.out, max_a)),
        };
        Ok(Predictions {
            states: s,
            dims: self.params.out_dim(),
            values,
            log_vars: out.log_var.map(to_vec),
        })
    }

    /// `passes` stochastic passes for each state, batched: values (probabilities or means) and
    /// log-variances, both `[state][pass][dim]`. Without `with_log_vars` the plain-buffer nets skip
    /// the log-variance head and its draws, the last of each pass's: the values are the same, and
    /// so is every draw of `rng` when it serves one call only (a greedy action's stream).
    fn passes(
        &self,
        states: &[&Observation],
        passes: usize,
        rng: &mut SeededRng,
        with_log_vars: bool,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), NetsError> {
        let _flush = crate::cpu::FlushDenormals::new();
        if states.is_empty() {
            return Err(NetsError::NoStates);
        }
        let d = self.params.obs_len();
        let x_all = self.gather_refs(states)?;
        let chunk = (MAX_COMMITTEE_ROWS / passes).max(1);
        let mut values = Vec::with_capacity(states.len() * passes * self.params.out_dim());
        let mut log_vars = self
            .valid
            .log_var
            .as_ref()
            .map(|_| Vec::with_capacity(values.capacity()));
        for (c, xs) in x_all.chunks(chunk * d).enumerate() {
            let rows = xs.len() / d;
            let (v, lv) = match &self.plain {
                Some(plain) => {
                    // Each state repeated `passes` times in a row: the output rows are [state][pass].
                    let mut stacked = Vec::with_capacity(rows * passes * d);
                    for state in xs.chunks_exact(d) {
                        (0..passes).for_each(|_| stacked.extend_from_slice(state));
                    }
                    let noise = self.prediction_noise(rows * passes, rng, with_log_vars);
                    let out = plain.forward(stacked, rows * passes, &noise, with_log_vars);
                    (out.values, out.log_vars)
                }
                None => self.burn_passes(xs, rows, passes, rng),
            };
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                let state = c * chunk + i / (passes * self.params.out_dim());
                return Err(NetsError::NotFinite {
                    what: format!("committee output for state {state}"),
                    value: f64::from(v[i]),
                });
            }
            values.extend(v);
            if let (Some(all), Some(lv)) = (log_vars.as_mut(), lv) {
                all.extend(lv);
            }
        }
        Ok((values, log_vars))
    }

    /// `passes` stochastic passes of each of the `rows` states of `xs` through burn's net:
    /// values and log-variances, `[state][pass][dim]`.
    pub(crate) fn burn_passes(
        &self,
        xs: &[f32],
        rows: usize,
        passes: usize,
        rng: &mut SeededRng,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        let x = tensor2(xs.to_vec(), rows, self.params.obs_len(), &self.valid_device);
        let feats = self.valid.features(x, &self.config().obs_shape);
        let f = feats.dims()[1];
        // Each state repeated `passes` times in a row: the output rows are [state][pass].
        let stacked: Tensor<2> = feats
            .unsqueeze_dim::<3>(1)
            .repeat_dim(1, passes)
            .reshape([rows * passes, f]);
        let noise = self.sample_noise(rows * passes, rng, false);
        let out = self.valid.forward_dense(stacked, noise, self.params.log_var_min());
        let v = match &self.max_action {
            None => to_vec(softmax(out.out, 1)),
            Some((_, max_a)) => to_vec(gaussian_mean(out.out, max_a)),
        };
        (v, out.log_var.map(to_vec))
    }

    /// Committee predictions: `committee_passes` dropout passes per state in one batched forward,
    /// masks drawn from `rng`.
    pub fn predict_committee(&self, states: &[&Observation], rng: &mut SeededRng) -> Result<Committee, NetsError> {
        let t = self.config().committee_passes;
        let dims = self.params.out_dim();
        let (values, log_vars) = self.passes(states, t, rng, true)?;
        let committee = match self.max_action {
            None => CategoricalCommittee::new(states.len(), t, dims, values).map(Committee::Categorical),
            Some(_) => GaussianCommittee::new(states.len(), t, dims, values, log_vars).map(Committee::Gaussian),
        };
        committee.map_err(|e| NetsError::NotFinite {
            what: e.to_string(),
            value: f64::NAN,
        })
    }

    /// The greedy action in a training roll-out: from the deterministic net, or from the mean of
    /// `act_passes` dropout passes (their masks from a stream derived from the seed and the number
    /// of such calls).
    pub fn greedy(&mut self, obs: &Observation) -> Result<Action, NetsError> {
        let passes = self.config().act_passes;
        let calls = self.act_calls;
        if passes > 0 {
            self.act_calls += 1;
        }
        self.greedy_from(obs, passes, mix(self.seed ^ 0xAC7) ^ mix(calls))
    }

    /// The greedy action at evaluation: from the mean of [`NetParams::eval_passes`] passes (0: the
    /// deterministic net), their masks from a stream of their own.
    pub fn greedy_eval(&mut self, obs: &Observation) -> Result<Action, NetsError> {
        let passes = self.params.eval_passes();
        let calls = self.eval_calls;
        if passes > 0 {
            self.eval_calls += 1;
        }
        self.greedy_from(obs, passes, mix(self.seed ^ 0xE7A1) ^ mix(calls))
    }

    /// The argmax (categorical) or the mean (Gaussian) of `passes` passes drawn from a stream
    /// seeded by `stream`, or of the deterministic net for 0 passes or no dropout.
    fn greedy_from(&self, obs: &Observation, passes: usize, stream: u64) -> Result<Action, NetsError> {
        let mean = if passes == 0 || matches!(self.config().dropout, DropoutConfig::None) {
            self.predict(&[obs])?.values
        } else {
            let mut rng = SeededRng::seed_from_u64(stream);
            let (values, _) = self.passes(&[obs], passes, &mut rng, false)?;
            let dims = self.params.out_dim();
            let mut mean = vec![0.0f32; dims];
            for row in values.chunks_exact(dims) {
                for (m, v) in mean.iter_mut().zip(row) {
                    *m += v / passes as f32;
                }
            }
            mean
        };
        if let Some(i) = mean.iter().position(|x| !x.is_finite()) {
            return Err(NetsError::NotFinite {
                what: format!("greedy output {i}"),
                value: f64::from(mean[i]),
            });
        }
        Ok(match self.max_action {
            None => {
                let best = (1..mean.len()).fold(0, |b, i| if mean[i] > mean[b] { i } else { b });
                Action::Discrete(best)
            }
            Some(_) => Action::Continuous(mean),
        })
    }
}
