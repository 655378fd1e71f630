//! Criterion benches: one training step and one committee prediction (32 states x 32 passes) of the
//! LunarLander and Fetch nets, and a greedy action, on both CPU backends, each beside its
//! arithmetic floor (the same matrix products on faer), with a table of the ratios at the end
//! (which also times the evaluation action on one state: the deterministic net, or one pass with
//! concrete dropout).

use std::hint::black_box;
use std::time::Instant;

use criterion::{BenchmarkId, Criterion};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use il_core::{Action, Check, Driver, LabelledSet, Learner, Observation, Policy, SeededRng};
use il_nets::{Backend, NetConfig, NetLearner};
use rand::{RngExt, SeedableRng};

/// The allocator `cargo xtask` runs the nets with, so these figures are the reproduction's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// A learner of the thesis's experiments, as `data/experiments` defines it: the defaults of figure
/// `figure`, with method `method`'s overrides when given.
fn experiment_learner(figure: &str, method: Option<&str>) -> NetConfig {
    serde_json::from_value(il_experiments::learner(figure, method).unwrap()).unwrap()
}

/// The two nets of the issue: (name, config, obs dim).
fn nets() -> Vec<(&'static str, NetConfig, usize)> {
    vec![
        ("lunar_8-16-16-16-4", experiment_learner("lunar-lander", None), 8),
        (
            "fetch_28-256x3-4_concrete",
            experiment_learner("fetch-pick-and-place", Some("uncertainty")),
            28,
        ),
    ]
}

/// `n` random labelled states.
fn states(n: usize, dim: usize, discrete: bool, rng: &mut SeededRng) -> (LabelledSet, Vec<Observation>) {
    let mut data = LabelledSet::new();
    let mut obs = Vec::new();
    for i in 0..n {
        let o = Observation::vector((0..dim).map(|_| rng.random_range(-1.0..1.0)).collect());
        let a = if discrete {
            Action::Discrete(i % 4)
        } else {
            Action::Continuous((0..4).map(|_| rng.random_range(-1.0..1.0)).collect())
        };
        data.push(o.clone(), a, Driver::Learner, 0);
        obs.push(o);
    }
    (data, obs)
}

/// The arithmetic floor of a net figure: only the dense layers' matrix products, for the same
/// shapes and rows, on faer with one thread. Forward: `X W` for every layer (the log-variance
/// head too). Backward (a training step): `X^T dY` for every layer and `dY W^T` for every layer
/// but the first. Nothing else of a step (activations, dropout, the loss, Adam) is counted.
struct Floor {
    backward: bool,
    /// `[in, out]` per layer.
    weights: Vec<Mat<f32>>,
    /// The input of each layer, `[rows, in]`.
    inputs: Vec<Mat<f32>>,
    /// The output of each layer, `[rows, out]`; stands in for `dY` in the backward products.
    outputs: Vec<Mat<f32>>,
    weight_grads: Vec<Mat<f32>>,
    input_grads: Vec<Mat<f32>>,
}

impl Floor {
    /// The floor of `config`'s dense net over `rows` rows.
    fn new(config: &NetConfig, rows: usize, backward: bool) -> Self {
        let params = config.check().unwrap();
        let mut shapes = Vec::new();
        let mut width = params.obs_len();
        for &h in params.hidden() {
            shapes.push((width, h));
            width = h;
        }
        shapes.push((width, params.out_dim()));
        if params.heteroscedastic() {
            shapes.push((width, params.out_dim()));
        }
        let fill = |r: usize, c: usize| Mat::<f32>::from_fn(r, c, |i, j| ((i * 7 + j * 3) % 11) as f32 * 0.01);
        Floor {
            backward,
            weights: shapes.iter().map(|&(i, o)| fill(i, o)).collect(),
            inputs: shapes.iter().map(|&(i, _)| fill(rows, i)).collect(),
            outputs: shapes.iter().map(|&(_, o)| fill(rows, o)).collect(),
            weight_grads: shapes.iter().map(|&(i, o)| fill(i, o)).collect(),
            input_grads: shapes.iter().map(|&(i, _)| fill(rows, i)).collect(),
        }
    }

