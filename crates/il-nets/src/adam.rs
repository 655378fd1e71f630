//! Adam with gradient-norm clipping in one pass over each parameter: burn's `AdamConfig` (betas
//! 0.9 and 0.999, epsilon 1e-8, no weight decay) after burn's `GradientClipping::Norm`, the same
//! f32 operations in the same order, so that the weights and the saved state are those of burn's
//! `ModuleOptimizer` bit for bit (`adam_tests.rs` checks both against it).
//!
//! burn runs Adam as about a dozen tensor operations per parameter, each with a buffer of its
//! own (up to 256 KiB for the Fetch net's kernels) and each behind the optimiser's per-parameter
//! bookkeeping; here the moments live in plain vectors and one loop updates them and the weights.
//! The clipping norm is still computed by burn's own operations, since its sum's order of
//! additions is burn's.

use std::collections::BTreeMap;
use std::collections::btree_map::Entry;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::{Bytes, Tensor, TensorData};
use burn_pack::{Reader, Scalar, Writer};

use crate::cpu::Kernel;

const BETA_1: f32 = 0.9;
const BETA_2: f32 = 0.999;
const EPSILON: f32 = 1e-8;

/// Names of the state in a burnpack, as burn's `ModuleOptimizer` writes them: tensors
/// `{id}.momentum.moment_1` and `{id}.momentum.moment_2`, scalars `{id}.momentum.time` and
/// `{id}.__rank`, and the parameter's module path as metadata `{id}`.
const MOMENT_1: &str = "momentum.moment_1";
const MOMENT_2: &str = "momentum.moment_2";
const TIME: &str = "momentum.time";
const RANK: &str = "__rank";

/// One parameter's Adam state.
#[derive(Clone, Debug, PartialEq)]
struct Moments {
    /// Steps taken (burn's `time`).
    time: usize,
    shape: Vec<usize>,
    /// The parameter's module path (`trunk.0.weight`), saved as burn saves it.
    path: String,
    /// First and second moments, row-major.
    first: Vec<f32>,
    second: Vec<f32>,
}

/// Adam's state for every parameter that has had a gradient, keyed by parameter id.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Adam {
    clip_norm: Option<f32>,
    state: BTreeMap<u64, Moments>,
    corrections: Corrections,
}

/// The bias corrections of the last step's `time` (every parameter of a net takes its steps
/// together, so they share it): two `powi` calls and a square root per parameter and step were a
/// few percent of a LunarLander step. A cache of a function of `time` alone: any two are equal.
#[derive(Clone, Debug, Default)]
struct Corrections(Option<(i32, [f32; 2])>);

impl PartialEq for Corrections {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Corrections {
    /// `[sqrt(1 - beta2^t) / (1 - beta1^t), epsilon sqrt(1 - beta2^t)]` at `time` `t`.
    #[inline(always)]
    fn at(&mut self, time: i32) -> [f32; 2] {
        match self.0 {
            Some((t, c)) if t == time => c,
            _ => {
                let bias_correction2_sqrt = (1.0 - BETA_2.powi(time)).sqrt();
                let c = [
                    bias_correction2_sqrt / (1.0 - BETA_1.powi(time)),
                    EPSILON * bias_correction2_sqrt,
                ];
                self.0 = Some((time, c));
                c
            }
        }
    }
}

impl Adam {
    /// Adam with no state yet, clipping each parameter's gradient to `clip_norm` (L2) if set.
    pub(crate) fn new(clip_norm: Option<f32>) -> Self {
        Adam {
            clip_norm,
            state: BTreeMap::new(),
            corrections: Corrections::default(),
        }
    }

    /// One step with learning rate `lr` on every parameter of `module` that `grads` has.
    pub(crate) fn step<M: Module>(&mut self, lr: f64, module: M, mut grads: GradientsParams) -> M {
        module.map(&mut Stepper {
            adam: self,
            grads: &mut grads,
            // burn's `mul_scalar(lr)` rounds the f64 rate to the tensor's f32.
            lr: lr as f32,
            path: Vec::new(),
        })
    }

