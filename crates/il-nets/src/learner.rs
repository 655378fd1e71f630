//! [`NetLearner`]: training, greedy actions and committee predictions of a burn net, and the il-core
//! `Policy` and `Learner` impls.

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Tensor, TensorData};
use il_core::{
    Action, Check, Committee, LabelledSet, Learner, LearnerError, Observation, Policy, SeededRng, UpdateStats,
};
use rand::SeedableRng;
use rand::seq::SliceRandom;

use crate::adam::Adam;
use crate::config::{Backend, DropoutConfig, HeadConfig, NetConfig, NetParams};
use crate::error::NetsError;
use crate::fused::{self, Fused};
use crate::net::{Net, Noise, gaussian_mean};
use crate::plain::PlainNet;

/// The drop rate of one dense layer's input, as a user inspects it.
#[derive(Clone, Debug, PartialEq)]
pub struct DropRate {
    /// `trunk.0`, `trunk.1`, ..., `head`, `log_var`.
    pub layer: String,
    /// Probability of dropping a unit of the layer's input.
    pub rate: f32,
}

/// A learner on a burn net: an MLP or Nature-DQN trunk, a categorical or Gaussian head, MC or
/// concrete dropout. Every random number (init, shuffles, masks) comes from seeded ChaCha8 streams,
/// so the same seed, config and calls give the same weights and predictions bit for bit.
pub struct NetLearner {
    pub(crate) params: NetParams,
    pub(crate) seed: u64,
    /// The autodiff device the net trains on.
    pub(crate) device: Device,
    pub(crate) valid_device: Device,
    /// The net on the autodiff device, trained in place.
    pub(crate) model: Net,
    /// A copy of `model` without autodiff, for predictions; refreshed after every update.
    pub(crate) valid: Net,
    /// The plain-buffer copy that the MLPs on flex predict with (`plain.rs`), refreshed with
    /// `valid`; `None` for the learners that predict through burn (the convolution nets, the
    /// ndarray backend, a categorical head with concrete dropout).
    pub(crate) plain: Option<PlainNet>,
    /// Adam's state, burn's arithmetic in one pass (`adam.rs`).
    pub(crate) optim: Adam,
    /// `[1, dims]` action bounds on the autodiff and plain devices.
    pub(crate) max_action: Option<(Tensor<2>, Tensor<2>)>,
    /// Greedy roll-out actions taken with dropout passes: the seed of the next one's stream.
    pub(crate) act_calls: u64,
    /// Evaluation actions taken with dropout passes: the seed of the next one's stream.
    pub(crate) eval_calls: u64,
    /// Updates done so far.
    pub(crate) updates: u64,
}

impl std::fmt::Debug for NetLearner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NetLearner")
            .field("config", self.params.config())
            .field("seed", &self.seed)
            .field("updates", &self.updates)
            .finish_non_exhaustive()
    }
}

/// The device of `backend`; `NetConfig`'s check refuses a backend this build leaves out.
fn plain_device(backend: Backend) -> Device {
    match backend {
        #[cfg(feature = "flex")]
        Backend::Flex => Device::flex(),
        #[cfg(feature = "ndarray")]
        #[allow(deprecated)] // burn-ndarray is deprecated upstream; the design card still names it.
        Backend::NdArray => Device::ndarray(),
        #[allow(unreachable_patterns)]
        other => unreachable!("the config check refuses backend {other:?} in this build"),
    }
}

pub(crate) fn tensor2(values: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

pub(crate) fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 tensor")
}

impl NetLearner {
    /// A learner for `config`, its weights drawn from a ChaCha8 stream seeded by `seed`.
    pub fn new(config: NetConfig, seed: u64) -> Result<Self, NetsError> {
        Ok(Self::from_params(config.check()?, seed))
    }

