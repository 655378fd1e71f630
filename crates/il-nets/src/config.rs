//! Learner configuration: an unchecked serde config, checked once into [`NetParams`] (linfa's ParamGuard).

use il_core::{Check, ConfigError, FieldPath};
use serde::{Deserialize, Serialize};

/// The trunk that turns an observation into features for the heads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrunkConfig {
    /// Dense ReLU layers of the given widths over the flattened observation.
    Mlp {
        /// Widths of the hidden layers, input side first.
        hidden: Vec<usize>,
    },
    /// The Nature-DQN convolutions (32 8x8 stride 4, 64 4x4 stride 2, 64 3x3 stride 1, ReLU) over a
    /// `[channels, height, width]` observation, then dense ReLU layers of the given widths.
    NatureCnn {
        /// Widths of the dense layers after the convolutions.
        hidden: Vec<usize>,
    },
}

/// The loss of a Gaussian head.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GaussianLoss {
    /// Eq. 3.3, as the original: `exp(-log_var) * (a* - mean)^2 + log_var`, summed over action
    /// dims and averaged over the batch; with concrete dropout its regulariser is added once per
    /// action dim. The head has a log-variance output, bounded below (see
    /// [`HeadConfig::Gaussian::log_var_min`]).
    Heteroscedastic,
    /// Mean squared error averaged over every element (rows x action dims), as the original. No
    /// log-variance output.
    Mse,
}

/// What the net predicts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum HeadConfig {
    /// A softmax over `classes` discrete actions, trained with cross-entropy.
    Categorical {
        /// Number of discrete actions.
        classes: usize,
    },
    /// Continuous actions: mean `max_action * tanh(.)` per dimension, and a log-variance output
    /// with the heteroscedastic loss.
    Gaussian {
        /// Bound of each action dimension (the mean lies in `[-max, max]`); its length is the
        /// action dimension.
        max_action: Vec<f32>,
        /// The training loss.
        loss: GaussianLoss,
        /// The least value `m` of the heteroscedastic head's log-variance: it is
        /// `m + sqrt((r - m)^2 + 1) - 1` of the raw output `r`. Far from `m` that is `|r - m|`
        /// plus a constant (within `1 / (2 |r - m|)`), so above it the head is the original's
        /// unbounded one shifted by a constant its bias absorbs; the gradient `(r - m) /
        /// sqrt((r - m)^2 + 1)` lies in (-1, 1), never overflows, and vanishes only at `r = m`,
        /// the least value itself, where a state with an exact label rests. `exp(-log_var)` stays
        /// at most `exp(-m)`. Why: exact labels (the scripted Fetch experts' +-1 gripper) drive an
        /// unbounded log-variance to overflow; a hard clamp passes no gradient, so the mean of a
        /// state at the clamp never learns a new sign; and a one-sided smooth floor (gradient
        /// falling off towards it but never zero) lets Adam push the raw output away without
        /// bound, thousands of units on PickAndPlace, from where a wrong label cannot raise it
        /// again. `null`: unbounded, as the original (a deviation the report lists otherwise).
        /// Unused by the MSE loss.
        #[serde(default = "default_log_var_min")]
        log_var_min: Option<f32>,
    },
}

/// The default least value of the log-variance: variances of at least about 4.5e-5.
pub const DEFAULT_LOG_VAR_MIN: f32 = -10.0;

fn default_log_var_min() -> Option<f32> {
    Some(DEFAULT_LOG_VAR_MIN)
}

/// Dropout of the dense layers, which is also what makes the committee.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DropoutConfig {
    /// No dropout: every committee member is the same net.
    None,
    /// Plain (MC) dropout at a fixed rate after every hidden dense layer, in training and in
    /// committee passes (inverted: kept units scaled by `1 / (1 - rate)`).
    Mc {
        /// Probability of dropping a unit, in `[0, 1)`.
        rate: f32,
    },
    /// Concrete dropout (Gal, Hron & Kendall 2017) on the input of every dense layer, both heads
    /// included, each with its own learnable rate.
    Concrete {
        /// Rate every layer starts from, in `(0, 1)`.
        init_rate: f32,
        /// Temperature of the relaxed Bernoulli mask.
        temperature: f32,
        /// Prior length scale `l`; the weight regulariser is `l^2 / N`.
        length_scale: f32,
        /// Added inside the four logarithms of the relaxed mask, `log(p + eps) - log(1 - p + eps)
        /// + log(u + eps) - log(1 - u + eps)`, as the original's `eps = 1e-7` (the default). It
        /// matters once a rate falls near `eps`: the masks then stop following the rate.
        #[serde(default = "default_concrete_eps")]
        eps: f32,
    },
}

