//! The burn module: dense and convolution layers with seeded init, dropout sites fed by our own
//! masks, the forward pass and the regularisers.

use burn::module::{Module, Param, ParamId};
use burn::tensor::activation::{relu, sigmoid, tanh};
use burn::tensor::module::conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use il_core::SeededRng;
use rand::RngExt;

use crate::config::{DropoutConfig, HeadConfig, NetParams, TrunkConfig, cnn_out_side};
use crate::learner::{tensor2, to_vec};
use crate::noise::ConcreteRate;

/// A dense layer `x W + b`, with the logit of its own concrete-dropout rate when it has one.
#[derive(Module, Debug)]
pub(crate) struct Dense {
    /// `[in, out]`.
    pub weight: Param<Tensor<2>>,
    /// `[1, out]`, broadcast over the rows.
    pub bias: Param<Tensor<2>>,
    /// `[1, 1]`: `logit(p)` of the concrete-dropout rate of this layer's input.
    pub p_logit: Option<Param<Tensor<2>>>,
}

/// A convolution without padding.
#[derive(Module, Debug)]
pub(crate) struct Conv {
    /// `[out_channels, in_channels, k, k]`.
    pub weight: Param<Tensor<4>>,
    /// `[out_channels]`.
    pub bias: Param<Tensor<1>>,
}

/// Kernel, stride and output channels of the Nature-DQN convolutions.
pub(crate) const NATURE_CONVS: [(usize, usize, usize); 3] = [(8, 4, 32), (4, 2, 64), (3, 1, 64)];

/// The whole net: optional convolutions, the dense trunk, the head and an optional log-variance head.
#[derive(Module, Debug)]
pub(crate) struct Net {
    pub convs: Vec<Conv>,
    pub trunk: Vec<Dense>,
    pub head: Dense,
    pub log_var: Option<Dense>,
}

/// Glorot-uniform values (TensorFlow's default dense init) drawn from `rng`.
fn glorot(rng: &mut SeededRng, fan_in: usize, fan_out: usize, n: usize) -> Vec<f32> {
    let limit = (6.0 / (fan_in + fan_out) as f32).sqrt();
    (0..n).map(|_| rng.random_range(-limit..limit)).collect()
}

/// Standard normal values (the original's init of the discrete logits kernel) drawn from `rng`.
fn standard_normal(rng: &mut SeededRng, n: usize) -> Vec<f32> {
    (0..n)
        .map(|_| rng.sample::<f32, _>(rand_distr::StandardNormal))
        .collect()
}

/// How a dense layer's kernel is drawn.
#[derive(Clone, Copy)]
enum Init {
    /// Glorot-uniform (hidden layers, the Gaussian heads).
    Glorot,
    /// N(0, 1) (the categorical logits).
    StandardNormal,
}

fn logit(p: f32) -> f32 {
    (p / (1.0 - p)).ln()
}

impl Dense {
    fn new(rng: &mut SeededRng, input: usize, output: usize, p: Option<f32>, init: Init, device: &Device) -> Self {
        let w = match init {
            Init::Glorot => glorot(rng, input, output, input * output),
            Init::StandardNormal => standard_normal(rng, input * output),
        };
        Dense {
            weight: Param::from_data(TensorData::new(w, [input, output]), device),
            bias: Param::from_data(TensorData::new(vec![0.0f32; output], [1, output]), device),
            p_logit: p.map(|p| Param::from_data(TensorData::new(vec![logit(p)], [1, 1]), device)),
        }
    }

    pub fn input_dim(&self) -> usize {
        self.weight.val().dims()[0]
    }

    /// `x W + b` after the dropout `site` (if any) is applied to `x`.
    fn forward(&self, x: Tensor<2>, site: Option<Site>, temperature: f32) -> Tensor<2> {
        let x = match site {
            None => x,
            Some(Site::Mask { values, rows }) => {
                let (width, device) = (values.len() / rows, x.device());
                x * tensor2(values, rows, width, &device)
            }
            Some(Site::Concrete { z, rows, eps }) => {
                let p_logit = self
                    .p_logit
                    .as_ref()
                    .expect("concrete site on a layer without a rate")
                    .val();
                let a = to_vec(p_logit.clone())[0];
                let rate = ConcreteRate::from_logit(a, temperature, eps);
                let (mut masks, mut slopes) = (vec![0.0; z.len()], vec![0.0; z.len()]);
                rate.masks_and_slopes(&z, &mut masks, &mut slopes);
                let (width, device) = (z.len() / rows, x.device());
                let mask = tensor2(masks, rows, width, &device);
                let slope = tensor2(slopes, rows, width, &device);
                // Zero in value, with derivative 1 in the logit: the masks below are the relaxed
                // masks in value and carry their derivative in the rate's logit.
                let delta = p_logit.clone() - p_logit.detach();
                x * (mask + slope * delta)
            }
        };
        x.matmul(self.weight.val()) + self.bias.val()
    }

