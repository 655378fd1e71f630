//! Predictions of the MLP learners with MC dropout or none (LunarLander's, Invaders' from its
//! state, the Fetch references') on plain buffers: the deterministic net, or a committee's or a
//! greedy action's dropout passes with their masks, faer's products, the arithmetic of
//! `Net::forward_dense` up to rounding, from a copy of the weights made once per update.
//!
//! A LunarLander committee (32 states x 32 passes) through burn was 10x its matrix products and
//! a greedy action 12x: a buffer and a dispatch per tensor operation, for nets whose every product
//! takes a microsecond or less (`README.md`, "Benchmarks"). The concrete-dropout learners predict
//! through burn: there the noise, not burn, is most of the time, and plain buffers gained nothing.
//! `plain_tests.rs` checks every output against burn's.

use crate::config::{DropoutConfig, NetParams};
use crate::cpu::Kernel;
use crate::fused::{Head, loss_settings, product, view};
use crate::net::{Net, Noise, Site};

/// One dense layer's weights `[k, n]` (row-major) and bias.
struct Layer {
    k: usize,
    n: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

/// The weights of an MLP with MC dropout or none, for its predictions.
pub(crate) struct PlainNet {
    /// In site order: the trunk, the head, the log-variance head.
    layers: Vec<Layer>,
    trunk: usize,
    head: Head,
}

/// The outputs of a forward pass, `[row][dim]`: class probabilities or action means, and the
/// log-variances of a heteroscedastic head.
pub(crate) struct Outputs {
    pub values: Vec<f32>,
    pub log_vars: Option<Vec<f32>>,
}

impl PlainNet {
    /// The predictions' copy of `net`, for the MLPs on flex without concrete dropout; `None` for
    /// every other learner, which predicts through burn.
    pub(crate) fn new(net: &Net, params: &NetParams) -> Option<Self> {
        let config = params.config();
        if matches!(config.dropout, DropoutConfig::Concrete { .. }) {
            return None;
        }
        let head = loss_settings(params)?.head;
        let layers = net
            .dense()
            .map(|d| {
                let ([k, n], w, b) = d.plain_weights();
                Layer { k, n, w, b }
            })
            .collect();
        Some(PlainNet {
            layers,
            trunk: net.trunk.len(),
            head,
        })
    }

    /// The forward pass of the `rows` rows of `x` with the dropout masks of `noise` (one per
    /// dense layer, or none: the deterministic net).
    pub(crate) fn forward(&self, x: Vec<f32>, rows: usize, noise: &Noise) -> Outputs {
        crate::cpu::with_avx2(Forward {
            net: self,
            input: x,
            noise,
            rows,
        })
    }

    #[inline(always)]
    fn forward_inline(&self, mut input: Vec<f32>, rows: usize, noise: &Noise) -> Outputs {
        let mask = |i: usize, values: &mut [f32]| match noise.sites.get(i).and_then(Option::as_ref) {
            Some(Site::Mask { values: m, .. }) => {
                for (v, m) in values.iter_mut().zip(m) {
                    *v *= m;
                }
            }
            Some(Site::Concrete { .. }) => unreachable!("these nets have no concrete dropout"),
            None => {}
        };
        let linear = |layer: &Layer, input: &[f32]| {
            let mut out = vec![0.0f32; rows * layer.n];
            let (x, w) = (view(input, rows, layer.k), view(&layer.w, layer.k, layer.n));
            product(&mut out, faer::Accum::Replace, x, w);
            for row in out.chunks_exact_mut(layer.n) {
                for (o, b) in row.iter_mut().zip(&layer.b) {
                    *o += b;
                }
            }
            out
        };
        for (i, layer) in self.layers[..self.trunk].iter().enumerate() {
            mask(i, &mut input);
            input = linear(layer, &input);
            for v in &mut input {
                // As burn's ReLU: a NaN stays NaN (and fails the caller's check).
                if *v < 0.0 {
                    *v = 0.0;
                }
            }
        }
        // Both heads read the last hidden layer, each through its own site.
        let head = |i: usize| {
            let mut x = input.clone();
            mask(i, &mut x);
            linear(&self.layers[i], &x)
        };
        let mut values = head(self.trunk);
        let dims = self.layers[self.trunk].n;
        match &self.head {
            Head::Categorical => {
                for row in values.chunks_exact_mut(dims) {
                    let max = row.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
                    let mut sum = 0.0f32;
                    for v in row.iter_mut() {
                        *v = (*v - max).exp();
                        sum += *v;
                    }
                    for v in row.iter_mut() {
                        *v /= sum;
                    }
                }
                Outputs { values, log_vars: None }
            }
            Head::Gaussian { max_action, log_var } => {
                for (j, v) in values.iter_mut().enumerate() {
                    *v = v.tanh() * max_action[j % dims];
                }
                let log_vars = (*log_var).map(|bound| {
                    let mut raw = head(self.trunk + 1);
                    if let Some(m) = bound {
                        for v in &mut raw {
                            *v = ((*v - m) * (*v - m) + 1.0).sqrt() + (m - 1.0);
                        }
                    }
                    raw
                });
                Outputs { values, log_vars }
            }
        }
    }
}

/// [`PlainNet::forward_inline`]'s arguments, for `cpu::with_avx2`.
struct Forward<'a> {
    net: &'a PlainNet,
    input: Vec<f32>,
    noise: &'a Noise,
    rows: usize,
}

impl Kernel for Forward<'_> {
    type Output = Outputs;
    #[inline(always)]
    fn run(self) -> Outputs {
        self.net.forward_inline(self.input, self.rows, self.noise)
    }
}