    fn run(&mut self) {
        for ((out, x), w) in self.outputs.iter_mut().zip(&self.inputs).zip(&self.weights) {
            matmul(out.as_mut(), Accum::Replace, x.as_ref(), w.as_ref(), 1.0, Par::Seq);
        }
        if !self.backward {
            return;
        }
        for (i, dy) in self.outputs.iter().enumerate() {
            let x = self.inputs[i].as_ref();
            matmul(
                self.weight_grads[i].as_mut(),
                Accum::Replace,
                x.transpose(),
                dy.as_ref(),
                1.0,
                Par::Seq,
            );
            if i > 0 {
                let w = self.weights[i].as_ref();
                matmul(
                    self.input_grads[i].as_mut(),
                    Accum::Replace,
                    dy.as_ref(),
                    w.transpose(),
                    1.0,
                    Par::Seq,
                );
            }
        }
    }
}

/// Rows of one greedy action's forward: its dropout passes (the thesis's learners act on the
/// mean of 32), or the one state of the deterministic net.
fn act_rows(config: &NetConfig) -> usize {
    match config.dropout {
        il_nets::DropoutConfig::None => 1,
        _ => config.act_passes.max(1),
    }
}

fn benches(c: &mut Criterion) {
    let backends = [("flex", Backend::Flex), ("ndarray", Backend::NdArray)];
    let mut train = c.benchmark_group("train_step_batch32");
    for (name, config, dim) in nets() {
        for (bname, backend) in backends {
            let mut config = config.clone();
            config.backend = backend;
            // One minibatch of 32 and a cap of one step: each update is exactly one gradient step.
            config.training.max_steps = Some(1);
            let discrete = matches!(config.head, il_nets::HeadConfig::Categorical { .. });
            let mut rng = SeededRng::seed_from_u64(1);
            let (data, _) = states(32, dim, discrete, &mut rng);
            let mut learner = NetLearner::new(config, 1).unwrap();
            train.bench_function(BenchmarkId::new(name, bname), |b| {
                b.iter(|| learner.update(&data, &mut rng).unwrap())
            });
        }
        let mut floor = Floor::new(&config, 32, true);
        train.bench_function(BenchmarkId::new(name, "floor"), |b| b.iter(|| floor.run()));
    }
    train.finish();

    let mut committee = c.benchmark_group("committee_32states_T32");
    for (name, config, dim) in nets() {
        for (bname, backend) in backends {
            let mut config = config.clone();
            config.backend = backend;
            let discrete = matches!(config.head, il_nets::HeadConfig::Categorical { .. });
            let mut rng = SeededRng::seed_from_u64(2);
            let (_, obs) = states(32, dim, discrete, &mut rng);
            let refs: Vec<&Observation> = obs.iter().collect();
            let mut learner = NetLearner::new(config, 1).unwrap();
            committee.bench_function(BenchmarkId::new(name, bname), |b| {
                b.iter(|| learner.committee(&refs, &mut rng).unwrap())
            });
        }
        let mut floor = Floor::new(&config, 32 * 32, false);
        committee.bench_function(BenchmarkId::new(name, "floor"), |b| b.iter(|| floor.run()));
    }
    committee.finish();

    let mut act = c.benchmark_group("act_batch1");
    for (name, config, dim) in nets() {
        for (bname, backend) in backends {
            let mut config = config.clone();
            config.backend = backend;
            let mut learner = NetLearner::new(config, 1).unwrap();
            let obs = Observation::vector(vec![0.1; dim]);
            act.bench_function(BenchmarkId::new(name, bname), |b| b.iter(|| learner.act(&obs).unwrap()));
        }
        let mut floor = Floor::new(&config, act_rows(&config), false);
        act.bench_function(BenchmarkId::new(name, "floor"), |b| b.iter(|| floor.run()));
    }
    act.finish();
}

/// The fixed cost of one burn operation on a tensor of the LunarLander net's size, on flex: what a
/// step of a small net is made of (its arithmetic is a few thousand multiply-adds).
fn burn_op_cost(c: &mut Criterion) {
    use burn::tensor::{Device, Tensor, TensorData};
    let plain = Device::flex();
    let autodiff = plain.clone().autodiff();
    let values: Vec<f32> = (0..32 * 16).map(|i| (i % 13) as f32 * 0.1).collect();
    let tensor = |device: &Device| Tensor::<2>::from_data(TensorData::new(values.clone(), [32, 16]), device);
    let (a, b) = (tensor(&plain), tensor(&plain));
    let w = Tensor::<2>::from_data(TensorData::new(values[..256].to_vec(), [16, 16]), &plain);
    let mut group = c.benchmark_group("burn_op_32x16");
    group.bench_function("add", |bench| bench.iter(|| black_box(a.clone() + b.clone())));
    group.bench_function("matmul_16x16", |bench| {
        bench.iter(|| black_box(a.clone().matmul(w.clone())))
    });
    let (x, y) = (tensor(&autodiff).require_grad(), tensor(&autodiff));
    group.bench_function("add_then_backward_autodiff", |bench| {
        bench.iter(|| black_box((x.clone() + y.clone()).sum().backward()))
    });
    group.finish();
}