    /// A learner for checked parameters.
    pub fn from_params(params: NetParams, seed: u64) -> Self {
        let config = params.config();
        let valid_device = plain_device(config.backend);
        let device = valid_device.clone().autodiff();
        let mut init_rng = SeededRng::seed_from_u64(seed);
        let model = Net::new(&params, &mut init_rng, &device);
        let valid = model.valid();
        let plain = PlainNet::new(&valid, &params);
        let t = &config.training;
        let optim = Adam::new(t.grad_clip_norm);
        let max_action = match &config.head {
            HeadConfig::Gaussian { max_action, .. } => {
                let n = max_action.len();
                Some((
                    tensor2(max_action.clone(), 1, n, &device),
                    tensor2(max_action.clone(), 1, n, &valid_device),
                ))
            }
            HeadConfig::Categorical { .. } => None,
        };
        NetLearner {
            params,
            seed,
            device,
            valid_device,
            model,
            valid,
            plain,
            optim,
            max_action,
            act_calls: 0,
            eval_calls: 0,
            updates: 0,
        }
    }

    /// The checked parameters.
    pub fn params(&self) -> &NetParams {
        &self.params
    }

    /// The configuration.
    pub fn config(&self) -> &NetConfig {
        self.params.config()
    }

    /// The seed the weights were drawn from.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The drop rate of every dense layer's input that has dropout: the learned rates with
    /// concrete dropout, the fixed rate of the hidden layers with MC dropout, none without.
    pub fn drop_rates(&self) -> Vec<DropRate> {
        let n = self.model.trunk.len();
        let name = |i: usize| self.valid.dense_name(i);
        match self.config().dropout {
            DropoutConfig::None => Vec::new(),
            DropoutConfig::Mc { rate } => (1..=n).map(|i| DropRate { layer: name(i), rate }).collect(),
            DropoutConfig::Concrete { .. } => self
                .valid
                .dense()
                .enumerate()
                .filter_map(|(i, d)| d.rate().map(|rate| DropRate { layer: name(i), rate }))
                .collect(),
        }
    }

