//! Predictions of the MLP learners on flex (LunarLander's, Invaders' from its state, the Fetch
//! learners) on plain buffers: the deterministic net, or a committee's or a greedy action's dropout
//! passes with their masks, from a copy of the weights made once per update. The nets with MC
//! dropout or none multiply with faer (the arithmetic of `Net::forward_dense` up to rounding); the
//! concrete-dropout nets with a Gaussian head call gemm as burn-flex does, so their predictions
//! are burn's bit for bit, and a run's records are those it wrote when they went through burn.
//!
//! A LunarLander committee (32 states x 32 passes) through burn was 10x its matrix products and
//! a greedy action 12x: a buffer and a dispatch per tensor operation, for nets whose every product
//! takes a microsecond or less; a FetchPush evaluation action (32 passes of one state) spent more
//! than half its time in burn's operations around the products (`README.md`, "Benchmarks").
//! The concrete-dropout nets with a categorical head (LunarLander's uncertainty learners) predict
//! through burn: their softmax is burn's. `plain_tests.rs` checks every output against burn's.

use crate::config::{DropoutConfig, NetParams};
use crate::cpu::{Kernel, burn_flex_product};
use crate::fused::{Head, loss_settings, product, view};
use crate::net::{Net, Noise, Site};

/// One dense layer's weights `[k, n]` (row-major) and bias.
struct Layer {
    k: usize,
    n: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

/// How a [`PlainNet`] multiplies its matrices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Products {
    /// faer's kernel: burn's outputs up to rounding (the nets with MC dropout or none).
    Faer,
    /// gemm called as burn-flex calls it: burn's outputs bit for bit (the concrete-dropout nets).
    BurnFlex,
}

/// The weights of an MLP on flex, for its predictions.
pub(crate) struct PlainNet {
    /// In site order: the trunk, the head, the log-variance head.
    layers: Vec<Layer>,
    trunk: usize,
    head: Head,
    pub(crate) products: Products,
    /// Each dense layer's concrete-dropout rate logit, in site order (empty without concrete
    /// dropout): read once per update rather than out of burn's tensors at every pass.
    pub(crate) rate_logits: Vec<f32>,
}

/// The outputs of a forward pass, `[row][dim]`: class probabilities or action means, and the
/// log-variances of a heteroscedastic head.
pub(crate) struct Outputs {
    pub values: Vec<f32>,
    pub log_vars: Option<Vec<f32>>,
}

impl PlainNet {
    /// The predictions' copy of `net`, for the MLPs on flex but a categorical one with concrete
    /// dropout; `None` for every other learner, which predicts through burn.
    pub(crate) fn new(net: &Net, params: &NetParams) -> Option<Self> {
        let head = loss_settings(params)?.head;
        let products = match (&params.config().dropout, &head) {
            (DropoutConfig::Concrete { .. }, Head::Categorical) => return None,
            (DropoutConfig::Concrete { .. }, Head::Gaussian { .. }) => Products::BurnFlex,
            (DropoutConfig::Mc { .. } | DropoutConfig::None, _) => Products::Faer,
        };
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
            products,
            rate_logits: net.dense().filter_map(|d| d.rate_logit()).collect(),
        })
    }

    /// The forward pass of the `rows` rows of `x` with the dropout masks of `noise` (one per
    /// dense layer, or none: the deterministic net); the log-variances only if `log_vars` (and
    /// the head has them), else `noise` may leave out the log-variance head's site.
    pub(crate) fn forward(&self, x: Vec<f32>, rows: usize, noise: &Noise, log_vars: bool) -> Outputs {
        crate::cpu::with_simd(Forward {
            net: self,
            input: x,
            noise,
            rows,
            log_vars,
        })
    }

    #[inline(always)]
    fn forward_inline(&self, mut input: Vec<f32>, rows: usize, noise: &Noise, want_log_vars: bool) -> Outputs {
        let mask = |i: usize, values: &mut [f32]| match noise.sites.get(i).and_then(Option::as_ref) {
            Some(Site::Mask { values: m, .. }) => {
                for (v, m) in values.iter_mut().zip(m) {
                    *v *= m;
                }
            }
            Some(Site::Concrete { .. }) => unreachable!("predictions draw concrete dropout's masks"),
            None => {}
        };
        let linear = |layer: &Layer, input: &[f32]| {
            let mut out = vec![0.0f32; rows * layer.n];
            match self.products {
                Products::Faer => {
                    let (x, w) = (view(input, rows, layer.k), view(&layer.w, layer.k, layer.n));
                    product(&mut out, faer::Accum::Replace, x, w);
                }
                Products::BurnFlex => burn_flex_product(&mut out, input, &layer.w, rows, layer.k, layer.n),
            }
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
                // As burn-flex's ReLU: a NaN stays NaN (and fails the caller's check), -0 becomes 0.
                if *v <= 0.0 {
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
                let log_vars = (*log_var).filter(|_| want_log_vars).map(|bound| {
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

/// [`PlainNet::forward_inline`]'s arguments, for `cpu::with_simd`.
struct Forward<'a> {
    net: &'a PlainNet,
    input: Vec<f32>,
    noise: &'a Noise,
    rows: usize,
    log_vars: bool,
}

impl Kernel for Forward<'_> {
    type Output = Outputs;
    #[inline(always)]
    fn run(self) -> Outputs {
        self.net
            .forward_inline(self.input, self.rows, self.noise, self.log_vars)
    }
}