    /// Updates `params` in place from their gradient `grad` scaled by its clipping coefficient
    /// `scale`, as burn's `Adam::step` after `clip_gradient` computes it: the moments, then the
    /// bias-corrected step, each element in one pass. `path` (the module path) is joined only for a
    /// parameter's first step: it names the parameter in the saved state and does not change.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn update(
        &mut self,
        id: u64,
        path: &[String],
        shape: &[usize],
        params: &mut [f32],
        grad: &[f32],
        scale: f32,
        lr: f32,
    ) {
        let (f1, f2) = (1.0 - BETA_1, 1.0 - BETA_2);
        let (moments, first_step) = match self.state.entry(id) {
            Entry::Vacant(slot) => {
                let n = params.len();
                let m = slot.insert(Moments {
                    time: 0,
                    shape: shape.to_vec(),
                    path: path.join("."),
                    first: vec![0.0; n],
                    second: vec![0.0; n],
                });
                (m, true)
            }
            Entry::Occupied(slot) => (slot.into_mut(), false),
        };
        moments.time += 1;
        let [combined_factor, epsilon] = self.corrections.at(moments.time as i32);
        let elements = params
            .iter_mut()
            .zip(moments.first.iter_mut())
            .zip(moments.second.iter_mut())
            .zip(grad);
        if first_step {
            // burn starts the moments at (1 - beta) g and (1 - beta) g^2, not from zeros.
            for (((p, m1), m2), &g) in elements {
                let g = g * scale;
                *m1 = g * f1;
                *m2 = (g * g) * f2;
                *p -= ((*m1 * combined_factor) / (m2.sqrt() + epsilon)) * lr;
            }
        } else {
            for (((p, m1), m2), &g) in elements {
                let g = g * scale;
                *m1 = *m1 * BETA_1 + g * f1;
                *m2 = *m2 * BETA_2 + (g * g) * f2;
                *p -= ((*m1 * combined_factor) / (m2.sqrt() + epsilon)) * lr;
            }
        }
    }

    /// Each parameter's id, module path, shape and steps taken, and its moments.
    #[cfg(test)]
    pub(crate) fn entries(&self) -> Vec<(u64, String, Vec<usize>, usize, &[f32], &[f32])> {
        self.state
            .iter()
            .map(|(id, m)| {
                (
                    *id,
                    m.path.clone(),
                    m.shape.clone(),
                    m.time,
                    &m.first[..],
                    &m.second[..],
                )
            })
            .collect()
    }

    /// The state as a burnpack, byte for byte what burn's `ModuleOptimizer::into_bytes` writes
    /// for the same state once its tensors are put in name order.
    pub(crate) fn to_pack(&self) -> Result<Bytes, burn_pack::Error> {
        let mut tensors = Vec::with_capacity(2 * self.state.len());
        for (id, m) in &self.state {
            for (leaf, values) in [(MOMENT_1, &m.first), (MOMENT_2, &m.second)] {
                let (bytes, shape, dtype) = TensorData::new(values.clone(), m.shape.clone()).into_parts();
                tensors.push(burn_pack::Tensor::new(
                    format!("{id}.{leaf}"),
                    dtype,
                    shape,
                    Some(*id),
                    bytes,
                ));
            }
        }
        tensors.sort_by(|a, b| a.name.cmp(&b.name));
        let mut writer = Writer::new(tensors);
        for (id, m) in &self.state {
            writer = writer
                .with_scalar(&format!("{id}.{TIME}"), Scalar::from(m.time))
                .with_scalar(&format!("{id}.{RANK}"), Scalar::from(m.shape.len()))
                .with_metadata(&id.to_string(), &m.path);
        }
        writer.into_bytes()
    }