    /// Copies the observations into one row-major buffer, checking shape and finiteness (the
    /// first bad row's error).
    fn gather<'a>(&self, states: impl ExactSizeIterator<Item = &'a Observation>) -> Result<Vec<f32>, NetsError> {
        let config = self.config();
        let d = self.params.obs_len();
        let mlp = self.model.convs.is_empty();
        let mut buf = vec![0.0f32; states.len() * d];
        for ((index, obs), out) in states.enumerate().zip(buf.chunks_exact_mut(d.max(1))) {
            let fits = if mlp {
                obs.len() == d
            } else {
                obs.shape() == config.obs_shape.as_slice()
            };
            if !fits {
                return Err(NetsError::ObservationShape {
                    index,
                    expected: config.obs_shape.clone(),
                    got: obs.shape().to_vec(),
                });
            }
            obs.write_to(out);
            // Every value tested without an early exit (one SIMD pass), the position found only
            // for a bad row.
            if !out.iter().fold(true, |all, x| all & x.is_finite()) {
                let position = out.iter().position(|x| !x.is_finite()).expect("a value is not finite");
                return Err(NetsError::ObservationNotFinite {
                    index,
                    position,
                    value: out[position],
                });
            }
        }
        Ok(buf)
    }

    pub(crate) fn gather_refs(&self, states: &[&Observation]) -> Result<Vec<f32>, NetsError> {
        self.gather(states.iter().copied())
    }

    /// Checks the labels and lays them out as training targets: one-hot rows or action values.
    fn targets(&self, data: &LabelledSet) -> Result<Vec<f32>, NetsError> {
        let dims = self.params.out_dim();
        let mut out = vec![0.0f32; data.len() * dims];
        for (i, action) in data.actions().iter().enumerate() {
            let row = &mut out[i * dims..(i + 1) * dims];
            match (&self.config().head, action) {
                (HeadConfig::Categorical { classes }, Action::Discrete(a)) if a < classes => row[*a] = 1.0,
                (HeadConfig::Gaussian { .. }, Action::Continuous(v))
                    if v.len() == dims && v.iter().all(|x| x.is_finite()) =>
                {
                    row.copy_from_slice(v)
                }
                (head, got) => {
                    let expected = match head {
                        HeadConfig::Categorical { classes } => format!("a discrete action below {classes}"),
                        HeadConfig::Gaussian { .. } => format!("{dims} finite continuous values"),
                    };
                    return Err(NetsError::Label {
                        index: i,
                        expected,
                        got: format!("{got:?}"),
                    });
                }
            }
        }
        Ok(out)
    }

    /// The minibatch loss, with the original's reductions: cross-entropy summed over the rows;
    /// MSE averaged over every element; the heteroscedastic term summed over action dims and
    /// averaged over the rows, with the concrete-dropout regulariser (N = `n_total`) added once per
    /// action dim; and `l2 * sum W^2 / 2`.
    pub(crate) fn loss(&self, model: &Net, x: Tensor<2>, y: Tensor<2>, noise: Noise, n_total: usize) -> Tensor<1> {
        let rows = x.dims()[0] as f32;
        let dims = self.params.out_dim() as f32;
        let feats = model.features(x, &self.config().obs_shape);
        let out = model.forward_dense(feats, noise, self.params.log_var_min());
        let (mut loss, regulariser_copies) = match (&self.max_action, out.log_var) {
            (None, _) => ((log_softmax(out.out, 1) * y).sum().neg(), 1.0),
            (Some((max_a, _)), log_var) => {
                let err2 = (y - gaussian_mean(out.out, max_a)).square();
                match log_var {
                    Some(lv) => ((err2 * lv.clone().neg().exp() + lv).sum().div_scalar(rows), dims),
                    None => (err2.sum().div_scalar(rows * dims), 1.0),
                }
            }
        };
        let t = &self.config().training;
        if t.l2 > 0.0 {
            loss = loss + model.weights_squared().mul_scalar(t.l2 / 2.0);
        }
        if let DropoutConfig::Concrete { length_scale, .. } = self.config().dropout {
            let n = n_total as f32;
            if let Some(reg) = model.concrete_regulariser(length_scale * length_scale / n, 2.0 / n) {
                loss = loss + reg.mul_scalar(regulariser_copies);
            }
        }
        loss
    }

    /// One update: warm-started epochs of shuffled minibatches over the whole labelled set.
    pub fn train(&mut self, data: &LabelledSet, rng: &mut SeededRng) -> Result<UpdateStats, NetsError> {
        self.train_with(data, rng, true)
    }

    /// [`train`](Self::train), through burn's graph when `plain_buffers` is false even where the
    /// plain-buffer update applies (the tests compare the two).
    pub(crate) fn train_with(
        &mut self,
        data: &LabelledSet,
        rng: &mut SeededRng,
        plain_buffers: bool,
    ) -> Result<UpdateStats, NetsError> {
        let _flush = crate::cpu::FlushDenormals::new();
        if data.is_empty() {
            return Err(NetsError::EmptyData);
        }
        let n = data.len();
        let x_all = self.gather(data.observations().iter())?;
        let y_all = self.targets(data)?;
        let d = self.params.obs_len();
        let dims = self.params.out_dim();
        let t = self.config().training.clone();
        let mut order: Vec<usize> = (0..n).collect();
        let mut model = self.model.clone();
        let mut steps = 0usize;
        let mut epoch_loss: Option<Tensor<1>> = None;
        let mut epoch_steps = 0usize;
        let batch_size = t.batch_size_for(n);
        let out_of_steps = |steps: usize| t.max_steps.is_some_and(|m| steps >= m);
        // The dense concrete-dropout learners train on plain buffers (`fused.rs`), the same
        // arithmetic as the graph below up to rounding, with the same draws.
        let mut fused = fused::loss_settings(&self.params)
            .filter(|_| plain_buffers)
            .map(|loss| Fused::from_net(&model, loss));
        let mut fused_sum = 0.0f32;
        let (mut x_batch, mut y_batch) = (Vec::new(), Vec::new());
        'epochs: for _ in 0..t.epochs {
            if out_of_steps(steps) {
                break;
            }
            order.shuffle(rng);
            epoch_loss = None;
            epoch_steps = 0;
            for batch in order.chunks(batch_size) {
                if out_of_steps(steps) {
                    break 'epochs;
                }
                let rows = batch.len();
                // Taken (the graph's path keeps them in its tensors), else reused step to step.
                let mut xb = std::mem::take(&mut x_batch);
                let mut yb = std::mem::take(&mut y_batch);
                xb.clear();
                yb.clear();
                for &i in batch {
                    xb.extend_from_slice(&x_all[i * d..(i + 1) * d]);
                    yb.extend_from_slice(&y_all[i * dims..(i + 1) * dims]);
                }
                let noise = self.sample_noise(rows, rng, true);
                if let Some(f) = fused.as_mut() {
                    let value = f.loss_and_gradient(&xb, &yb, rows, &noise.sites, n);
                    (x_batch, y_batch) = (xb, yb);
                    f.step(&mut self.optim, t.learning_rate as f32, t.grad_clip_norm);
                    fused_sum = if epoch_steps == 0 { value } else { fused_sum + value };
                    steps += 1;
                    epoch_steps += 1;
                    continue;
                }
                let x = tensor2(xb, rows, d, &self.device);
                let y = tensor2(yb, rows, dims, &self.device);
                let loss = self.loss(&model, x, y, noise, n);
                let detached = loss.clone().detach();
                epoch_loss = Some(match epoch_loss {
                    None => detached,
                    Some(sum) => sum + detached,
                });
                let grads = GradientsParams::from_grads(loss.backward(), &model);
                model = self.optim.step(t.learning_rate, model, grads);
                steps += 1;
                epoch_steps += 1;
            }
        }
        let loss = match fused {
            Some(f) => {
                model = f.write_to(model);
                (epoch_steps > 0).then(|| f64::from(fused_sum) / epoch_steps as f64)
            }
            None => epoch_loss.map(|l| f64::from(to_vec(l)[0]) / epoch_steps as f64),
        };
        self.model = model;
        self.refresh_predictions();
        self.updates += 1;
        if let Some(l) = loss.filter(|l| !l.is_finite()) {
            return Err(NetsError::NotFinite {
                what: "training loss".into(),
                value: l,
            });
        }
        let dropout_rates = match self.config().dropout {
            DropoutConfig::Concrete { .. } => self.drop_rates().iter().map(|r| f64::from(r.rate)).collect(),
            DropoutConfig::None | DropoutConfig::Mc { .. } => Vec::new(),
        };
        Ok(UpdateStats {
            loss,
            steps,
            dropout_rates,
        })
    }

    /// The net without autodiff that predictions use (the trained weights).
    pub(crate) fn valid_net(&self) -> &Net {
        &self.valid
    }

    /// Replaces the nets after a load.
    pub(crate) fn set_model(&mut self, model: Net) {
        self.model = model;
        self.refresh_predictions();
    }

    /// The predictions' copies of `model`: burn's net without autodiff, and the plain buffers.
    fn refresh_predictions(&mut self) {
        self.valid = self.model.valid();
        self.plain = PlainNet::new(&self.valid, &self.params);
    }
}

