//! Invaders: a Space Invaders game of our own with the Atari interface of the DeepMind
//! preprocessing (6 actions, frame skip 4 with a max over the last two frames, 84 × 84 grayscale
//! frames stacked 4 deep, random no-op starts), after `docs/specs/invaders.md`.
//!
//! The game rules are in `game` (the formation in `formation`, the look-ahead in `forecast`),
//! the native frame in `render`, the resize in `preprocess`. The learner sees stacked frames
//! ([`ObsKind::Pixels`], the default) or a compact feature vector ([`ObsKind::State`],
//! `features`); the expert (`expert`) always sees the whole game state, encoded by
//! `expert_obs`.

mod expert;
mod expert_obs;
mod features;
mod forecast;
mod formation;
mod game;
mod preprocess;
mod render;
#[cfg(test)]
mod tests;

pub use expert::InvadersExpert;
pub use formation::Formation;
pub use game::InvadersState;

use std::collections::VecDeque;
use std::sync::Arc;

use il_core::rand::{RngExt, SeedableRng};
use il_core::{Action, Env, EnvError, Observation, Reset, SeededRng, Space, Step};

use features::{STATE_FEATURES, features};
use game::{HEIGHT, Input, MYSTERY_GAP, WIDTH};
use preprocess::{Preprocess, SIZE};

/// Frames per agent step.
pub(crate) const FRAME_SKIP: usize = 4;
/// Processed frames in one observation.
pub(crate) const STACK: usize = 4;
/// Most no-op steps after a reset (drawn uniformly from `0..=NOOP_MAX`).
pub(crate) const NOOP_MAX: u32 = 30;
/// Probability that a frame repeats the previous frame's input instead of the agent's (the
/// sticky actions of gym's `SpaceInvadersNoFrameskip-v0`, which the original code ran).
pub const STICKY_ACTIONS: f64 = 0.25;
/// Episode cap in agent steps (108,000 frames).
pub(crate) const MAX_STEPS: usize = 27_000;
/// The actions, in the Atari order.
pub(crate) const ACTIONS: [&str; 6] = ["NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE"];

/// What the learner observes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObsKind {
    /// The last 4 processed frames, shape `[4, 84, 84]`, u8 frames read as `byte / 255`.
    Pixels,
    /// A compact feature vector of 74 values in `[-1, 1]`: the cannon, the shot, the bombs,
    /// each column's lowest invader, the formation and the mystery ship (positions from the
    /// cannon), the game's look-ahead of the bombs and of a shot, and the shields (`features`).
    State,
}

/// The Invaders environment.
pub struct Invaders {
    kind: ObsKind,
    max_steps: usize,
    state: InvadersState,
    rng: SeededRng,
    /// Probability of a sticky frame.
    sticky: f64,
    /// The draws of the sticky frames, a stream of its own so the game's randomness does not
    /// depend on them.
    sticky_rng: SeededRng,
    /// The input of the last frame played (a sticky frame repeats it).
    last_input: Input,
    /// The last two native frames of a step.
    native: [Vec<u8>; 2],
    preprocess: Preprocess,
    stack: VecDeque<Arc<[u8]>>,
    t: usize,
    noops: u32,
    running: bool,
    obs_space: Space,
    action_space: Space,
}

impl std::fmt::Debug for Invaders {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Invaders")
            .field("kind", &self.kind)
            .field("max_steps", &self.max_steps)
            .field("t", &self.t)
            .field("running", &self.running)
            .finish_non_exhaustive()
    }
}

impl Invaders {
    /// Width of a native frame, pixels.
    pub const NATIVE_WIDTH: usize = WIDTH;
    /// Height of a native frame, pixels.
    pub const NATIVE_HEIGHT: usize = HEIGHT;

    /// The display colour (RGB) of a gray level of [`native_frame`](Self::native_frame): each
    /// kind of object has its own level, shown in its own colour.
    pub fn colour(level: u8) -> [u8; 3] {
        render::colour(level)
    }

    /// The pixel variant (registered as `invaders`).
    pub fn pixels() -> Self {
        Self::new(ObsKind::Pixels)
    }

    /// The compact feature-vector variant (registered as `invaders-state`).
    pub fn state_features() -> Self {
        Self::new(ObsKind::State)
    }

    /// Either variant, truncated after 27,000 agent steps (108,000 frames).
    pub fn new(kind: ObsKind) -> Self {
        let obs_space = match kind {
            ObsKind::Pixels => {
                let n = STACK * SIZE * SIZE;
                Space::boxed(vec![STACK, SIZE, SIZE], vec![0.0; n], vec![1.0; n]).expect("a valid box")
            }
            ObsKind::State => Space::boxed(
                vec![STATE_FEATURES],
                vec![-1.0; STATE_FEATURES],
                vec![1.0; STATE_FEATURES],
            )
            .expect("a valid box"),
        };
        Invaders {
            kind,
            max_steps: MAX_STEPS,
            state: InvadersState::new(MYSTERY_GAP.start),
            rng: SeededRng::seed_from_u64(0),
            sticky: STICKY_ACTIONS,
            sticky_rng: SeededRng::seed_from_u64(0),
            last_input: Input::from_action(0),
            native: [vec![0; WIDTH * HEIGHT], vec![0; WIDTH * HEIGHT]],
            preprocess: Preprocess::default(),
            stack: VecDeque::with_capacity(STACK + 1),
            t: 0,
            noops: 0,
            running: false,
            obs_space,
            action_space: Space::Discrete { n: ACTIONS.len() },
        }
    }

