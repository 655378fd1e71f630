//! The training update of a dense concrete-dropout learner on plain buffers: the forward pass,
//! the loss and its gradient written out by hand, faer's matrix products and Adam in one pass, the
//! same arithmetic as burn's graph (`Net::forward_dense`, `NetLearner::loss`) up to rounding.
//!
//! A Fetch training step through burn's autodiff graph is about 40 tensor operations, each with a
//! buffer of its own and its backward pass behind the graph's bookkeeping: 5x the time of its
//! matrix products alone. Here one update copies the weights out of the net once, runs every
//! step on reused buffers and writes them back once. `fused_tests.rs` checks the loss, every
//! gradient and whole updates against burn's graph.

use std::collections::BTreeMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

use crate::adam::{Adam, ParamLike};
use crate::config::{Backend, DropoutConfig, HeadConfig, NetParams, TrunkConfig};
use crate::cpu::Kernel;
use crate::learner::to_vec;
use crate::net::{Net, Site};
use crate::noise::ConcreteRate;

/// The loss settings, as `NetLearner::loss` reads them, of the learners that train with this
/// update: an MLP with concrete dropout and a Gaussian head (the Fetch learners) on the flex
/// backend. `None` for every other learner, which trains through burn's graph.
pub(crate) fn loss_settings(params: &NetParams) -> Option<Loss> {
    let config = params.config();
    let (
        DropoutConfig::Concrete {
            length_scale,
            temperature,
            ..
        },
        HeadConfig::Gaussian { max_action, .. },
        TrunkConfig::Mlp { .. },
    ) = (&config.dropout, &config.head, &config.trunk)
    else {
        return None;
    };
    // A checked config names only a backend this build has.
    (config.backend == Backend::Flex).then(|| Loss {
        max_action: max_action.clone(),
        log_var: params.heteroscedastic().then(|| params.log_var_min()),
        l2: config.training.l2,
        length_scale: *length_scale,
        temperature: *temperature,
    })
}

/// One dense layer's parameters and the buffers of a step through it.
struct Layer {
    /// Input and output widths.
    k: usize,
    n: usize,
    /// `[k, n]` row-major, `[n]`, the rate's logit; their parameter ids.
    w: Vec<f32>,
    b: Vec<f32>,
    a: f32,
    ids: [u64; 3],
    /// The step's input `[rows, k]`, its masks and their slopes in `a`, the masked input, the
    /// output `[rows, n]` (before the activation).
    input: Vec<f32>,
    mask: Vec<f32>,
    slope: Vec<f32>,
    masked: Vec<f32>,
    out: Vec<f32>,
    /// Gradients: of the output, the weights, the bias, the logit; of the masked input.
    d_out: Vec<f32>,
    d_w: Vec<f32>,
    d_b: Vec<f32>,
    d_a: f32,
    d_masked: Vec<f32>,
}

/// The loss's settings, as `NetLearner::loss` reads them.
pub(crate) struct Loss {
    /// `[dims]` action bounds of `max * tanh(out)`.
    pub max_action: Vec<f32>,
    /// Heteroscedastic: the log-variance's least value, if bounded (`Some(None)`: unbounded).
    pub log_var: Option<Option<f32>>,
    pub l2: f32,
    pub length_scale: f32,
    pub temperature: f32,
}

/// A dense concrete-dropout net's parameters as plain buffers, for the steps of one update.
pub(crate) struct Fused {
    /// In site order: the trunk, the head, the log-variance head.
    layers: Vec<Layer>,
    trunk: usize,
    loss: Loss,
    /// The module path and shape of each parameter id, as Adam names its state.
    paths: BTreeMap<u64, (Vec<String>, Vec<usize>)>,
}

