//! `cargo xtask bench-memory`: the memory a labelled set takes per 10,000 labels for each env,
//! counted and estimated, and the estimate from which a run warns that its labels may not fit.

use std::path::Path;

use anyhow::{Context, bail};
use il_core::{Action, Driver, EpisodeLimits, LabelledSet, LoopError, Observation, run_episode};

/// Arguments of `bench-memory`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Registered environment names (default: every env of this build).
    #[arg(long)]
    pub env: Vec<String>,
    /// Labels to gather per env.
    #[arg(long, default_value_t = 10_000)]
    pub labels: usize,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object per env instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// A labelled set of `labels` states of `env`, its built-in expert driving every episode (seeds
/// `seed`, `seed + 1`, ...) and labelling every state, as DAgger's expert-driven steps do; the
/// last episode is cut where the set is full.
fn labelled_set_of(env: &str, labels: usize, seed: u64) -> anyhow::Result<LabelledSet> {
    let task = il_envs::task(env)?;
    let (mut env_, mut expert) = (task.env(), task.expert());
    let mut set = LabelledSet::new();
    for seed in seed.. {
        if set.len() == labels {
            break;
        }
        let limits = EpisodeLimits {
            success_hold: None,
            max_steps: Some(labels - set.len()),
        };
        let context = format!("{env}, episode with seed {seed}");
        run_episode(env_.as_mut(), seed, limits, &context, |view| {
            let action = expert.label(view.query()).map_err(|source| LoopError::Expert {
                context: format!("{context}, step {}", view.step),
                source,
            })?;
            set.push(view.obs.clone(), action.clone(), Driver::Expert, 0);
            Ok(action)
        })?;
    }
    Ok(set)
}

/// The bytes one more label adds to a labelled set, estimated from one observation and action
/// of the env: its slots in the set's lists (with the lists' spare room, up to half again), its
/// shape, and its values; for a stack of frames, the one new frame each step brings (the others
/// are shared with the previous state) and the list of frame pointers.
pub fn bytes_per_label(obs: &Observation, action: &Action) -> usize {
    use std::mem::size_of;
    const COUNTS: usize = 2 * size_of::<usize>();
    let slots = size_of::<Observation>() + size_of::<Action>() + size_of::<Driver>() + size_of::<usize>();
    let shape = obs.shape().len() * size_of::<usize>() + COUNTS;
    let values = match obs.frames() {
        Some(frames) => {
            let frame = obs.len() / frames.len().max(1);
            frames.len() * size_of::<std::sync::Arc<[u8]>>() + COUNTS + frame + COUNTS
        }
        None => obs.len() * size_of::<f32>() + COUNTS,
    };
    let action_values = match action {
        Action::Continuous(v) => v.len() * size_of::<f32>(),
        Action::Discrete(_) => 0,
    };
    slots * 3 / 2 + shape + values + action_values
}

/// The value of `key` (given in kB) in a `/proc` file such as `/proc/meminfo`, in bytes, where
/// the system has that file.
fn proc_bytes(file: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(file).ok()?;
    let kib: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix(key))?
        .trim()
        .strip_suffix("kB")?
        .trim()
        .parse()
        .ok()?;
    Some(kib * 1024)
}

/// The machine's memory in bytes (`MemTotal` of `/proc/meminfo`), where the system says.
pub fn machine_memory() -> Option<u64> {
    proc_bytes("/proc/meminfo", "MemTotal:")
}

/// The warning for a run that may label `max_labels` states of `env` (each about
/// `bytes_per_label`), if they would take more than half of the machine's `memory`.
pub fn memory_warning(run: &Path, max_labels: u64, bytes_per_label: usize, memory: u64) -> Option<String> {
    let need = max_labels.saturating_mul(bytes_per_label as u64);
    (need > memory / 2).then(|| {
        let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
        format!(
            "warning: {} may label up to {max_labels} states, about {:.1} GiB of observations \
             ({bytes_per_label} bytes each), more than half of this machine's {:.1} GiB; \
             lower `loop.max_queries` or run fewer at once",
            run.display(),
            gib(need),
            gib(memory)
        )
    })
}

/// The bytes one label of `env` takes, from the observation of a reset with `seed` and a
/// placeholder action of its space.
pub fn env_bytes_per_label(env: &mut dyn il_core::Env, seed: u64) -> Result<usize, il_core::EnvError> {
    let obs = env.reset(seed)?.obs;
    let action = match env.action_space() {
        il_core::Space::Discrete { .. } => il_core::Action::Discrete(0),
        space => il_core::Action::Continuous(vec![0.0; space.flat_dim()]),
    };
    Ok(bytes_per_label(&obs, &action))
}

/// The warning for runs at once: `needs` holds each run's bytes (its query limit times its env's
/// bytes per label); with `workers` running together the worst case is the largest `workers` of
/// them, and past half of `memory` the warning says so. `None` when they fit.
pub fn workers_memory_warning(mut needs: Vec<u64>, workers: usize, memory: u64) -> Option<String> {
    needs.sort_unstable_by(|a, b| b.cmp(a));
    let together: u64 = needs
        .iter()
        .take(workers.max(1))
        .fold(0u64, |a, &b| a.saturating_add(b));
    (workers > 1 && together > memory / 2).then(|| {
        let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
        format!(
            "warning: the {} largest of these runs at once may hold about {:.1} GiB of observations, \
             more than half of this machine's {:.1} GiB; pass a lower --jobs",
            workers.min(needs.len()),
            gib(together),
            gib(memory)
        )
    })
}