    /// Reads a state written by [`to_pack`](Self::to_pack) or by burn's `ModuleOptimizer` (Adam
    /// without AMSGrad); an error says what is missing or malformed.
    pub(crate) fn from_pack(clip_norm: Option<f32>, bytes: Bytes) -> Result<Self, String> {
        let reader = Reader::from_bytes(bytes).map_err(|e| format!("not a burnpack: {e:?}"))?;
        let scalars = reader.scalars().clone();
        let paths = reader.metadata().clone();
        // Per parameter id: each moment's shape and values, as found.
        let mut moments: BTreeMap<u64, [Option<Found>; 2]> = BTreeMap::new();
        for tensor in reader
            .into_tensors()
            .map_err(|e| format!("cannot read its tensors: {e:?}"))?
        {
            let (name, dtype, shape, param_id, bytes) = tensor
                .into_parts()
                .map_err(|e| format!("cannot read a tensor: {e:?}"))?;
            let id = param_id.ok_or_else(|| format!("tensor `{name}` has no parameter id"))?;
            let which = match name.strip_prefix(&format!("{id}.")) {
                Some(MOMENT_1) => 0,
                Some(MOMENT_2) => 1,
                _ => return Err(format!("tensor `{name}` (parameter {id}) is not an Adam moment")),
            };
            let data = TensorData::from_bytes(bytes, shape, dtype);
            let values = data
                .try_to_vec::<f32>()
                .map_err(|e| format!("tensor `{name}` is not f32: {e:?}"))?;
            moments.entry(id).or_default()[which] = Some((data.shape().to_vec(), values));
        }
        let mut state = BTreeMap::new();
        for (id, [first, second]) in moments {
            let missing = |leaf: &str| format!("parameter {id} has no `{id}.{leaf}`");
            let (shape, first) = first.ok_or_else(|| missing(MOMENT_1))?;
            let (shape_2, second) = second.ok_or_else(|| missing(MOMENT_2))?;
            if shape != shape_2 {
                return Err(format!(
                    "parameter {id}'s moments have shapes {shape:?} and {shape_2:?}"
                ));
            }
            let scalar = |leaf: &str| {
                let key = format!("{id}.{leaf}");
                let value = scalars.get(&key).ok_or_else(|| missing(leaf))?;
                usize::try_from(*value).map_err(|_| format!("`{key}` is {value:?}, not a count"))
            };
            let time = scalar(TIME)?;
            let rank = scalar(RANK)?;
            if rank != shape.len() || time == 0 {
                return Err(format!(
                    "parameter {id}: rank {rank} and time {time} do not fit moments of shape {shape:?}"
                ));
            }
            let path = paths
                .get(&id.to_string())
                .cloned()
                .ok_or_else(|| missing("(its path)"))?;
            state.insert(
                id,
                Moments {
                    time,
                    shape,
                    path,
                    first,
                    second,
                },
            );
        }
        Ok(Adam {
            clip_norm,
            state,
            corrections: Corrections::default(),
        })
    }

    /// Checks that every parameter with state is one of `module`'s, of the state's shape, so that a
    /// state read from a file cannot be applied to a net it does not fit.
    pub(crate) fn check_fits<M: Module>(&self, module: &M) -> Result<(), String> {
        struct Shapes(BTreeMap<u64, Vec<usize>>);
        impl ModuleVisitor for Shapes {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                self.0.insert(param.id.val(), param.shape().to_vec());
            }
        }
        let mut shapes = Shapes(BTreeMap::new());
        module.visit(&mut shapes);
        for (id, m) in &self.state {
            match shapes.0.get(id) {
                None => {
                    return Err(format!(
                        "state for parameter {id} (`{}`), which the net does not have",
                        m.path
                    ));
                }
                Some(shape) if *shape != m.shape => {
                    return Err(format!(
                        "parameter {id} (`{}`) has shape {shape:?}, its state {:?}",
                        m.path, m.shape
                    ));
                }
                Some(_) => {}
            }
        }
        Ok(())
    }
}

