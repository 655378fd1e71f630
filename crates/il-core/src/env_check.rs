//! `check_env`: what an [`Env`] must do for the loop to trust it, checked by playing it, after
//! Gymnasium's `check_env`: spaces, observations that fit them, seeding that determines the
//! episode bit for bit, and episodes that end as the contract says.

use rand::SeedableRng;

use crate::env::{Env, Step};
use crate::obs::Observation;
use crate::seeds::SeededRng;
use crate::space::Space;

/// How hard [`check_env`] plays the env.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnvCheckOptions {
    /// Episodes played, from seeds `first_seed`, `first_seed + 1`, ...; each is played twice
    /// with the same random actions, to check that the seed determines it.
    pub episodes: u64,
    /// The first episode's seed.
    pub first_seed: u64,
    /// Steps after which an episode is cut (the rest of it is not checked).
    pub max_steps: usize,
}

impl Default for EnvCheckOptions {
    fn default() -> Self {
        EnvCheckOptions {
            episodes: 3,
            first_seed: 0,
            max_steps: 1000,
        }
    }
}

/// What a passing check saw.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvCheckReport {
    /// Episodes played (each twice).
    pub episodes: u64,
    /// Steps taken in the first play of each episode, in all.
    pub steps: usize,
    /// Episodes that ended (terminated or truncated) before `max_steps`.
    pub ended: u64,
    /// Whether the env sets a success flag.
    pub has_success: bool,
    /// The number of values of the expert's observations.
    pub expert_obs_len: usize,
}

/// Why an env fails the check: each finding says what is wrong and what to fix.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("the env fails its check: {}", .findings.join("; "))]
pub struct EnvCheckError {
    /// One sentence per problem found.
    pub findings: Vec<String>,
}

/// One episode as played: every observation, reward and flag, for comparing two plays.
#[derive(PartialEq)]
struct Trace {
    values: Vec<(Vec<u32>, Vec<u32>, u64, bool, bool, Option<bool>)>,
}

fn bits(o: &Observation) -> Vec<u32> {
    o.to_vec().iter().map(|x| x.to_bits()).collect()
}

/// The findings of one observation pair at `at`; `expert_len` is the expert view's size so far
/// (0 before the first).
fn check_obs(
    space: (&[usize], &[f32], &[f32]),
    obs: &Observation,
    expert_obs: &Observation,
    expert_len: &mut usize,
    at: &str,
    findings: &mut Vec<String>,
) {
    let (shape, low, high) = space;
    if obs.shape() != shape {
        findings.push(format!(
            "{at}: obs has shape {:?}, the observation space {shape:?}: return observations of the space's shape",
            obs.shape()
        ));
        return;
    }
    let values = obs.to_vec();
    if let Some(i) = values.iter().position(|x| !x.is_finite()) {
        findings.push(format!(
            "{at}: obs value {i} is {}: observations must be finite",
            values[i]
        ));
    } else if let Some(i) = (0..values.len()).find(|&i| values[i] < low[i] || values[i] > high[i]) {
        findings.push(format!(
            "{at}: obs value {i} = {} is outside the space's bounds [{}, {}]: widen the bounds (or make them infinite)",
            values[i], low[i], high[i]
        ));
    }
    let e = expert_obs.to_vec();
    if let Some(i) = e.iter().position(|x| !x.is_finite()) {
        findings.push(format!("{at}: expert_obs value {i} is {}: it must be finite", e[i]));
    }
    if *expert_len == 0 {
        *expert_len = e.len();
    } else if e.len() != *expert_len {
        findings.push(format!(
            "{at}: expert_obs has {} values, earlier ones {expert_len}: the expert's view must keep one size",
            e.len()
        ));
    }
}