    /// Truncates episodes after `max_steps` agent steps instead of 27,000 (for short
    /// tests and quick evaluations); fails on 0.
    pub fn with_max_steps(mut self, max_steps: usize) -> Result<Self, EnvError> {
        if max_steps == 0 {
            return Err(EnvError::Other("invalid Invaders setting `max_steps` = 0".into()));
        }
        self.max_steps = max_steps;
        Ok(self)
    }

    /// Repeats the previous frame's input with probability `p` on every frame instead of the
    /// default [`STICKY_ACTIONS`] (0: deterministic inputs, a deviation from the original's v0
    /// env); fails outside `[0, 1]`.
    pub fn with_sticky_actions(mut self, p: f64) -> Result<Self, EnvError> {
        if !(0.0..=1.0).contains(&p) {
            return Err(EnvError::Other(format!(
                "invalid Invaders setting `sticky_actions` = {p}: a probability in [0, 1]"
            )));
        }
        self.sticky = p;
        Ok(self)
    }

    /// The probability of a sticky frame.
    pub fn sticky_actions(&self) -> f64 {
        self.sticky
    }

    /// What the learner observes.
    pub fn kind(&self) -> ObsKind {
        self.kind
    }

    /// The game state after the last reset or step.
    pub fn state(&self) -> &InvadersState {
        &self.state
    }

    /// No-op steps played by the last reset.
    pub fn noops(&self) -> u32 {
        self.noops
    }

    /// The current native frame, [`NATIVE_HEIGHT`](Self::NATIVE_HEIGHT) rows of
    /// [`NATIVE_WIDTH`](Self::NATIVE_WIDTH) gray levels (see [`colour`](Self::colour)).
    pub fn native_frame(&self) -> Vec<u8> {
        let mut out = vec![0; WIDTH * HEIGHT];
        render::draw(&self.state, &mut out);
        out
    }

    /// Plays one agent step: the input for `FRAME_SKIP` frames, the last two drawn (only for
    /// pixels). Returns the points scored.
    fn advance(&mut self, input: Input) -> u32 {
        let mut points = 0;
        let mut drawn = [false; 2];
        for i in 0..FRAME_SKIP {
            let sticks = self.sticky > 0.0 && self.sticky_rng.random::<f64>() < self.sticky;
            let input = if sticks { self.last_input } else { input };
            self.last_input = input;
            points += self.state.tick(input, &mut self.rng);
            let slot = i + 2 >= FRAME_SKIP;
            if self.kind == ObsKind::Pixels && (slot || self.state.game_over) {
                let k = if slot { i + 2 - FRAME_SKIP } else { 0 };
                render::draw(&self.state, &mut self.native[k]);
                drawn[k] = true;
            }
            if self.state.game_over {
                break;
            }
        }
        // A game that ended early has only its last frame drawn: the max is that frame.
        if self.kind == ObsKind::Pixels && !drawn[1] {
            let [a, b] = &mut self.native;
            b.copy_from_slice(a);
        }
        points
    }

    /// The processed frame of the last step, pushed onto the stack.
    fn push_frame(&mut self) {
        let mut frame = vec![0u8; SIZE * SIZE];
        let [a, b] = &self.native;
        self.preprocess.max_resize(a, b, &mut frame);
        self.stack.push_back(frame.into());
        while self.stack.len() > STACK {
            self.stack.pop_front();
        }
    }

    fn observe(&self) -> Observation {
        match self.kind {
            ObsKind::Pixels => Observation::stacked_frames(self.stack.iter().cloned().collect(), SIZE, SIZE)
                .expect("processed frames are 84 x 84"),
            ObsKind::State => Observation::vector(features(&self.state)),
        }
    }

    fn expert_obs(&self) -> Observation {
        Observation::vector(self.state.to_expert_obs())
    }
}

impl Env for Invaders {
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    /// The native 210 x 160 frame in its display colours.
    fn render(&self) -> Option<il_core::Frame> {
        let rgb = self.native_frame().into_iter().flat_map(render::colour).collect();
        Some(il_core::Frame::new(WIDTH, HEIGHT, rgb))
    }

    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        self.rng = SeededRng::seed_from_u64(seed);
        self.sticky_rng = SeededRng::seed_from_u64(seed ^ 0x5_71C4);
        self.last_input = Input::from_action(0);
        self.noops = self.rng.random_range(0..=NOOP_MAX);
        let mystery = self.rng.random_range(MYSTERY_GAP);
        self.state = InvadersState::new(mystery);
        self.stack.clear();
        let noop = Input::from_action(0);
        if self.kind == ObsKind::Pixels {
            render::draw(&self.state, &mut self.native[0]);
            let [a, b] = &mut self.native;
            b.copy_from_slice(a);
        }
        for _ in 0..self.noops {
            self.advance(noop);
        }
        // The stack starts as the first observed frame, four times (as the frame-stack wrapper
        // does after the no-op starts).
        if self.kind == ObsKind::Pixels {
            self.push_frame();
            let first = self.stack[0].clone();
            while self.stack.len() < STACK {
                self.stack.push_back(first.clone());
            }
        }
        self.t = 0;
        self.running = true;
        Ok(Reset::new(self.observe()).with_expert_obs(self.expert_obs()))
    }

    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        if !self.running {
            return Err(EnvError::NotRunning);
        }
        self.action_space.check_action(action)?;
        let a = action.as_discrete().expect("checked as discrete");
        let points = self.advance(Input::from_action(a));
        if self.kind == ObsKind::Pixels {
            self.push_frame();
        }
        self.t += 1;
        let terminated = self.state.game_over;
        let truncated = !terminated && self.t >= self.max_steps;
        self.running = !(terminated || truncated);
        Ok(Step::new(self.observe(), f64::from(points), terminated, truncated).with_expert_obs(self.expert_obs()))
    }
}