/// Median seconds per call of `a` and of `b`, timed in alternating rounds so that both see the
/// same machine load.
fn back_to_back(mut a: impl FnMut(), mut b: impl FnMut()) -> (f64, f64) {
    let once = Instant::now();
    a();
    b();
    let reps = ((0.02 / once.elapsed().as_secs_f64()) as usize).clamp(1, 1000);
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    for _ in 0..15 {
        for (f, times) in [(&mut a as &mut dyn FnMut(), &mut ta), (&mut b, &mut tb)] {
            let start = Instant::now();
            for _ in 0..reps {
                f();
            }
            times.push(start.elapsed().as_secs_f64() / reps as f64);
        }
    }
    let median = |t: &mut Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    (median(&mut ta), median(&mut tb))
}

fn micros(s: f64) -> String {
    if s >= 1e-3 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{:.1} µs", s * 1e6)
    }
}

/// Prints each net figure of the default backend as a ratio to its floor, both measured here.
fn ratios() {
    println!("\nEach figure against its floor (flex; medians of 15 alternating rounds):\n");
    println!("| bench | net | ours | floor | ratio |");
    println!("| --- | --- | --- | --- | --- |");
    for (name, config, dim) in nets() {
        let discrete = matches!(config.head, il_nets::HeadConfig::Categorical { .. });
        let mut rng = SeededRng::seed_from_u64(3);
        let (data, obs) = states(32, dim, discrete, &mut rng);
        let refs: Vec<&Observation> = obs.iter().collect();
        let mut one_step = config.clone();
        one_step.training.max_steps = Some(1);
        let mut learner = NetLearner::new(one_step, 1).unwrap();
        let mut floor = Floor::new(&config, 32, true);
        let (ours, base) = back_to_back(
            || {
                black_box(learner.update(&data, &mut rng).unwrap());
            },
            || floor.run(),
        );
        let row = |bench: &str, ours: f64, base: f64| {
            println!(
                "| {bench} | {name} | {} | {} | {:.1}x |",
                micros(ours),
                micros(base),
                ours / base
            );
        };
        row("update of one step, batch 32", ours, base);
        // A step inside a longer update (the thesis's updates are epochs of them): the time of an
        // 11-step update less a 1-step one, over 10.
        let (big, _) = states(11 * 32, dim, discrete, &mut rng);
        let mut eleven = config.clone();
        eleven.training.max_steps = Some(11);
        let mut long = NetLearner::new(eleven, 1).unwrap();
        let mut long_rng = SeededRng::seed_from_u64(5);
        let (t11, t1) = back_to_back(
            || {
                black_box(long.update(&big, &mut long_rng).unwrap());
            },
            || {
                black_box(learner.update(&data, &mut rng).unwrap());
            },
        );
        row("step within an update, batch 32", (t11 - t1) / 10.0, base);
        let mut floor = Floor::new(&config, 32 * 32, false);
        let mut crng = SeededRng::seed_from_u64(4);
        let (ours, base) = back_to_back(
            || {
                black_box(learner.committee(&refs, &mut crng).unwrap());
            },
            || floor.run(),
        );
        row("committee, 32 x T=32", ours, base);
        let mut floor = Floor::new(&config, act_rows(&config), false);
        let (ours, base) = back_to_back(
            || {
                black_box(learner.act(&obs[0]).unwrap());
            },
            || floor.run(),
        );
        row(&format!("act ({} rows)", act_rows(&config)), ours, base);
        // The evaluation action on one state, by the original's rule: the deterministic net with MC
        // dropout, one stochastic pass with concrete dropout.
        let mut floor = Floor::new(&config, 1, false);
        let (ours, base) = back_to_back(
            || {
                black_box(learner.act_eval(&obs[0]).unwrap());
            },
            || floor.run(),
        );
        row("act at evaluation (1 row)", ours, base);
    }
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(20)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2))
        .configure_from_args();
    benches(&mut c);
    burn_op_cost(&mut c);
    c.final_summary();
    // For a whole run, or for the filter `ratios` alone (which selects no criterion bench): any
    // other filter (or an option's value) selects some benches, not the table.
    let filters: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    if filters.is_empty() || filters == ["ratios"] {
        ratios();
    }
}