/// `dst = lhs rhs` (`Accum::Replace`) or `dst += lhs rhs` (`Accum::Add`), row-major `dst`, one thread.
fn product(dst: &mut [f32], accum: Accum, lhs: MatRef<'_, f32>, rhs: MatRef<'_, f32>) {
    let dst = MatMut::from_row_major_slice_mut(dst, lhs.nrows(), rhs.ncols());
    matmul(dst, accum, lhs, rhs, 1.0, Par::Seq);
    crate::cpu::clear_upper_avx();
}

fn view(values: &[f32], rows: usize, cols: usize) -> MatRef<'_, f32> {
    MatRef::from_row_major_slice(values, rows, cols)
}

impl Fused {
    /// The parameters of `net`'s dense layers (which must all have a rate).
    pub(crate) fn from_net(net: &Net, loss: Loss) -> Self {
        let layers = net
            .dense()
            .map(|d| {
                let [k, n] = d.weight.val().dims();
                let p_logit = d
                    .p_logit
                    .as_ref()
                    .expect("concrete dropout gives every dense layer a rate");
                Layer {
                    k,
                    n,
                    w: to_vec(d.weight.val()),
                    b: to_vec(d.bias.val()),
                    a: to_vec(p_logit.val())[0],
                    ids: [d.weight.id.val(), d.bias.id.val(), p_logit.id.val()],
                    input: Vec::new(),
                    mask: Vec::new(),
                    slope: Vec::new(),
                    masked: Vec::new(),
                    out: Vec::new(),
                    d_out: Vec::new(),
                    d_w: vec![0.0; k * n],
                    d_b: vec![0.0; n],
                    d_a: 0.0,
                    d_masked: Vec::new(),
                }
            })
            .collect();
        let mut paths = Paths::default();
        net.visit(&mut paths);
        Fused {
            layers,
            trunk: net.trunk.len(),
            loss,
            paths: paths.found,
        }
    }

    /// The loss of one minibatch `x` `[rows, obs]`, `y` `[rows, dims]` with the logistic draws
    /// of `sites` (one per dense layer), and the gradient of every parameter in the layers'
    /// buffers. `n_total` is the labelled set's size (the regulariser's N).
    pub(crate) fn loss_and_gradient(
        &mut self,
        x: &[f32],
        y: &[f32],
        rows: usize,
        sites: &[Option<Site>],
        n_total: usize,
    ) -> f32 {
        let batch = Batch {
            x,
            y,
            rows,
            sites,
            n_total,
        };
        crate::cpu::with_avx2(LossAndGradient { fused: self, batch })
    }

    #[inline(always)]
    fn loss_and_gradient_inline(&mut self, batch: Batch<'_>) -> f32 {
        let Batch {
            x,
            y,
            rows,
            sites,
            n_total,
        } = batch;
        let t = self.loss.temperature;
        let trunk = self.trunk;
        // Forward.
        for i in 0..self.layers.len() {
            let (before, rest) = self.layers.split_at_mut(i);
            let layer = &mut rest[0];
            // The raw input for the first layer, else the activated output of the layer before
            // (of the last hidden one, for the heads; a checked MLP has at least one).
            layer.input.clear();
            if i == 0 {
                layer.input.extend_from_slice(x);
            } else {
                let source = &before[i.min(trunk) - 1].out;
                layer.input.extend(source.iter().map(|&v| v.max(0.0)));
            }
            let Some(Site::Concrete { z, eps, .. }) = &sites[i] else {
                unreachable!("a training pass of concrete dropout has logistic draws at every layer")
            };
            let rate = ConcreteRate::from_logit(layer.a, t, *eps);
            layer.mask.resize(z.len(), 0.0);
            layer.slope.resize(z.len(), 0.0);
            rate.masks_and_slopes(z, &mut layer.mask, &mut layer.slope);
            layer.masked.clear();
            let masked = layer.input.iter().zip(&layer.mask).map(|(v, m)| v * m);
            layer.masked.extend(masked);
            layer.out.resize(rows * layer.n, 0.0);
            let (masked, w) = (view(&layer.masked, rows, layer.k), view(&layer.w, layer.k, layer.n));
            product(&mut layer.out, Accum::Replace, masked, w);
            for row in layer.out.chunks_mut(layer.n) {
                for (o, b) in row.iter_mut().zip(&layer.b) {
                    *o += b;
                }
            }
        }
        // The trunk's outputs are kept before the activation; the heads read them activated.
        let value = self.head_loss(y, rows) + self.regularise(n_total);
        self.backward(rows);
        value
    }

