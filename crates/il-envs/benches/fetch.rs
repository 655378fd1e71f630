//! Env steps per second of the three Fetch tasks (one step = 20 rapier substeps of 2 ms).
//!
//! `cargo bench -p il-envs --bench fetch`. Actions cycle through a fixed pattern that moves the
//! gripper about and opens and closes the fingers; episodes are reset (constant seeds) every 50 steps.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use il_core::{Action, Env};
use il_envs::{FetchEnv, FetchTask};

fn bench_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("fetch_step");
    group.throughput(Throughput::Elements(1));
    let pattern: Vec<Action> = (0..50)
        .map(|t| {
            let s = t as f32 * 0.4;
            Action::Continuous(vec![
                s.sin(),
                s.cos(),
                (0.5 * s).sin(),
                if t % 10 < 5 { 1.0 } else { -1.0 },
            ])
        })
        .collect();
    for task in FetchTask::ALL {
        group.bench_function(BenchmarkId::new("step", task.name()), |b| {
            let mut env = FetchEnv::new(task);
            let mut seed = 0;
            env.reset(seed).unwrap();
            let mut t = 0;
            b.iter(|| {
                let s = env.step(&pattern[t]).unwrap();
                t += 1;
                if s.truncated {
                    seed += 1;
                    env.reset(seed).unwrap();
                    t = 0;
                }
                s.reward
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