/// A moment read from a pack: its shape and values.
type Found = (Vec<usize>, Vec<f32>);

/// burn's `clip_by_norm` coefficient, `min(1, max_norm / (|g| + f32::MIN_POSITIVE))`, computed with
/// burn's operations so that the norm's sum adds in burn's order.
pub(crate) fn clip_scale<const D: usize>(grad: &Tensor<D>, max_norm: f32) -> f32 {
    let norm = grad.clone().square().sum().sqrt();
    let coefficient = (max_norm / norm.add_scalar(f32::MIN_POSITIVE)).clamp_max(1.0);
    coefficient.into_data().try_to_vec::<f32>().expect("an f32 scalar")[0]
}

fn to_f32(data: TensorData) -> Vec<f32> {
    data.try_into_vec::<f32>().expect("the nets' parameters are f32")
}

/// Visits a module's parameters as burn's optimiser mapper does, with the module path.
struct Stepper<'a> {
    adam: &'a mut Adam,
    grads: &'a mut GradientsParams,
    lr: f32,
    path: Vec<String>,
}

impl ModuleMapper for Stepper<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, tensor, mapper) = param.consume();
        let Some(grad) = self.grads.remove::<D>(id) else {
            return Param::from_mapped_value(id, tensor, mapper);
        };
        // Multiplying by 1 leaves every value as it is, so no clipping scales by 1.
        let scale = self.adam.clip_norm.map_or(1.0, |max| clip_scale(&grad, max));
        let (like, inner) = ParamLike::split(tensor);
        let shape = like.shape.clone();
        let mut values = to_f32(inner.into_data());
        let grad = to_f32(grad.into_data());
        crate::cpu::with_simd(Update {
            adam: self.adam,
            id: id.val(),
            path: &self.path,
            shape: shape.as_slice(),
            params: &mut values,
            grad: &grad,
            scale,
            lr: self.lr,
        });
        Param::from_mapped_value(id, like.tensor(values), mapper)
    }
}

/// [`Adam::update`]'s arguments, for `cpu::with_simd`.
struct Update<'a> {
    adam: &'a mut Adam,
    id: u64,
    path: &'a [String],
    shape: &'a [usize],
    params: &'a mut [f32],
    grad: &'a [f32],
    scale: f32,
    lr: f32,
}

impl Kernel for Update<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let Update {
            adam,
            id,
            path,
            shape,
            params,
            grad,
            scale,
            lr,
        } = self;
        adam.update(id, path, shape, params, grad, scale, lr);
    }
}

/// What a parameter's autodiff tensor is besides its values: shape, device, whether it requires a
/// gradient, its checkpointing strategy.
pub(crate) struct ParamLike {
    shape: burn::tensor::Shape,
    device: burn::tensor::Device,
    require_grad: bool,
    strategy: Option<burn::tensor::GradientCheckpointingStrategy>,
}

impl ParamLike {
    /// `tensor`'s settings, and its values as a tensor without autodiff.
    pub(crate) fn split<const D: usize>(tensor: Tensor<D>) -> (Self, Tensor<D>) {
        let require_grad = tensor.is_require_grad();
        let strategy = tensor.gradient_checkpointing_strategy();
        let shape = tensor.shape();
        let inner = tensor.inner();
        let like = ParamLike {
            shape,
            device: inner.device(),
            require_grad,
            strategy,
        };
        (like, inner)
    }

    /// A tensor of `values` with these settings.
    pub(crate) fn tensor<const D: usize>(self, values: Vec<f32>) -> Tensor<D> {
        let data = TensorData::new(values, self.shape);
        let mut tensor = Tensor::from_inner(Tensor::<D>::from_data(data, &self.device));
        if let Some(strategy) = self.strategy {
            tensor = tensor.with_gradient_checkpointing_strategy(strategy);
        }
        if self.require_grad {
            tensor = tensor.require_grad();
        }
        tensor
    }
}