/// The original's `eps` in concrete dropout's logarithms.
pub const DEFAULT_CONCRETE_EPS: f32 = 1e-7;

fn default_concrete_eps() -> f32 {
    DEFAULT_CONCRETE_EPS
}

impl Default for DropoutConfig {
    /// MC dropout at 0.05, as the original code.
    fn default() -> Self {
        DropoutConfig::Mc { rate: 0.05 }
    }
}

impl DropoutConfig {
    /// Concrete dropout with the original's constants: rates start at 0.1, temperature 0.1,
    /// length scale 5e-7, `eps` 1e-7.
    pub fn concrete() -> Self {
        DropoutConfig::Concrete {
            init_rate: 0.1,
            temperature: 0.1,
            length_scale: 5e-7,
            eps: DEFAULT_CONCRETE_EPS,
        }
    }
}

/// Training of one update.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Passes over the whole labelled set per update.
    pub epochs: usize,
    /// Minibatch size (the last minibatch of an epoch may be smaller).
    pub batch_size: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// L2 regularisation, as the original's `l2 * sum W^2 / 2` over every kernel (heads and
    /// convolutions included, not biases), added to the loss.
    pub l2: f32,
    /// Each parameter tensor's gradient is clipped to this L2 norm; `None` for no clipping.
    pub grad_clip_norm: Option<f32>,
    /// The cheaper mode: stop an update after this many gradient steps. `None` trains all epochs,
    /// as the original.
    pub max_steps: Option<usize>,
    /// Larger minibatches once the labelled set is large (the original's Space Invaders learner:
    /// 1024 above 10,000 labels). `None`: `batch_size` throughout.
    pub large_batches: Option<LargeBatches>,
}

/// A second minibatch size for large labelled sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LargeBatches {
    /// Updates on more labels than this use `batch_size`.
    pub above_labels: usize,
    /// The minibatch size of those updates.
    pub batch_size: usize,
}

impl TrainConfig {
    /// The minibatch size of an update on `labels` labels.
    pub fn batch_size_for(&self, labels: usize) -> usize {
        match self.large_batches {
            Some(large) if labels > large.above_labels => large.batch_size,
            _ => self.batch_size,
        }
    }
}

impl Default for TrainConfig {
    /// The original's training: 10 epochs of minibatches of 32, Adam 1e-3, no L2, clipping at 10.
    fn default() -> Self {
        TrainConfig {
            epochs: 10,
            batch_size: 32,
            learning_rate: 1e-3,
            l2: 0.0,
            grad_clip_norm: Some(10.0),
            max_steps: None,
            large_batches: None,
        }
    }
}

/// burn's CPU backend the learner runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// burn-flex, pure Rust.
    Flex,
    /// burn-ndarray (deprecated upstream, named by the design card).
    NdArray,
}

impl Default for Backend {
    /// flex, unless this build leaves flex out (the `flex` feature) and keeps ndarray.
    fn default() -> Self {
        if cfg!(feature = "flex") || !cfg!(feature = "ndarray") {
            Backend::Flex
        } else {
            Backend::NdArray
        }
    }
}

impl Backend {
    /// The cargo feature this backend needs, if this build leaves it out.
    pub(crate) fn missing_feature(self) -> Option<&'static str> {
        match self {
            Backend::Flex if !cfg!(feature = "flex") => Some("flex"),
            Backend::NdArray if !cfg!(feature = "ndarray") => Some("ndarray"),
            _ => None,
        }
    }
}