/// The peak resident memory of this process so far (`VmHWM`), where the system says.
fn peak_resident() -> Option<u64> {
    proc_bytes("/proc/self/status", "VmHWM:")
}

/// One env's figures, measured in this process.
fn measure(env: &str, labels: usize, seed: u64) -> anyhow::Result<serde_json::Value> {
    let before = peak_resident();
    let set = labelled_set_of(env, labels, seed)?;
    let last = set.len() - 1;
    let estimate = bytes_per_label(&set.observations()[last], &set.actions()[last]);
    let growth = before.zip(peak_resident()).map(|(b, a)| a.saturating_sub(b));
    Ok(serde_json::json!({
        "env": env,
        "labels": labels,
        "counted_bytes": set.heap_bytes(),
        "estimated_bytes_per_label": estimate,
        "peak_resident_growth_bytes": growth,
    }))
}

/// Runs `bench-memory`: one env in this process, or each of several in a process of its own, so
/// that each peak resident size is that env's alone.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.labels == 0 {
        bail!("--labels must be at least 1, got 0");
    }
    let envs: Vec<String> = if args.env.is_empty() {
        il_envs::tasks().map(|t| t.name().to_string()).collect()
    } else {
        args.env.clone()
    };
    let mut rows = Vec::new();
    if let [env] = envs.as_slice() {
        rows.push(measure(env, args.labels, args.seed)?);
    } else {
        let exe = std::env::current_exe().context("cannot find the xtask binary")?;
        for env in &envs {
            let out = std::process::Command::new(&exe)
                .args(["bench-memory", "--json", "--env", env])
                .args(["--labels", &args.labels.to_string(), "--seed", &args.seed.to_string()])
                .output()
                .with_context(|| format!("cannot run {}", exe.display()))?;
            if !out.status.success() {
                bail!(
                    "bench-memory --env {env}: {}",
                    String::from_utf8_lossy(&out.stderr).trim()
                );
            }
            rows.push(
                serde_json::from_slice(&out.stdout).with_context(|| format!("bench-memory --env {env}: bad output"))?,
            );
        }
    }
    if args.json {
        for row in rows {
            println!("{row}");
        }
        return Ok(());
    }
    let mib_per_10k = |bytes: f64| bytes * 10_000.0 / args.labels as f64 / (1u64 << 20) as f64;
    println!("| env | labels | counted MiB per 10,000 labels | estimated | peak RSS growth MiB per 10,000 |");
    println!("| --- | --- | --- | --- | --- |");
    for r in rows {
        let counted = r["counted_bytes"].as_f64().unwrap_or(f64::NAN);
        let estimate = r["estimated_bytes_per_label"].as_f64().unwrap_or(f64::NAN) * args.labels as f64;
        let growth = r["peak_resident_growth_bytes"].as_f64();
        println!(
            "| {} | {} | {:.1} | {:.1} | {} |",
            r["env"].as_str().unwrap_or("?"),
            args.labels,
            mib_per_10k(counted),
            mib_per_10k(estimate),
            growth.map_or("n/a".into(), |g| format!("{:.1}", mib_per_10k(g)))
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_is_near_the_counted_bytes_for_every_env_and_rarely_below() {
        // The lists' spare room varies with the count (3000 labels sit in lists of 4096), so the
        // estimate, which allows for half again, may run a little high but not low.
        for task in il_envs::tasks() {
            let set = labelled_set_of(task.name(), 3_000, 0).unwrap();
            let counted = set.heap_bytes() as f64 / set.len() as f64;
            let last = set.len() - 1;
            let estimate = bytes_per_label(&set.observations()[last], &set.actions()[last]) as f64;
            let ratio = estimate / counted;
            assert!(
                (0.9..1.3).contains(&ratio),
                "{}: estimated {estimate:.0} bytes per label, counted {counted:.0}",
                task.name()
            );
        }
    }

    #[test]
    fn the_warning_names_the_run_and_its_sizes_only_past_half_the_memory() {
        let gib = 1u64 << 30;
        assert_eq!(memory_warning(Path::new("r"), 1000, 1000, 16 * gib), None);
        let w = memory_warning(Path::new("runs/invaders-pixels/dagger/seed-0"), 90_000, 7_500, gib).unwrap();
        assert!(
            w.contains("runs/invaders-pixels/dagger/seed-0") && w.contains("90000 states"),
            "{w}"
        );
        assert!(w.contains("0.6 GiB") && w.contains("1.0 GiB"), "{w}");
    }

    #[test]
    fn runs_at_once_warn_when_their_largest_together_pass_half_the_memory() {
        let gib = 1u64 << 30;
        // Three runs of 0.3 GiB: each fits alone, two at once do not fit in half of 1 GiB.
        let needs = vec![gib / 10, 3 * gib / 10, 3 * gib / 10, 3 * gib / 10];
        assert_eq!(
            workers_memory_warning(needs.clone(), 1, gib),
            None,
            "one at a time: the runs warn themselves"
        );
        let w = workers_memory_warning(needs.clone(), 2, gib).unwrap();
        assert!(
            w.contains("2 largest") && w.contains("0.6 GiB") && w.contains("--jobs"),
            "{w}"
        );
        assert_eq!(workers_memory_warning(needs, 2, 2 * gib), None);
    }
}