    /// The data term and the gradient of the heads' outputs.
    #[inline(always)]
    fn head_loss(&mut self, y: &[f32], rows: usize) -> f32 {
        let dims = self.loss.max_action.len();
        let r = rows as f32;
        let (head, rest) = self.layers.split_at_mut(self.trunk + 1);
        let head = &mut head[self.trunk];
        head.d_out.resize(rows * dims, 0.0);
        let mut total = 0.0f32;
        match (self.loss.log_var, rest.first_mut()) {
            (Some(bound), Some(lv_layer)) => {
                lv_layer.d_out.resize(rows * dims, 0.0);
                for j in 0..rows * dims {
                    let max = self.loss.max_action[j % dims];
                    let th = head.out[j].tanh();
                    let err = y[j] - max * th;
                    let raw = lv_layer.out[j];
                    let (lv, d_raw) = match bound {
                        Some(m) => {
                            let u = raw - m;
                            let s = (u * u + 1.0).sqrt();
                            (s + (m - 1.0), u / s)
                        }
                        None => (raw, 1.0),
                    };
                    let e = (-lv).exp();
                    let err2 = err * err;
                    total += err2 * e + lv;
                    head.d_out[j] = (-2.0 * err * e / r) * max * (1.0 - th * th);
                    lv_layer.d_out[j] = ((1.0 - err2 * e) / r) * d_raw;
                }
                total / r
            }
            _ => {
                let count = r * dims as f32;
                for j in 0..rows * dims {
                    let max = self.loss.max_action[j % dims];
                    let th = head.out[j].tanh();
                    let err = y[j] - max * th;
                    total += err * err;
                    head.d_out[j] = (-2.0 * err / count) * max * (1.0 - th * th);
                }
                total / count
            }
        }
    }

    /// The concrete regulariser (once per action dimension with the heteroscedastic loss, as the
    /// original) and L2; their gradients start the parameters' gradients.
    #[inline(always)]
    fn regularise(&mut self, n_total: usize) -> f32 {
        let n = n_total as f32;
        let copies = if self.loss.log_var.is_some() {
            self.loss.max_action.len() as f32
        } else {
            1.0
        };
        let w_reg = self.loss.length_scale * self.loss.length_scale / n;
        let d_reg = 2.0 / n;
        let l2 = self.loss.l2;
        let mut total = 0.0f32;
        for layer in &mut self.layers {
            let a = layer.a;
            let p = 1.0 / (1.0 + (-a).exp());
            let q = 1.0 / (1.0 + a.exp());
            let squares = sum_of_squares(&layer.w);
            let k = layer.k as f32;
            total += copies * (w_reg * squares / q + d_reg * k * (p * p.ln() + q * q.ln()));
            if l2 > 0.0 {
                total += l2 / 2.0 * squares;
            }
            // d/da (1 / q) = p / q; d/da (p ln p + q ln q) = p q (ln p - ln q) = p q a.
            layer.d_a = copies * (w_reg * squares * p / q + d_reg * k * p * q * a);
            let c = copies * 2.0 * w_reg / q + l2;
            for (g, w) in layer.d_w.iter_mut().zip(&layer.w) {
                *g = c * w;
            }
        }
        total
    }

