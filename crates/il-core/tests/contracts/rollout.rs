//! `run_episode` on its own: the success-hold rule, the step cap, the env's own ends, and the
//! errors for a bad action, a bad reward and a bad observation, each naming the step.

use il_core::{Action, Env, EnvError, EpisodeLimits, LoopError, Observation, Reset, Space, Step, run_episode};

/// What a [`Scripted`] env returns at one step.
#[derive(Clone)]
struct Spec {
    reward: f64,
    success: Option<bool>,
    terminated: bool,
    truncated: bool,
    obs: Option<Observation>,
    expert_obs: Option<Observation>,
}

fn spec(reward: f64) -> Spec {
    Spec {
        reward,
        success: None,
        terminated: false,
        truncated: false,
        obs: None,
        expert_obs: None,
    }
}

/// An env that plays back `specs`, one per step; observations are `[step]` (the reset's `[0]`)
/// unless a spec replaces them.
struct Scripted {
    obs_space: Space,
    act_space: Space,
    reset_obs: Observation,
    specs: Vec<Spec>,
    t: usize,
}

impl Scripted {
    fn new(specs: Vec<Spec>) -> Self {
        Scripted {
            obs_space: Space::unbounded(vec![1]).unwrap(),
            act_space: Space::discrete(2).unwrap(),
            reset_obs: Observation::vector(vec![0.0]),
            specs,
            t: 0,
        }
    }

    /// `n` steps of reward 1 and no flags; the env itself would go on after them.
    fn plain(n: usize) -> Self {
        Self::new(vec![spec(1.0); n])
    }
}

impl Env for Scripted {
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }
    fn action_space(&self) -> &Space {
        &self.act_space
    }
    fn reset(&mut self, _: u64) -> Result<Reset, EnvError> {
        self.t = 0;
        Ok(Reset::new(self.reset_obs.clone()))
    }
    fn step(&mut self, _: &Action) -> Result<Step, EnvError> {
        let s = self.specs[self.t].clone();
        self.t += 1;
        let obs = s.obs.unwrap_or_else(|| Observation::vector(vec![self.t as f32]));
        let expert_obs = s.expert_obs.unwrap_or_else(|| obs.clone());
        Ok(Step {
            obs,
            expert_obs,
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
            success: s.success,
        })
    }
}

fn limits(success_hold: Option<usize>, max_steps: Option<usize>) -> EpisodeLimits {
    EpisodeLimits {
        success_hold,
        max_steps,
    }
}

/// Runs `env` acting 0, and gives the episode and the (step, observation) pairs the actor saw.
fn play(env: &mut Scripted, limits: EpisodeLimits) -> (Result<il_core::Episode, LoopError>, Vec<(usize, f32)>) {
    let mut seen = Vec::new();
    let result = run_episode(env, 0, limits, "test episode", |v| {
        seen.push((v.step, v.obs.as_slice().unwrap()[0]));
        assert_eq!(v.expert_obs, v.obs);
        Ok(Action::Discrete(0))
    });
    (result, seen)
}

fn with_success(flags: &[bool]) -> Vec<Spec> {
    flags
        .iter()
        .map(|&s| Spec {
            success: Some(s),
            ..spec(0.5)
        })
        .collect()
}

#[test]
fn success_hold_ends_the_episode_after_exactly_n_consecutive_successes() {
    // Successes at steps 1, 3, 4, 6, 7, 8 (from 0): the first run of 3 ends at step 8.
    let flags = [false, true, false, true, true, false, true, true, true, true, true];
    let (ep, seen) = play(&mut Scripted::new(with_success(&flags)), limits(Some(3), None));
    let ep = ep.unwrap();
    assert_eq!(ep.length, 9);
    assert_eq!(ep.success, Some(true));
    assert!(!ep.terminated);
    assert_eq!(ep.total_reward, 4.5);
    assert_eq!(seen.len(), 9);
    // A hold of 2 ends at step 4, a hold of 1 at step 1.
    let (ep, _) = play(&mut Scripted::new(with_success(&flags)), limits(Some(2), None));
    assert_eq!(ep.unwrap().length, 5);
    let (ep, _) = play(&mut Scripted::new(with_success(&flags)), limits(Some(1), None));
    assert_eq!(ep.unwrap().length, 2);
    // Without the rule, successes do not end the episode: the env's time limit does.
    let mut specs = with_success(&flags);
    specs[10].truncated = true;
    let (ep, _) = play(&mut Scripted::new(specs), limits(None, None));
    let ep = ep.unwrap();
    assert_eq!((ep.length, ep.success, ep.terminated), (11, Some(true), false));
}

#[test]
fn the_success_flag_is_the_last_state_s() {
    let mut specs = with_success(&[true, true, false]);
    specs[2].terminated = true;
    let (ep, _) = play(&mut Scripted::new(specs), limits(Some(3), None));
    let ep = ep.unwrap();
    assert_eq!((ep.length, ep.success, ep.terminated), (3, Some(false), true));
    // An env without a flag gives none.
    let mut specs = vec![spec(2.0); 2];
    specs[1].terminated = true;
    let (ep, _) = play(&mut Scripted::new(specs), limits(Some(1), None));
    let ep = ep.unwrap();
    assert_eq!(
        (ep.length, ep.success, ep.terminated, ep.total_reward),
        (2, None, true, 4.0)
    );
}