/// The unchecked configuration of a [`NetLearner`](crate::NetLearner). Call [`Check::check`]
/// (or pass it to [`NetLearner::new`](crate::NetLearner::new), which does).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetConfig {
    /// Shape of the observations: `[n]` for an MLP (any shape is flattened), `[channels, height,
    /// width]` for the CNN.
    pub obs_shape: Vec<usize>,
    /// The trunk.
    pub trunk: TrunkConfig,
    /// The head.
    pub head: HeadConfig,
    /// Dropout (and so the committee).
    #[serde(default)]
    pub dropout: DropoutConfig,
    /// Training of each update.
    #[serde(default)]
    pub training: TrainConfig,
    /// Stochastic passes per state in a committee prediction.
    #[serde(default = "default_committee_passes")]
    pub committee_passes: usize,
    /// Passes averaged for the greedy action in training roll-outs: 0 acts from the deterministic
    /// net (dropout off); T > 0 acts from the mean of T dropout passes, as the original does in
    /// every pool-mode (QE-DAgger) roll-out with T = 32.
    #[serde(default)]
    pub act_passes: usize,
    /// Passes averaged for the greedy action at evaluation. `None`: the original's rule, the
    /// deterministic net for MC dropout and one stochastic pass for concrete dropout (whose
    /// dropout the original never turns off); see [`NetParams::eval_passes`].
    #[serde(default)]
    pub eval_passes: Option<usize>,
    /// The CPU backend.
    #[serde(default)]
    pub backend: Backend,
}

fn default_committee_passes() -> usize {
    32
}

impl NetConfig {
    /// A categorical MLP for `obs_dim` inputs and `classes` discrete actions, with the original's
    /// training and MC dropout at 0.05.
    pub fn categorical(obs_dim: usize, classes: usize, hidden: Vec<usize>) -> Self {
        NetConfig {
            obs_shape: vec![obs_dim],
            trunk: TrunkConfig::Mlp { hidden },
            head: HeadConfig::Categorical { classes },
            dropout: DropoutConfig::default(),
            training: TrainConfig::default(),
            committee_passes: default_committee_passes(),
            act_passes: 0,
            eval_passes: None,
            backend: Backend::default(),
        }
    }

    /// A Gaussian MLP for `obs_dim` inputs and actions bounded by `max_action`, with the
    /// heteroscedastic loss and concrete dropout (the original's Fetch learner with concrete
    /// dropout: clipping at 50, no L2 besides the concrete regulariser).
    pub fn gaussian(obs_dim: usize, max_action: Vec<f32>, hidden: Vec<usize>) -> Self {
        NetConfig {
            obs_shape: vec![obs_dim],
            trunk: TrunkConfig::Mlp { hidden },
            head: HeadConfig::Gaussian {
                max_action,
                loss: GaussianLoss::Heteroscedastic,
                log_var_min: default_log_var_min(),
            },
            dropout: DropoutConfig::concrete(),
            training: TrainConfig {
                grad_clip_norm: Some(50.0),
                ..TrainConfig::default()
            },
            committee_passes: default_committee_passes(),
            act_passes: 0,
            eval_passes: None,
            backend: Backend::default(),
        }
    }
}

impl Check for NetConfig {
    type Checked = NetParams;

