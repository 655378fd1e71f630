//! The training update of a dense learner (an MLP on flex) on plain buffers: the forward pass,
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
use crate::cpu::Kernel;
pub(crate) use crate::fused_loss::{Head, Loss, loss_settings};
use crate::net::{Net, Site};
use crate::noise::ConcreteRate;

/// One dense layer's parameters and the buffers of a step through it.
pub(crate) struct Layer {
    /// Input and output widths.
    pub k: usize,
    pub n: usize,
    /// `[k, n]` row-major, `[n]`, the concrete-dropout rate's logit if the layer has one; the
    /// parameter ids of the weights, the bias and the logit.
    pub w: Vec<f32>,
    b: Vec<f32>,
    pub a: Option<f32>,
    ids: [u64; 2],
    a_id: Option<u64>,
    /// The step's input `[rows, k]`, its masks (empty: no dropout) and their slopes in `a`, the
    /// masked input, the output `[rows, n]` (before the activation).
    input: Vec<f32>,
    mask: Vec<f32>,
    slope: Vec<f32>,
    masked: Vec<f32>,
    pub out: Vec<f32>,
    /// Gradients: of the output, the weights, the bias, the logit; of the masked input.
    pub d_out: Vec<f32>,
    pub d_w: Vec<f32>,
    d_b: Vec<f32>,
    pub d_a: f32,
    d_masked: Vec<f32>,
}

/// A dense net's parameters as plain buffers, for the steps of one update.
pub(crate) struct Fused {
    /// In site order: the trunk, the head, the log-variance head.
    pub(crate) layers: Vec<Layer>,
    pub(crate) trunk: usize,
    pub(crate) loss: Loss,
    /// The module path and shape of each parameter id, as Adam names its state.
    paths: BTreeMap<u64, (Vec<String>, Vec<usize>)>,
}

/// `dst = lhs rhs` (`Accum::Replace`) or `dst += lhs rhs` (`Accum::Add`), row-major `dst`, one thread.
pub(crate) fn product(dst: &mut [f32], accum: Accum, lhs: MatRef<'_, f32>, rhs: MatRef<'_, f32>) {
    let dst = MatMut::from_row_major_slice_mut(dst, lhs.nrows(), rhs.ncols());
    matmul(dst, accum, lhs, rhs, 1.0, Par::Seq);
    crate::cpu::clear_upper_avx();
}

pub(crate) fn view(values: &[f32], rows: usize, cols: usize) -> MatRef<'_, f32> {
    MatRef::from_row_major_slice(values, rows, cols)
}