#[test]
fn the_step_cap_ends_the_episode_and_the_actor_sees_each_new_state() {
    let (ep, seen) = play(&mut Scripted::plain(20), limits(None, Some(4)));
    let ep = ep.unwrap();
    assert_eq!(
        (ep.length, ep.total_reward, ep.terminated, ep.success),
        (4, 4.0, false, None)
    );
    assert_eq!(seen, vec![(0, 0.0), (1, 1.0), (2, 2.0), (3, 3.0)]);
    // A cap of 1 is one step; a cap past the env's end leaves the env's end.
    let (ep, _) = play(&mut Scripted::plain(20), limits(None, Some(1)));
    assert_eq!(ep.unwrap().length, 1);
    let mut specs = vec![spec(1.0); 3];
    specs[2].terminated = true;
    let (ep, _) = play(&mut Scripted::new(specs), limits(None, Some(10)));
    let ep = ep.unwrap();
    assert_eq!((ep.length, ep.terminated), (3, true));
    // Truncation ends an episode too, and is not termination.
    let mut specs = vec![spec(1.0); 3];
    specs[1].truncated = true;
    let (ep, _) = play(&mut Scripted::new(specs), limits(None, None));
    let ep = ep.unwrap();
    assert_eq!((ep.length, ep.terminated), (2, false));
}

#[test]
fn an_action_outside_the_space_is_an_error_naming_the_step() {
    let mut env = Scripted::plain(10);
    let err = run_episode(&mut env, 0, limits(None, None), "ctx", |v| {
        Ok(Action::Discrete(if v.step == 2 { 2 } else { 1 }))
    })
    .unwrap_err();
    assert!(matches!(err, LoopError::BadAction { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        "learner returned an invalid action during ctx, step 2: discrete action 2 is not in 0..2"
    );
    // The env was not stepped with it.
    assert_eq!(env.t, 2);
}

#[test]
fn a_non_finite_reward_is_an_error_naming_the_step() {
    for (reward, shown) in [(f64::NAN, "NaN"), (f64::INFINITY, "inf"), (f64::NEG_INFINITY, "-inf")] {
        let mut specs = vec![spec(1.0); 5];
        specs[3].reward = reward;
        let (ep, seen) = play(&mut Scripted::new(specs), limits(None, None));
        let err = ep.unwrap_err();
        assert!(matches!(err, LoopError::BadReward { .. }), "{err:?}");
        assert_eq!(
            err.to_string(),
            format!("environment returned reward {shown} during test episode, step 3")
        );
        assert_eq!(seen.len(), 4);
    }
}

#[test]
fn a_bad_observation_is_an_error_naming_which_and_the_step() {
    let mut specs = vec![spec(1.0); 5];
    specs[1].obs = Some(Observation::vector(vec![1.0, 2.0]));
    let (ep, _) = play(&mut Scripted::new(specs), limits(None, None));
    let err = ep.unwrap_err();
    assert!(matches!(err, LoopError::BadObservation { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        "environment returned a bad observation during test episode, step 1: observation of shape [2] where the \
         space has shape [1]"
    );
    let mut specs = vec![spec(1.0); 5];
    specs[2].obs = Some(Observation::vector(vec![f32::NAN]));
    let (ep, _) = play(&mut Scripted::new(specs), limits(None, None));
    let err = ep.unwrap_err().to_string();
    assert!(
        err.starts_with("environment returned a bad observation during test episode, step 2: "),
        "{err}"
    );
    // The expert's view is checked for finite values (its shape is the env's own business).
    let mut specs = vec![spec(1.0); 5];
    specs[0].expert_obs = Some(Observation::vector(vec![0.0, f32::INFINITY, 0.0]));
    let (ep, _) = play(&mut Scripted::new(specs), limits(None, None));
    let err = ep.unwrap_err().to_string();
    assert_eq!(
        err,
        "environment returned a bad expert observation during test episode, step 0: value at index 1 is inf, not \
         a finite number"
    );
    // At reset, the context says so and the actor is never asked.
    let mut env = Scripted::plain(5);
    env.reset_obs = Observation::vector(vec![]);
    let (ep, seen) = play(&mut env, limits(None, None));
    let err = ep.unwrap_err().to_string();
    assert!(
        err.starts_with("environment returned a bad observation during test episode, reset: "),
        "{err}"
    );
    assert!(seen.is_empty());
}

/// An env whose step number `fail_at` (from 0) fails.
struct Failing {
    fail_at: usize,
    t: usize,
    inner: Scripted,
}

impl Env for Failing {
    fn observation_space(&self) -> &Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        self.t = 0;
        self.inner.reset(seed)
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        self.t += 1;
        if self.t > self.fail_at {
            return Err(EnvError::Other("the simulator blew up".into()));
        }
        self.inner.step(action)
    }
}

#[test]
fn an_env_error_names_the_step() {
    let mut env = Failing {
        fail_at: 2,
        t: 0,
        inner: Scripted::plain(5),
    };
    let err = run_episode(&mut env, 0, limits(None, None), "ctx", |_| Ok(Action::Discrete(0))).unwrap_err();
    assert!(matches!(err, LoopError::Env { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        "environment failed during ctx, step 2: the simulator blew up"
    );
}