    /// Checks every field once, returning the first invalid one with its value.
    fn check_at(&self, at: &FieldPath) -> Result<NetParams, ConfigError> {
        let err = |field: &str, value: &dyn std::fmt::Display, reason: &str| at.field(field).error(value, reason);
        let shape = &self.obs_shape;
        if shape.is_empty() || shape.contains(&0) {
            return Err(err(
                "obs_shape",
                &format!("{shape:?}"),
                "needs at least one dimension, all positive",
            ));
        }
        let (hidden, field) = match &self.trunk {
            TrunkConfig::Mlp { hidden } => (hidden, "trunk.hidden"),
            TrunkConfig::NatureCnn { hidden } => {
                if shape.len() != 3 {
                    return Err(err(
                        "obs_shape",
                        &format!("{shape:?}"),
                        "the CNN trunk takes [channels, height, width]",
                    ));
                }
                if cnn_out_side(shape[1]).is_none() || cnn_out_side(shape[2]).is_none() {
                    return Err(err(
                        "obs_shape",
                        &format!("{shape:?}"),
                        "frames must be at least 36x36 for the Nature-DQN convolutions",
                    ));
                }
                (hidden, "trunk.hidden")
            }
        };
        if hidden.is_empty() || hidden.contains(&0) {
            return Err(err(
                field,
                &format!("{hidden:?}"),
                "needs at least one hidden layer, all widths positive",
            ));
        }
        match &self.head {
            HeadConfig::Categorical { classes } if *classes < 2 => {
                return Err(err("head.classes", classes, "needs at least 2 classes"));
            }
            HeadConfig::Gaussian {
                max_action,
                log_var_min,
                ..
            } => {
                if max_action.is_empty() || max_action.iter().any(|m| !m.is_finite() || *m <= 0.0) {
                    return Err(err(
                        "head.max_action",
                        &format!("{max_action:?}"),
                        "needs at least one dimension, each bound finite and positive",
                    ));
                }
                if let Some(m) = log_var_min
                    && !(m.is_finite() && (-80.0..=80.0).contains(m))
                {
                    return Err(err(
                        "head.log_var_min",
                        m,
                        "must be finite and within [-80, 80] (exp(-log_var_min) must fit an f32), or null",
                    ));
                }
            }
            HeadConfig::Categorical { .. } => {}
        }
        match self.dropout {
            DropoutConfig::None => {}
            DropoutConfig::Mc { rate } => {
                if !(0.0..1.0).contains(&rate) {
                    return Err(err("dropout.rate", &rate, "must lie in [0, 1)"));
                }
            }
            DropoutConfig::Concrete {
                init_rate,
                temperature,
                length_scale,
                eps,
            } => {
                if !(init_rate > 0.0 && init_rate < 1.0) {
                    return Err(err("dropout.init_rate", &init_rate, "must lie in (0, 1)"));
                }
                if !(temperature.is_finite() && temperature > 0.0) {
                    return Err(err("dropout.temperature", &temperature, "must be finite and positive"));
                }
                if !(length_scale.is_finite() && length_scale >= 0.0) {
                    return Err(err(
                        "dropout.length_scale",
                        &length_scale,
                        "must be finite and non-negative",
                    ));
                }
                if !(eps.is_finite() && (0.0..0.5).contains(&eps)) {
                    return Err(err("dropout.eps", &eps, "must lie in [0, 0.5)"));
                }
            }
        }
        let t = &self.training;
        if t.epochs == 0 {
            return Err(err("training.epochs", &t.epochs, "must be at least 1"));
        }
        if t.batch_size == 0 {
            return Err(err("training.batch_size", &t.batch_size, "must be at least 1"));
        }
        if !(t.learning_rate.is_finite() && t.learning_rate > 0.0) {
            return Err(err(
                "training.learning_rate",
                &t.learning_rate,
                "must be finite and positive",
            ));
        }
        if !(t.l2.is_finite() && t.l2 >= 0.0) {
            return Err(err("training.l2", &t.l2, "must be finite and non-negative"));
        }
        if let Some(c) = t.grad_clip_norm
            && !(c.is_finite() && c > 0.0)
        {
            return Err(err("training.grad_clip_norm", &c, "must be finite and positive"));
        }
        if t.max_steps == Some(0) {
            return Err(err(
                "training.max_steps",
                &0,
                "must be at least 1 (or absent for full epochs)",
            ));
        }
        if let Some(large) = t.large_batches
            && large.batch_size == 0
        {
            return Err(err("training.large_batches.batch_size", &0, "must be at least 1"));
        }
        if self.committee_passes == 0 {
            return Err(err("committee_passes", &0, "must be at least 1"));
        }
        if let Some(field) = self.too_large() {
            return Err(err(
                field,
                &format!("{:?}", if field == "obs_shape" { shape } else { hidden }),
                &format!("the net would have more than {MAX_PARAMS} parameters (16 GiB of f32)"),
            ));
        }
        if let Some(feature) = self.backend.missing_feature() {
            return Err(err(
                "backend",
                &feature,
                &format!("this build of il-nets leaves it out: enable the il-nets cargo feature `{feature}`"),
            ));
        }
        Ok(NetParams(self.clone()))
    }
}

/// Most parameters a learner may have: 2^32 f32 values take 16 GiB.
const MAX_PARAMS: u64 = 1 << 32;