impl Fused {
    /// The parameters of `net`'s dense layers.
    pub(crate) fn from_net(net: &Net, loss: Loss) -> Self {
        let layers = net
            .dense()
            .map(|d| {
                let ([k, n], w, b) = d.plain_weights();
                Layer {
                    k,
                    n,
                    w,
                    b,
                    a: d.rate_logit(),
                    ids: [d.weight.id.val(), d.bias.id.val()],
                    a_id: d.p_logit.as_ref().map(|p| p.id.val()),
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

    /// The loss of one minibatch `x` `[rows, obs]`, `y` `[rows, dims]` with the dropout `sites`
    /// (concrete dropout's logistic draws at every dense layer, MC dropout's masks after the first
    /// layer, or none), and the gradient of every parameter in the layers'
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
        crate::cpu::with_simd(LossAndGradient { fused: self, batch })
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
        let t = self.loss.temperature();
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
            match sites.get(i).and_then(Option::as_ref) {
                Some(Site::Concrete { z, eps, .. }) => {
                    let a = layer.a.expect("a concrete site is on a layer with a rate");
                    let rate = ConcreteRate::from_logit(a, t, *eps);
                    layer.mask.resize(z.len(), 0.0);
                    layer.slope.resize(z.len(), 0.0);
                    rate.masks_and_slopes(z, &mut layer.mask, &mut layer.slope);
                }
                Some(Site::Mask { values, .. }) => {
                    layer.mask.clear();
                    layer.mask.extend_from_slice(values);
                }
                None => layer.mask.clear(),
            }
            layer.masked.clear();
            if layer.mask.is_empty() {
                layer.masked.extend_from_slice(&layer.input);
            } else {
                let masked = layer.input.iter().zip(&layer.mask).map(|(v, m)| v * m);
                layer.masked.extend(masked);
            }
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
                    if next.mask.is_empty() {
                        for (g, dm) in layer.d_out.iter_mut().zip(&next.d_masked) {
                            *g += dm;
                        }
                    } else {
                        for ((g, dm), m) in layer.d_out.iter_mut().zip(&next.d_masked).zip(&next.mask) {
                            *g += dm * m;
                        }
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
            if layer.a.is_some() {
                let d_a = sum_of_products(&layer.d_masked, &layer.input, &layer.slope);
                layer.d_a += d_a;
            }
        }
    }

    /// One Adam step with learning rate `lr` from the gradients of the last
    /// [`loss_and_gradient`](Self::loss_and_gradient), each parameter's clipped to `clip_norm`
    /// (L2) first if set; the bias gradients are then cleared for the next step.
    pub(crate) fn step(&mut self, adam: &mut Adam, lr: f32, clip_norm: Option<f32>) {
        crate::cpu::with_simd(Step {
            fused: self,
            adam,
            lr,
            clip_norm,
        })
    }

    #[inline(always)]
    fn step_inline(&mut self, adam: &mut Adam, lr: f32, clip_norm: Option<f32>) {
        // Each parameter's clipping scale from its gradient's sum of squares: the kernels' and
        // biases' all computed first (two kernels side by side, `sums_of_squares`), the rate
        // logits' single values as they come.
        let scale = |squares: f32| clip_norm.map_or(1.0, |max| (max / (squares.sqrt() + f32::MIN_POSITIVE)).min(1.0));
        let scales: Vec<[f32; 2]> = match clip_norm {
            None => vec![[1.0; 2]; self.layers.len()],
            Some(_) => {
                let grads: Vec<&[f32]> = self.layers.iter().flat_map(|l| [&l.d_w[..], &l.d_b[..]]).collect();
                sums_of_squares(&grads)
                    .chunks_exact(2)
                    .map(|s| [scale(s[0]), scale(s[1])])
                    .collect()
            }
        };
        for (layer, [w_scale, b_scale]) in self.layers.iter_mut().zip(scales) {
            let [w_id, b_id] = layer.ids;
            let d_a = [layer.d_a];
            // A layer has a rate logit and its id together, or neither.
            let mut a = [layer.a.unwrap_or(0.0)];
            let rate = layer
                .a_id
                .map(|id| (id, &mut a[..], &d_a[..], scale(sum_of_squares(&d_a))));
            let params = [
                (w_id, &mut layer.w[..], &layer.d_w[..], w_scale),
                (b_id, &mut layer.b[..], &layer.d_b[..], b_scale),
            ];
            for (id, values, grad, scale) in params.into_iter().chain(rate) {
                let (path, shape) = &self.paths[&id];
                adam.update(id, path, shape, values, grad, scale, lr);
            }
            layer.a = layer.a.map(|_| a[0]);
            layer.d_b.iter_mut().for_each(|g| *g = 0.0);
        }
    }

    /// Every parameter's gradient from the last [`loss_and_gradient`](Self::loss_and_gradient),
    /// by parameter id (before [`step`](Self::step) clears the biases').
    #[cfg(test)]
    pub(crate) fn gradients(&self) -> BTreeMap<u64, Vec<f32>> {
        self.by_id(|l| [l.d_w.clone(), l.d_b.clone(), vec![l.d_a]])
    }

    /// `part` of each layer (its weight's, bias's and rate logit's, the last only where the
    /// layer has a rate), by parameter id.
    fn by_id(&self, part: impl Fn(&Layer) -> [Vec<f32>; 3]) -> BTreeMap<u64, Vec<f32>> {
        self.layers
            .iter()
            .flat_map(|l| l.ids.into_iter().chain(l.a_id).zip(part(l)))
            .collect()
    }

    /// `net` with this update's parameters.
    pub(crate) fn write_to(&self, net: Net) -> Net {
        let values = self.by_id(|l| [l.w.clone(), l.b.clone(), l.a.into_iter().collect()]);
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

/// [`Fused::loss_and_gradient`] for `cpu::with_simd`.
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

/// [`Fused::step`]'s arguments, for `cpu::with_simd`.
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
        add_squares(&mut lanes, chunk);
    }
    add_squares(&mut lanes, rest);
    pairwise(lanes)
}

/// Adds `values[i]^2` into `lanes[i]`, for up to eight values.
#[inline(always)]
fn add_squares(lanes: &mut [f32; 8], values: &[f32]) {
    for (lane, x) in lanes.iter_mut().zip(values) {
        *lane += x * x;
    }
}

/// [`sum_of_squares`] of each slice. Two slices of one length are summed side by side in one loop:
/// each sum is one chain of dependent additions per lane, so the two chains take about the time
/// of one (the Fetch net's two 256 x 256 kernels, 65,536 values each); each keeps its own order,
/// so every sum has the bits of `sum_of_squares`.
#[inline(always)]
pub(crate) fn sums_of_squares(slices: &[&[f32]]) -> Vec<f32> {
    let mut sums: Vec<Option<f32>> = vec![None; slices.len()];
    for i in 0..slices.len() {
        if sums[i].is_some() {
            continue;
        }
        let partner = (i + 1..slices.len()).find(|&j| sums[j].is_none() && slices[j].len() == slices[i].len());
        match partner {
            Some(j) => {
                let (a, b) = sum_of_squares_pair(slices[i], slices[j]);
                (sums[i], sums[j]) = (Some(a), Some(b));
            }
            None => sums[i] = Some(sum_of_squares(slices[i])),
        }
    }
    sums.into_iter().map(|s| s.expect("every slice summed")).collect()
}

/// [`sum_of_squares`] of two slices of one length, in one loop.
#[inline(always)]
fn sum_of_squares_pair(a: &[f32], b: &[f32]) -> (f32, f32) {
    assert_eq!(a.len(), b.len(), "two slices of one length");
    let (a8, b8) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (a8.remainder(), b8.remainder());
    let (mut la, mut lb) = ([0.0f32; 8], [0.0f32; 8]);
    for (ca, cb) in a8.zip(b8) {
        add_squares(&mut la, ca);
        add_squares(&mut lb, cb);
    }
    add_squares(&mut la, ra);
    add_squares(&mut lb, rb);
    (pairwise(la), pairwise(lb))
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