/// Plays `env` as [`EnvCheckOptions`] says and checks, for each step: observations of the
/// space's shape, finite, within the space's finite bounds (or a finding that says the bounds are
/// wrong), the same expert-observation size throughout, finite rewards, a success flag on every
/// step or on none; that `step` after the end of an episode is an error rather than a new state;
/// and that two plays of the same seed with the same actions give the same bits.
pub fn check_env(env: &mut dyn Env, options: EnvCheckOptions) -> Result<EnvCheckReport, EnvCheckError> {
    let mut findings = Vec::new();
    let fail = |findings: Vec<String>| Err(EnvCheckError { findings });
    let observation_space = env.observation_space().clone();
    let Space::Box { shape, low, high } = &observation_space else {
        return fail(vec![
            "the observation space is discrete: observations must be a box (a discrete state is a box of one value)"
                .into(),
        ]);
    };
    if options.episodes == 0 || options.max_steps == 0 {
        return fail(vec!["the check needs at least one episode of at least one step".into()]);
    }
    let action_space = env.action_space().clone();
    let mut report = EnvCheckReport {
        episodes: options.episodes,
        steps: 0,
        ended: 0,
        has_success: false,
        expert_obs_len: 0,
    };
    let mut success_seen: Option<(bool, String)> = None;
    let space = (shape.as_slice(), low.as_slice(), high.as_slice());
    for k in 0..options.episodes {
        let Some(seed) = options.first_seed.checked_add(k) else {
            break;
        };
        let mut traces = Vec::new();
        for play in 0..2 {
            let mut rng = SeededRng::seed_from_u64(seed ^ 0xC4EC_4E47);
            let mut trace = Trace { values: Vec::new() };
            let reset = match env.reset(seed) {
                Ok(r) => r,
                Err(e) => return fail(vec![format!("reset(seed {seed}) failed: {e}")]),
            };
            if play == 0 {
                let at = format!("reset(seed {seed})");
                check_obs(
                    space,
                    &reset.obs,
                    &reset.expert_obs,
                    &mut report.expert_obs_len,
                    &at,
                    &mut findings,
                );
            }
            trace
                .values
                .push((bits(&reset.obs), bits(&reset.expert_obs), 0, false, false, None));
            let mut ended = false;
            for t in 1..=options.max_steps {
                // The step's index in its episode, from 0, as the loop counts steps.
                let at = format!("step {} after reset(seed {seed})", t - 1);
                let action = action_space.sample(&mut rng);
                let step: Step = match env.step(&action) {
                    Ok(s) => s,
                    Err(e) => return fail(vec![format!("{at}: step({action}) failed: {e}")]),
                };
                if play == 0 {
                    report.steps += 1;
                    check_obs(
                        space,
                        &step.obs,
                        &step.expert_obs,
                        &mut report.expert_obs_len,
                        &at,
                        &mut findings,
                    );
                    if !step.reward.is_finite() {
                        findings.push(format!("{at}: reward {}: rewards must be finite", step.reward));
                    }
                    match (&success_seen, step.success) {
                        (None, s) => success_seen = Some((s.is_some(), at.clone())),
                        (Some((had, first)), s) if *had != s.is_some() => {
                            let here = match s {
                                Some(v) => format!("success is set here ({v}) but absent at {first}"),
                                None => format!("success is absent here but set at {first}"),
                            };
                            findings.push(format!("{at}: {here}: set the flag on every step or on none"));
                            success_seen = Some((s.is_some(), at.clone()));
                        }
                        _ => {}
                    }
                }
                let done = step.done();
                trace.values.push((
                    bits(&step.obs),
                    bits(&step.expert_obs),
                    step.reward.to_bits(),
                    step.terminated,
                    step.truncated,
                    step.success,
                ));
                if done {
                    ended = true;
                    break;
                }
            }
            if ended && play == 0 {
                report.ended += 1;
                let action = action_space.sample(&mut rng);
                if env.step(&action).is_ok() {
                    findings.push(format!(
                        "episode of seed {seed}: step after the episode ended gave a state: return \
                         EnvError::NotRunning until the next reset"
                    ));
                }
            }
            traces.push(trace);
        }
        if traces[0] != traces[1] {
            let at = traces[0]
                .values
                .iter()
                .zip(&traces[1].values)
                .position(|(a, b)| a != b)
                .unwrap_or(traces[0].values.len().min(traces[1].values.len()));
            let place = if at == 0 {
                "the reset".to_string()
            } else {
                format!("step {}", at - 1) // trace entry k > 0 is step index k - 1
            };
            findings.push(format!(
                "seed {seed}: two plays with the same actions differ from {place} on: reset(seed) must \
                 determine the episode (seed every random source from it)"
            ));
        }
    }
    report.has_success = success_seen.is_some_and(|(had, _)| had);
    if findings.is_empty() {
        Ok(report)
    } else {
        findings.dedup();
        findings.truncate(20);
        fail(findings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::Reset;
    use crate::error::EnvError;
    use crate::space::Action;

    /// A walk on a line whose faults are switched on one by one.
    struct Walk {
        obs_space: Space,
        actions: Space,
        x: f32,
        t: usize,
        running: bool,
        unseeded: u32,
        fault: Fault,
    }

    #[derive(Clone, Copy, PartialEq)]
    enum Fault {
        None,
        Unseeded,
        OutOfBounds,
        NanReward,
        StepsAfterEnd,
        SometimesSuccess,
        WrongShape,
    }

    impl Walk {
        fn new(fault: Fault) -> Self {
            Walk {
                obs_space: Space::bounded(vec![-10.0], vec![10.0]).unwrap(),
                actions: Space::discrete(2).unwrap(),
                x: 0.0,
                t: 0,
                running: false,
                unseeded: 0,
                fault,
            }
        }
        fn obs(&self) -> Observation {
            let v = if self.fault == Fault::OutOfBounds {
                self.x + 20.0
            } else {
                self.x
            };
            if self.fault == Fault::WrongShape && self.t == 3 {
                return Observation::vector(vec![v, v]);
            }
            Observation::vector(vec![v])
        }
    }

    impl Env for Walk {
        fn observation_space(&self) -> &Space {
            &self.obs_space
        }
        fn action_space(&self) -> &Space {
            &self.actions
        }
        fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
            self.unseeded += 1;
            self.x = (seed % 3) as f32
                + if self.fault == Fault::Unseeded {
                    self.unseeded as f32
                } else {
                    0.0
                };
            self.t = 0;
            self.running = true;
            Ok(Reset::new(self.obs()))
        }
        fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
            if !self.running && self.fault != Fault::StepsAfterEnd {
                return Err(EnvError::NotRunning);
            }
            self.x += if action == &Action::Discrete(1) { 0.5 } else { -0.5 };
            self.t += 1;
            let truncated = self.t == 8;
            self.running = !truncated;
            let reward = if self.fault == Fault::NanReward && self.t == 2 {
                f64::NAN
            } else {
                1.0
            };
            let step = Step::new(self.obs(), reward, false, truncated);
            Ok(if self.fault == Fault::SometimesSuccess && self.t > 4 {
                step.with_success(true)
            } else {
                step
            })
        }
    }

    fn findings(fault: Fault) -> Vec<String> {
        match check_env(&mut Walk::new(fault), EnvCheckOptions::default()) {
            Ok(_) => Vec::new(),
            Err(e) => e.findings,
        }
    }

    #[test]
    fn a_well_behaved_env_passes_and_the_report_counts_what_was_played() {
        let report = check_env(&mut Walk::new(Fault::None), EnvCheckOptions::default()).unwrap();
        assert_eq!((report.episodes, report.steps, report.ended), (3, 24, 3));
        assert!(!report.has_success);
        assert_eq!(report.expert_obs_len, 1);
    }

    #[test]
    fn each_fault_is_found_and_says_what_to_fix() {
        let cases = [
            (
                Fault::Unseeded,
                "seed 0: two plays with the same actions differ from the reset on",
            ),
            (
                Fault::OutOfBounds,
                "reset(seed 0): obs value 0 = 20 is outside the space's bounds [-10, 10]",
            ),
            (Fault::NanReward, "step 1 after reset(seed 0): reward NaN"),
            (
                Fault::StepsAfterEnd,
                "episode of seed 0: step after the episode ended gave a state",
            ),
            (
                Fault::SometimesSuccess,
                "step 4 after reset(seed 0): success is set here (true) but absent at step 0 after reset(seed 0)",
            ),
            (
                Fault::WrongShape,
                "step 2 after reset(seed 0): obs has shape [2], the observation space [1]",
            ),
        ];
        for (fault, want) in cases {
            let found = findings(fault);
            assert!(found.iter().any(|f| f.starts_with(want)), "{want:?} not in {found:?}");
        }
    }

    #[test]
    fn the_error_is_one_line_listing_the_findings() {
        let e = check_env(&mut Walk::new(Fault::NanReward), EnvCheckOptions::default()).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("the env fails its check: step 1 after reset(seed 0): reward NaN"),
            "{text}"
        );
        assert!(!text.contains('\n'));
    }
}