    /// The gradients from the heads' output gradients back to the first layer, added to those of
    /// the regularisers.
    #[inline(always)]
    fn backward(&mut self, rows: usize) {
        for i in (0..self.layers.len()).rev() {
            if i < self.trunk {
                // A hidden layer's activation feeds the next layer, or both heads after the last
                // one: its gradient is the sum of theirs through their masks, then the ReLU's.
                let (left, right) = self.layers.split_at_mut(i + 1);
                let layer = &mut left[i];
                let consumers: &[Layer] = if i + 1 == self.trunk { right } else { &right[..1] };
                layer.d_out.clear();
                layer.d_out.resize(rows * layer.n, 0.0);
                for next in consumers {
                    for ((g, dm), m) in layer.d_out.iter_mut().zip(&next.d_masked).zip(&next.mask) {
                        *g += dm * m;
                    }
                }
                for (g, o) in layer.d_out.iter_mut().zip(&layer.out) {
                    if *o <= 0.0 {
                        *g = 0.0;
                    }
                }
            }
            let layer = &mut self.layers[i];
            let (k, n) = (layer.k, layer.n);
            product(
                &mut layer.d_w,
                Accum::Add,
                view(&layer.masked, rows, k).transpose(),
                view(&layer.d_out, rows, n),
            );
            for row in layer.d_out.chunks(n) {
                for (g, d) in layer.d_b.iter_mut().zip(row) {
                    *g += d;
                }
            }
            layer.d_masked.resize(rows * k, 0.0);
            product(
                &mut layer.d_masked,
                Accum::Replace,
                view(&layer.d_out, rows, n),
                view(&layer.w, k, n).transpose(),
            );
            let d_a = sum_of_products(&layer.d_masked, &layer.input, &layer.slope);
            layer.d_a += d_a;
        }
    }

    /// One Adam step with learning rate `lr` from the gradients of the last
    /// [`loss_and_gradient`](Self::loss_and_gradient), each parameter's clipped to `clip_norm`
    /// (L2) first if set; the bias gradients are then cleared for the next step.
    pub(crate) fn step(&mut self, adam: &mut Adam, lr: f32, clip_norm: Option<f32>) {
        crate::cpu::with_avx2(Step {
            fused: self,
            adam,
            lr,
            clip_norm,
        })
    }

    #[inline(always)]
    fn step_inline(&mut self, adam: &mut Adam, lr: f32, clip_norm: Option<f32>) {
        let scale = |g: &[f32]| {
            clip_norm.map_or(1.0, |max| {
                let norm = sum_of_squares(g).sqrt();
                (max / (norm + f32::MIN_POSITIVE)).min(1.0)
            })
        };
        for layer in &mut self.layers {
            let [w_id, b_id, a_id] = layer.ids;
            let d_a = [layer.d_a];
            let mut a = [layer.a];
            for (id, values, grad) in [
                (w_id, &mut layer.w[..], &layer.d_w[..]),
                (b_id, &mut layer.b[..], &layer.d_b[..]),
                (a_id, &mut a[..], &d_a[..]),
            ] {
                let (path, shape) = &self.paths[&id];
                adam.update(id, path, shape, values, grad, scale(grad), lr);
            }
            layer.a = a[0];
            layer.d_b.iter_mut().for_each(|g| *g = 0.0);
        }
    }

    /// Every parameter's gradient from the last [`loss_and_gradient`](Self::loss_and_gradient),
    /// by parameter id (before [`step`](Self::step) clears the biases').
    #[cfg(test)]
    pub(crate) fn gradients(&self) -> BTreeMap<u64, Vec<f32>> {
        self.by_id(|l| [l.d_w.clone(), l.d_b.clone(), vec![l.d_a]])
    }

    /// `part` of each layer (its weight's, bias's and rate logit's), by parameter id.
    fn by_id(&self, part: impl Fn(&Layer) -> [Vec<f32>; 3]) -> BTreeMap<u64, Vec<f32>> {
        self.layers
            .iter()
            .flat_map(|l| l.ids.into_iter().zip(part(l)))
            .collect()
    }

    /// `net` with this update's parameters.
    pub(crate) fn write_to(&self, net: Net) -> Net {
        let values = self.by_id(|l| [l.w.clone(), l.b.clone(), vec![l.a]]);
        net.map(&mut Replace { values })
    }
}