impl Policy for NetLearner {
    fn act(&mut self, obs: &Observation) -> Result<Action, LearnerError> {
        Ok(self.greedy(obs)?)
    }
}

impl Learner for NetLearner {
    fn update(&mut self, data: &LabelledSet, rng: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        Ok(self.train(data, rng)?)
    }

    fn committee(&mut self, states: &[&Observation], rng: &mut SeededRng) -> Result<Committee, LearnerError> {
        Ok(self.predict_committee(states, rng)?)
    }

    fn act_eval(&mut self, obs: &Observation) -> Result<Action, LearnerError> {
        Ok(self.greedy_eval(obs)?)
    }

    /// A copy of the net for evaluation on other threads, where evaluation is the deterministic
    /// net (the original's rule for MC dropout, and every net without dropout); `None` where it
    /// draws dropout passes from the learner's evaluation stream (concrete dropout), whose order
    /// a parallel evaluation would change.
    fn eval_policy(&self) -> Option<Box<dyn Policy + Send>> {
        let deterministic = self.params.eval_passes() == 0 || matches!(self.config().dropout, DropoutConfig::None);
        if !deterministic {
            return None;
        }
        let mut copy = NetLearner::from_params(self.params.clone(), self.seed);
        copy.set_model(self.model.clone());
        Some(Box::new(EvalCopy(copy)))
    }
}

/// A [`NetLearner`]'s deterministic evaluation rule on a copy of its net (`Learner::eval_policy`).
struct EvalCopy(NetLearner);

impl Policy for EvalCopy {
    fn act(&mut self, obs: &Observation) -> Result<Action, LearnerError> {
        Ok(self.0.greedy_eval(obs)?)
    }
}