impl NetConfig {
    /// Which field makes the net larger than [`MAX_PARAMS`] (`obs_shape` when the observation
    /// alone has too many values), computed without overflow; `None` when it fits. Shapes and
    /// widths are already known to be positive, and CNN frames large enough.
    fn too_large(&self) -> Option<&'static str> {
        let big = |n: u64| n > MAX_PARAMS;
        let obs = self
            .obs_shape
            .iter()
            .try_fold(1u64, |acc, &d| acc.checked_mul(d as u64))
            .filter(|&n| !big(n));
        let Some(obs) = obs else {
            return Some("obs_shape");
        };
        let out = match &self.head {
            HeadConfig::Categorical { classes } => *classes as u64,
            HeadConfig::Gaussian { max_action, .. } => max_action.len() as u64,
        };
        let (mut total, mut width, hidden) = match &self.trunk {
            TrunkConfig::Mlp { hidden } => (0u64, obs, hidden),
            TrunkConfig::NatureCnn { hidden } => {
                let mut channels = self.obs_shape[0] as u64;
                let mut total = 0u64;
                for &(k, _, out) in &crate::net::NATURE_CONVS {
                    total += channels * (k * k) as u64 * out as u64 + out as u64;
                    channels = out as u64;
                }
                let h = cnn_out_side(self.obs_shape[1]).expect("checked") as u64;
                let w = cnn_out_side(self.obs_shape[2]).expect("checked") as u64;
                (total, channels * h * w, hidden)
            }
        };
        // The dense layers, then the head and a log-variance head of the same size.
        let mut add = |inputs: u64, outputs: u64| {
            let layer = inputs.checked_mul(outputs).and_then(|n| n.checked_add(outputs + 1));
            total = layer.and_then(|l| total.checked_add(l)).filter(|&t| !big(t))?;
            Some(())
        };
        for &h in hidden {
            if add(width, h as u64).is_none() {
                return Some("trunk.hidden");
            }
            width = h as u64;
        }
        add(width, out)
            .and_then(|()| add(width, out))
            .is_none()
            .then_some("trunk.hidden")
    }
}

/// Side of a square frame after the three Nature-DQN convolutions, if it is large enough.
pub(crate) fn cnn_out_side(side: usize) -> Option<usize> {
    let a = side.checked_sub(8)? / 4 + 1;
    let b = a.checked_sub(4)? / 2 + 1;
    let c = b.checked_sub(3)? + 1;
    Some(c)
}

/// A checked [`NetConfig`]: every field is valid.
#[derive(Clone, Debug, PartialEq)]
pub struct NetParams(NetConfig);

impl NetParams {
    /// The configuration.
    pub fn config(&self) -> &NetConfig {
        &self.0
    }

    /// Values in one observation.
    pub fn obs_len(&self) -> usize {
        self.0.obs_shape.iter().product()
    }

    /// Number of outputs of the (mean or logit) head: classes or action dimensions.
    pub fn out_dim(&self) -> usize {
        match &self.0.head {
            HeadConfig::Categorical { classes } => *classes,
            HeadConfig::Gaussian { max_action, .. } => max_action.len(),
        }
    }

    /// Passes averaged for the greedy action at evaluation: `eval_passes`, or the original's rule
    /// (0, the deterministic net, except 1 stochastic pass with concrete dropout).
    pub fn eval_passes(&self) -> usize {
        self.0.eval_passes.unwrap_or(match self.0.dropout {
            DropoutConfig::Concrete { .. } => 1,
            DropoutConfig::None | DropoutConfig::Mc { .. } => 0,
        })
    }

    /// The least log-variance of a heteroscedastic head (`None`: unbounded or no head).
    pub fn log_var_min(&self) -> Option<f32> {
        match &self.0.head {
            HeadConfig::Gaussian { log_var_min, .. } if self.heteroscedastic() => *log_var_min,
            _ => None,
        }
    }

    /// Whether the head has a log-variance output.
    pub fn heteroscedastic(&self) -> bool {
        matches!(
            self.0.head,
            HeadConfig::Gaussian {
                loss: GaussianLoss::Heteroscedastic,
                ..
            }
        )
    }

    /// The hidden widths of the dense trunk.
    pub fn hidden(&self) -> &[usize] {
        match &self.0.trunk {
            TrunkConfig::Mlp { hidden } | TrunkConfig::NatureCnn { hidden } => hidden,
        }
    }
}

impl TryFrom<NetConfig> for NetParams {
    type Error = ConfigError;
    fn try_from(c: NetConfig) -> Result<Self, ConfigError> {
        c.check()
    }
}

#[cfg(test)]
#[path = "config_tests.rs"]
mod tests;