    /// `[input, output]`, and the weights (row-major) and bias as plain buffers.
    pub(crate) fn plain_weights(&self) -> ([usize; 2], Vec<f32>, Vec<f32>) {
        (
            self.weight.val().dims(),
            to_vec(self.weight.val()),
            to_vec(self.bias.val()),
        )
    }

    /// The logit of this layer's concrete-dropout rate, if it has one.
    pub fn rate_logit(&self) -> Option<f32> {
        Some(to_vec(self.p_logit.as_ref()?.val())[0])
    }

    /// The concrete-dropout rate, if this layer has one.
    pub fn rate(&self) -> Option<f32> {
        Some(1.0 / (1.0 + (-self.rate_logit()?).exp()))
    }
}

impl Conv {
    fn new(rng: &mut SeededRng, input: usize, output: usize, k: usize, device: &Device) -> Self {
        let w = glorot(rng, input * k * k, output * k * k, output * input * k * k);
        Conv {
            weight: Param::from_data(TensorData::new(w, [output, input, k, k]), device),
            bias: Param::from_data(TensorData::new(vec![0.0f32; output], [output]), device),
        }
    }
}

/// What is applied to the input of one dense layer in a stochastic pass.
#[derive(Clone, Debug)]
pub(crate) enum Site {
    /// A fixed multiplicative mask (MC dropout's 0 or `1 / (1 - rate)`, or concrete dropout's
    /// relaxed masks in predictions), `rows x width` row-major.
    Mask { values: Vec<f32>, rows: usize },
    /// Logistic draws `z` (`noise::logistic`), `rows x width` row-major; the layer turns them
    /// into relaxed Bernoulli masks with its own rate and `eps`, differentiably (training).
    Concrete { z: Vec<f32>, rows: usize, eps: f32 },
}

/// The dropout sites of one forward pass: one per trunk layer, the head and the log-variance head.
#[derive(Clone, Debug, Default)]
pub(crate) struct Noise {
    pub sites: Vec<Option<Site>>,
    pub temperature: f32,
}

/// What a forward pass returns.
pub(crate) struct Output {
    /// Logits (categorical) or pre-tanh means (Gaussian), `[rows, out]`.
    pub out: Tensor<2>,
    /// Log-variances, `[rows, out]`, for a heteroscedastic head (after the bound `log_var_min`, if any).
    pub log_var: Option<Tensor<2>>,
}

/// The bounded log-variance `m + sqrt((raw - m)^2 + 1) - 1` (see
/// `HeadConfig::Gaussian::log_var_min`): least value `m`, reached at `raw = m`.
pub(crate) fn bounded_log_var(raw: Tensor<2>, min: f32) -> Tensor<2> {
    raw.sub_scalar(min)
        .square()
        .add_scalar(1.0)
        .sqrt()
        .add_scalar(min - 1.0)
}

impl Net {
    /// A freshly initialised net for `params`, every weight drawn from `rng`.
    pub fn new(params: &NetParams, rng: &mut SeededRng, device: &Device) -> Self {
        let config = params.config();
        let p0 = match config.dropout {
            DropoutConfig::Concrete { init_rate, .. } => Some(init_rate),
            _ => None,
        };
        let mut convs = Vec::new();
        let mut width = params.obs_len();
        if let TrunkConfig::NatureCnn { .. } = config.trunk {
            let mut channels = config.obs_shape[0];
            for &(k, _, out) in &NATURE_CONVS {
                convs.push(Conv::new(rng, channels, out, k, device));
                channels = out;
            }
            let h = cnn_out_side(config.obs_shape[1]).expect("checked");
            let w = cnn_out_side(config.obs_shape[2]).expect("checked");
            width = channels * h * w;
        }
        let mut trunk = Vec::new();
        for &h in params.hidden() {
            trunk.push(Dense::new(rng, width, h, p0, Init::Glorot, device));
            width = h;
        }
        let head_init = match config.head {
            HeadConfig::Categorical { .. } => Init::StandardNormal,
            HeadConfig::Gaussian { .. } => Init::Glorot,
        };
        let head = Dense::new(rng, width, params.out_dim(), p0, head_init, device);
        let log_var = params
            .heteroscedastic()
            .then(|| Dense::new(rng, width, params.out_dim(), p0, Init::Glorot, device));
        let mut net = Net {
            convs,
            trunk,
            head,
            log_var,
        };
        net.number_params();
        net
    }