/// A minibatch, its draws and the labelled set's size, as [`Fused::loss_and_gradient`] takes them.
struct Batch<'a> {
    x: &'a [f32],
    y: &'a [f32],
    rows: usize,
    sites: &'a [Option<Site>],
    n_total: usize,
}

/// [`Fused::loss_and_gradient`] for `cpu::with_avx2`.
struct LossAndGradient<'a> {
    fused: &'a mut Fused,
    batch: Batch<'a>,
}

impl Kernel for LossAndGradient<'_> {
    type Output = f32;
    #[inline(always)]
    fn run(self) -> f32 {
        self.fused.loss_and_gradient_inline(self.batch)
    }
}

/// [`Fused::step`]'s arguments, for `cpu::with_avx2`.
struct Step<'a> {
    fused: &'a mut Fused,
    adam: &'a mut Adam,
    lr: f32,
    clip_norm: Option<f32>,
}

impl Kernel for Step<'_> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        self.fused.step_inline(self.adam, self.lr, self.clip_norm)
    }
}

/// The sum of `v[i]^2`, element `i` into the `i % 8`-th of eight partial sums, which are added
/// pairwise at the end: eight chains of additions where one chain would wait on each add in turn,
/// and rounding that grows more slowly. Whole chunks of eight run in SIMD registers (an iterator
/// with `i % 8` kept the lanes in memory: a fifth of a millisecond for the Fetch net's 65,536
/// weights).
#[inline(always)]
pub(crate) fn sum_of_squares(v: &[f32]) -> f32 {
    let chunks = v.chunks_exact(8);
    let rest = chunks.remainder();
    let mut lanes = [0.0f32; 8];
    for chunk in chunks {
        for (lane, x) in lanes.iter_mut().zip(chunk) {
            *lane += x * x;
        }
    }
    for (lane, x) in lanes.iter_mut().zip(rest) {
        *lane += x * x;
    }
    pairwise(lanes)
}

/// The sum of `(a[i] b[i]) c[i]` in the lanes of [`sum_of_squares`].
#[inline(always)]
pub(crate) fn sum_of_products(a: &[f32], b: &[f32], c: &[f32]) -> f32 {
    assert!(a.len() == b.len() && b.len() == c.len(), "three slices of one length");
    let (a8, b8, c8) = (a.chunks_exact(8), b.chunks_exact(8), c.chunks_exact(8));
    let rest = a8.remainder().iter().zip(b8.remainder()).zip(c8.remainder());
    let mut lanes = [0.0f32; 8];
    for ((a, b), c) in a8.zip(b8).zip(c8) {
        for (((lane, x), y), z) in lanes.iter_mut().zip(a).zip(b).zip(c) {
            *lane += x * y * z;
        }
    }
    for (lane, ((x, y), z)) in lanes.iter_mut().zip(rest) {
        *lane += x * y * z;
    }
    pairwise(lanes)
}

#[inline(always)]
fn pairwise([a, b, c, d, e, f, g, h]: [f32; 8]) -> f32 {
    ((a + b) + (c + d)) + ((e + f) + (g + h))
}

/// Each float parameter's module path and shape, as burn's optimiser mapper walks them.
#[derive(Default)]
struct Paths {
    path: Vec<String>,
    found: BTreeMap<u64, (Vec<String>, Vec<usize>)>,
}

impl ModuleVisitor for Paths {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.found
            .insert(param.id.val(), (self.path.clone(), param.shape().to_vec()));
    }
}

/// Replaces the values of the parameters it has, keeping each one's id and autodiff settings.
struct Replace {
    values: BTreeMap<u64, Vec<f32>>,
}

impl ModuleMapper for Replace {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (id, tensor, mapper) = param.consume();
        let Some(values) = self.values.remove(&id.val()) else {
            return Param::from_mapped_value(id, tensor, mapper);
        };
        let (like, _) = ParamLike::split(tensor);
        Param::from_mapped_value(id, like.tensor(values), mapper)
    }
}
