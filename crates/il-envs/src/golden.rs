//! Golden hashes of every built-in expert playing its environment: the bits of every action,
//! reward, observation and end flag of a few seeded episodes.

use il_core::{Action, Observation, Query};

use crate::{BoxedEnv, BoxedExpert};

/// Seeds played per environment.
const SEEDS: [u64; 3] = [0, 1, 2];
/// Steps per episode at most (Invaders' episodes run for thousands of steps).
const STEP_CAP: usize = 2000;

/// The environment and the built-in expert registered as `name`.
fn make(name: &str) -> (BoxedEnv, BoxedExpert) {
    let task = crate::task(name).unwrap();
    (task.env(), task.expert())
}

/// FNV-1a over 64-bit words.
struct Fnv(u64);

impl Fnv {
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    fn obs(&mut self, obs: &Observation) {
        if let Some(values) = obs.as_slice() {
            self.word(values.len() as u64);
            values.iter().for_each(|v| self.word(u64::from(v.to_bits())));
        } else {
            // Stacked frames: the newest one is the step's new information.
            let frame = obs.frames().and_then(|f| f.last()).expect("vector or stacked frames");
            self.word(frame.len() as u64);
            frame.iter().for_each(|&b| self.word(u64::from(b)));
        }
    }

    fn action(&mut self, a: &Action) {
        match a {
            Action::Discrete(i) => self.word(*i as u64),
            Action::Continuous(v) => v.iter().for_each(|x| self.word(u64::from(x.to_bits()))),
        }
    }
}

/// The hash of `name`'s expert playing `SEEDS`, and the steps played.
fn play(name: &str) -> (u64, usize) {
    let (mut env, mut expert) = make(name);
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    let mut steps = 0;
    for seed in SEEDS {
        let reset = env.reset(seed).unwrap();
        h.obs(&reset.obs);
        h.obs(&reset.expert_obs);
        let (mut obs, mut expert_obs) = (reset.obs, reset.expert_obs);
        for _ in 0..STEP_CAP {
            let a = expert
                .label(Query {
                    obs: &obs,
                    expert_obs: &expert_obs,
                })
                .unwrap();
            h.action(&a);
            let step = env.step(&a).unwrap();
            steps += 1;
            h.word(step.reward.to_bits());
            h.word(u64::from(step.terminated) | u64::from(step.truncated) << 1);
            h.word(step.success.map_or(2, u64::from));
            h.obs(&step.obs);
            h.obs(&step.expert_obs);
            if step.done() {
                break;
            }
            (obs, expert_obs) = (step.obs, step.expert_obs);
        }
    }
    (h.0, steps)
}

#[test]
fn golden_expert_hashes() {
    // (task, its revision, the hash). A change that moves a hash changes what the env or expert
    // does for a seed: raise that task's `revision` in tasks.rs with it, so that run folders of
    // the old revision are not taken for the new one's.
    let golden: [(&str, u32, u64); 9] = [
        ("point-mass", 1, 0xd21f_045c_24f8_43d9u64),
        ("point-mass-continuous", 1, 0x531f_7caa_2076_8cee),
        ("lunar-lander", 3, 0x6c9c_630d_8f0a_a162),
        ("lunar-lander-continuous", 3, 0xf096_1ae5_33ee_4ecd),
        ("fetch-reach", 2, 0xd8dd_296f_e6c1_3983),
        ("fetch-push", 2, 0x9901_5a45_7648_413b),
        ("fetch-pick-and-place", 2, 0x3c1c_a574_d5d2_d30e),
        ("invaders", 1, 0xfb92_dcc1_d920_0774),
        ("invaders-state", 2, 0xdca6_f4ff_150b_9626),
    ];
    // Only the compiled-in tasks (all of them with the default features).
    let golden: Vec<(&str, u32, u64)> = golden
        .into_iter()
        .filter(|(name, _, _)| crate::task(name).is_ok())
        .collect();
    for &(name, revision, _) in &golden {
        assert_eq!(
            crate::task(name).unwrap().revision(),
            revision,
            "{name}: the task's revision and its golden hash's must move together"
        );
    }
    let got: Vec<(&str, u64, usize)> = golden
        .iter()
        .map(|&(name, _, _)| {
            let (hash, steps) = play(name);
            (name, hash, steps)
        })
        .collect();
    assert!(
        golden.iter().zip(&got).all(|(want, got)| want.2 == got.1),
        "the built-in experts' episodes (seeds {SEEDS:?}, at most {STEP_CAP} steps) hash to {got:#018x?}, expected \
         {golden:#018x?}. Nothing in the envs or experts may change these bits without a new revision of the \
         task: the reproduction's records depend on them"
    );
}