    /// Gives the parameters the ids 1, 2, ... in a fixed order. burn draws a random id for each
    /// new parameter, and the ids are saved with the weights and key the optimiser's state, so
    /// without this two runs of one seed would write learner files that differ in their bytes.
    fn number_params(&mut self) {
        let mut next = 0u64;
        let mut id = || {
            next += 1;
            ParamId::from(next)
        };
        for c in &mut self.convs {
            c.weight.id = id();
            c.bias.id = id();
        }
        for d in self
            .trunk
            .iter_mut()
            .chain([&mut self.head])
            .chain(self.log_var.iter_mut())
        {
            d.weight.id = id();
            d.bias.id = id();
            if let Some(p) = d.p_logit.as_mut() {
                p.id = id();
            }
        }
    }

    /// The name of dense layer `i` in site order: `trunk.{i}`, then `head`, then `log_var`.
    pub fn dense_name(&self, i: usize) -> String {
        let n = self.trunk.len();
        match i {
            i if i < n => format!("trunk.{i}"),
            i if i == n => "head".to_string(),
            _ => "log_var".to_string(),
        }
    }

    /// Every dense layer, in site order.
    pub fn dense(&self) -> impl Iterator<Item = &Dense> {
        self.trunk
            .iter()
            .chain(std::iter::once(&self.head))
            .chain(self.log_var.iter())
    }

    /// The convolution features (or the input itself for an MLP), `[rows, features]`.
    /// `x` is `[rows, obs_len]`; for the CNN it is reshaped to `[rows, channels, height, width]`.
    pub fn features(&self, x: Tensor<2>, obs_shape: &[usize]) -> Tensor<2> {
        if self.convs.is_empty() {
            return x;
        }
        let rows = x.dims()[0];
        let mut h: Tensor<4> = x.reshape([rows, obs_shape[0], obs_shape[1], obs_shape[2]]);
        for (conv, &(_, stride, _)) in self.convs.iter().zip(NATURE_CONVS.iter()) {
            let options = ConvOptions::new([stride, stride], [0, 0], [1, 1], 1);
            h = relu(conv2d(h, conv.weight.val(), Some(conv.bias.val()), options));
        }
        h.flatten(1, 3)
    }

    /// The dense part of the forward pass from features, with the dropout sites of `noise`
    /// (empty sites: the deterministic net) and the log-variance's least value (`None`: the raw output).
    pub fn forward_dense(&self, mut x: Tensor<2>, noise: Noise, log_var_min: Option<f32>) -> Output {
        let t = noise.temperature;
        let mut sites = noise.sites.into_iter();
        let mut site = || sites.next().flatten();
        for layer in &self.trunk {
            x = relu(layer.forward(x, site(), t));
        }
        let out = self.head.forward(x.clone(), site(), t);
        let log_var = self.log_var.as_ref().map(|l| {
            let raw = l.forward(x, site(), t);
            match log_var_min {
                Some(m) => bounded_log_var(raw, m),
                None => raw,
            }
        });
        Output { out, log_var }
    }

    /// `sum W^2` over every weight (dense and convolution, heads included), not the biases.
    pub fn weights_squared(&self) -> Tensor<1> {
        let mut total = self.head.weight.val().square().sum();
        for d in self.trunk.iter().chain(self.log_var.iter()) {
            total = total + d.weight.val().square().sum();
        }
        for c in &self.convs {
            total = total + c.weight.val().square().sum();
        }
        total
    }

    /// The concrete-dropout regulariser summed over the dense layers:
    /// `w_reg * sum W^2 / (1 - p) + d_reg * K * (p log p + (1 - p) log(1 - p))`, `K` the layer's
    /// input width.
    pub fn concrete_regulariser(&self, w_reg: f32, d_reg: f32) -> Option<Tensor<1>> {
        let mut total: Option<Tensor<1>> = None;
        for d in self.dense() {
            let Some(p_logit) = d.p_logit.as_ref().map(Param::val) else {
                continue;
            };
            let p = sigmoid(p_logit.clone()).reshape([1]);
            let q = sigmoid(p_logit.neg()).reshape([1]);
            let weight_term = d.weight.val().square().sum().mul_scalar(w_reg) / q.clone();
            let entropy = p.clone() * p.log() + q.clone() * q.log();
            let term = weight_term + entropy.mul_scalar(d_reg * d.input_dim() as f32);
            total = Some(match total {
                None => term,
                Some(t) => t + term,
            });
        }
        total
    }
}

/// The `[1, dims]` action bound, for `max * tanh(out)`.
pub(crate) fn gaussian_mean(out: Tensor<2>, max_action: &Tensor<2>) -> Tensor<2> {
    tanh(out) * max_action.clone()
}
