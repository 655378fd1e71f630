//! Criterion benches: one training step and one committee prediction (32 states x 32 passes) of the
//! LunarLander and Fetch nets, and a greedy action, on both CPU backends.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use il_core::{Action, Driver, LabelledSet, Learner, Observation, Policy, SeededRng};
use il_nets::{Backend, NetConfig, NetLearner};
use rand::{RngExt, SeedableRng};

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

fn batch(dim: usize, discrete: bool, rng: &mut SeededRng) -> (LabelledSet, Vec<Observation>) {
    let mut data = LabelledSet::new();
    let mut obs = Vec::new();
    for i in 0..32 {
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
            let (data, _) = batch(dim, discrete, &mut rng);
            let mut learner = NetLearner::new(config, 1).unwrap();
            train.bench_function(BenchmarkId::new(name, bname), |b| {
                b.iter(|| learner.update(&data, &mut rng).unwrap())
            });
        }
    }
    train.finish();

    let mut committee = c.benchmark_group("committee_32states_T32");
    for (name, config, dim) in nets() {
        for (bname, backend) in backends {
            let mut config = config.clone();
            config.backend = backend;
            let discrete = matches!(config.head, il_nets::HeadConfig::Categorical { .. });
            let mut rng = SeededRng::seed_from_u64(2);
            let (_, obs) = batch(dim, discrete, &mut rng);
            let refs: Vec<&Observation> = obs.iter().collect();
            let mut learner = NetLearner::new(config, 1).unwrap();
            committee.bench_function(BenchmarkId::new(name, bname), |b| {
                b.iter(|| learner.committee(&refs, &mut rng).unwrap())
            });
        }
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
    }
    act.finish();
}

criterion_group! {
    name = nets_benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = benches
}
criterion_main!(nets_benches);
