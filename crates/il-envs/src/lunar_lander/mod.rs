//! LunarLander: Gymnasium's LunarLander-v3, discrete and continuous, on a Box2D-style solver of its own.
//!
//! The facts of the port (constants, terrain, bodies, engines, observation, reward, termination)
//! follow `docs/specs/lunar_lander.md`. The physics is Box2D 2.3's algorithm for this one scene
//! (`solver`, `collide`; its iteration counts in [`SolverSettings`]); the world is built and
//! stepped in `physics`, the legs' contact flags kept in `contacts`; the built-in expert is in
//! `heuristic`.

mod collide;
mod contacts;
mod heuristic;
mod joint;
mod physics;
mod render;
mod shapes;
mod solver;
#[cfg(test)]
mod tests;
mod toi;

pub use heuristic::LunarLanderHeuristic;

use il_core::rand::{RngExt, SeedableRng};
use il_core::{Action, Env, EnvError, Observation, Reset, SeededRng, Space, Step};
pub(crate) use render::draw_observation;

/// Physics steps per second (one physics step per env step).
pub(crate) const FPS: f64 = 50.0;
/// Pixels per metre of the original's viewport.
pub(crate) const SCALE: f64 = 30.0;
/// Main engine impulse scale.
pub(crate) const MAIN_ENGINE_POWER: f64 = 13.0;
/// Side engine impulse scale.
pub(crate) const SIDE_ENGINE_POWER: f64 = 0.6;
/// Bound of each component of the initial random force, in newtons.
pub(crate) const INITIAL_RANDOM: f64 = 1000.0;
/// Horizontal offset of the legs, in pixels.
pub(crate) const LEG_AWAY: f64 = 20.0;
/// Vertical offset of the legs' joints, in pixels.
pub(crate) const LEG_DOWN: f64 = 18.0;
/// Half-width of a leg, in pixels.
pub(crate) const LEG_W: f64 = 2.0;
/// Half-height of a leg, in pixels.
pub(crate) const LEG_H: f64 = 8.0;
/// Maximum torque of the leg motors.
pub(crate) const LEG_SPRING_TORQUE: f64 = 40.0;
/// Height of the side engines above the body origin, in pixels.
pub(crate) const SIDE_ENGINE_HEIGHT: f64 = 14.0;
/// Lateral offset of the side engines, in pixels.
pub(crate) const SIDE_ENGINE_AWAY: f64 = 12.0;
/// Depth of the main engine below the body origin, in pixels.
pub(crate) const MAIN_ENGINE_Y_LOCATION: f64 = 4.0;
/// Viewport width in pixels.
pub(crate) const VIEWPORT_W: f64 = 600.0;
/// Viewport height in pixels.
pub(crate) const VIEWPORT_H: f64 = 400.0;
/// World width in metres.
pub(crate) const W: f64 = VIEWPORT_W / SCALE;
/// World height in metres.
pub(crate) const H: f64 = VIEWPORT_H / SCALE;
/// Number of terrain chunks.
pub(crate) const CHUNKS: usize = 11;
/// Height of the helipad (before smoothing).
pub(crate) const HELIPAD_Y: f64 = H / 4.0;
/// Left end of the helipad.
pub(crate) const HELIPAD_X1: f64 = 8.0;
/// Right end of the helipad.
pub(crate) const HELIPAD_X2: f64 = 12.0;
/// Time limit in agent steps (the reset's internal step is not counted).
pub(crate) const MAX_STEPS: usize = 1000;

/// The solver's iteration counts. The defaults are the original's: it steps Box2D with
/// `world.Step(1.0 / FPS, 6 * 30, 2 * 30)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverSettings {
    /// Velocity iterations per step (the original's 180).
    pub velocity_iterations: usize,
    /// Position iterations per step at most (the original's 60); as in Box2D they stop once
    /// contacts and joints are within Box2D's slops.
    pub position_iterations: usize,
    /// The velocity iterations stop early once one changes no accumulated impulse by more than
    /// this, in N·s; 0 runs all of them, as Box2D. The default, 1e-6, ends them once the
    /// impulses have converged (a change of 1e-6 N·s moves a 71 g leg by 1.4e-5 m/s); on the
    /// fidelity harness's 1000 seeds it moves no heuristic figure beyond the seed-to-seed noise
    /// (crate README) and makes a step about 2.5 times as fast.
    pub velocity_tolerance: f32,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            velocity_iterations: 180,
            position_iterations: 60,
            velocity_tolerance: 1e-6,
        }
    }
}

impl SolverSettings {
    /// Checks every value, naming the first bad field.
    pub fn check(&self) -> Result<(), EnvError> {
        let bad = |field: &str, value: String| {
            Err(EnvError::Other(format!(
                "invalid LunarLander solver setting `{field}` = {value}"
            )))
        };
        if self.velocity_iterations == 0 {
            return bad("velocity_iterations", "0 (at least 1)".into());
        }
        if !(self.velocity_tolerance.is_finite() && self.velocity_tolerance >= 0.0) {
            return bad("velocity_tolerance", self.velocity_tolerance.to_string());
        }
        Ok(())
    }

    fn iterations(&self) -> solver::Iterations {
        solver::Iterations {
            velocity: self.velocity_iterations,
            position: self.position_iterations,
            velocity_tolerance: self.velocity_tolerance,
        }
    }
}

/// The terrain of one episode: the smoothed chunk heights the ground edges join.
#[derive(Clone, Debug, PartialEq)]
pub struct Terrain {
    /// x of each chunk boundary (`2 i`).
    pub chunk_x: [f64; CHUNKS],
    /// Smoothed height at each chunk boundary.
    pub smooth_y: [f64; CHUNKS],
}

impl Terrain {
    /// The terrain from the 12 raw heights drawn at reset (before the helipad is flattened).
    pub fn from_heights(mut height: [f64; CHUNKS + 1]) -> Self {
        for h in &mut height[CHUNKS / 2 - 2..=CHUNKS / 2 + 2] {
            *h = HELIPAD_Y;
        }
        let mut chunk_x = [0.0; CHUNKS];
        let mut smooth_y = [0.0; CHUNKS];
        for i in 0..CHUNKS {
            chunk_x[i] = W / (CHUNKS - 1) as f64 * i as f64;
            // Index -1 wraps to the last height, as Python's negative indexing does.
            let prev = if i == 0 { height[CHUNKS] } else { height[i - 1] };
            smooth_y[i] = 0.33 * (prev + height[i] + height[i + 1]);
        }
        Terrain { chunk_x, smooth_y }
    }
}

/// Physical state of the lander after the last step, for tests, rendering and debugging.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LanderState {
    /// Body origin, metres.
    pub position: [f32; 2],
    /// Centre-of-mass velocity, metres per second.
    pub velocity: [f32; 2],
    /// Body angle, radians (never wrapped, as Box2D's).
    pub angle: f32,
    /// Angular velocity, radians per second.
    pub angular_velocity: f32,
    /// Body origins of the legs (`legs[0]` is on the +x side).
    pub leg_positions: [[f32; 2]; 2],
    /// Angles of the legs, radians (never wrapped).
    pub leg_angles: [f32; 2],
    /// Each leg touches the ground.
    pub leg_contact: [bool; 2],
    /// The hull has touched the ground.
    pub game_over: bool,
    /// The lander's island has rested long enough to sleep by Box2D's rule.
    pub asleep: bool,
}

/// What the last step computed on the way to its reward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardParts {
    /// The shaping potential of the state after the step.
    pub shaping: f64,
    /// The shaping potential before the step.
    pub prev_shaping: f64,
    /// Main engine power used (0, or 0.5..=1).
    pub m_power: f64,
    /// Side engine power used (0, or 0.5..=1).
    pub s_power: f64,
}

/// The shaping potential of a state, from its 8 observation values (in f64).
pub(crate) fn shaping(s: &[f64; 8]) -> f64 {
    -100.0 * (s[0] * s[0] + s[1] * s[1]).sqrt() - 100.0 * (s[2] * s[2] + s[3] * s[3]).sqrt() - 100.0 * s[4].abs()
        + 10.0 * s[6]
        + 10.0 * s[7]
}

struct World {
    /// The bodies (the lander, then the legs), the ground's edges and the legs' joints.
    sim: solver::World,
    /// Box2D's contact bookkeeping of each leg, which sets its flag.
    leg_contacts: [contacts::LegContacts; 2],
    /// Each leg's AABB and origin at the end of the last step.
    leg_bounds: [(contacts::Bounds, [f32; 2]); 2],
    /// Physics steps since the reset.
    steps: u64,
    terrain: Terrain,
    /// The island fell asleep in the last step (Box2D's sleep rule).
    asleep: bool,
    leg_contact: [bool; 2],
    game_over: bool,
}

/// LunarLander-v3 on a Box2D-style solver. Observation: 8 values (see the crate README); actions: 4 discrete
/// (nothing, left engine, main engine, right engine) or 2 continuous in `[-1, 1]`.
///
/// The episode terminates on a crash (`-100`), on leaving the screen sideways (`-100`) or when
/// the lander comes to rest (`+100`, a success), and is truncated after 1000 steps.
pub struct LunarLander {
    continuous: bool,
    settings: SolverSettings,
    world: Option<World>,
    rng: SeededRng,
    /// The original's draws being replayed instead of `rng` (see [`LunarLander::reset_replaying`]),
    /// with the index of the next one.
    replay: Option<(Vec<f64>, usize)>,
    prev_shaping: f64,
    last_parts: Option<RewardParts>,
    t: usize,
    running: bool,
    obs_space: Space,
    action_space: Space,
}

impl std::fmt::Debug for LunarLander {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LunarLander")
            .field("continuous", &self.continuous)
            .field("settings", &self.settings)
            .field("t", &self.t)
            .field("running", &self.running)
            .finish_non_exhaustive()
    }
}

impl LunarLander {
    /// The discrete variant (4 actions), as `gym.make("LunarLander-v3")`.
    pub fn discrete() -> Self {
        Self::with_settings(false, SolverSettings::default()).expect("default settings are valid")
    }

    /// The continuous variant (2 actions in `[-1, 1]`), as `gym.make("LunarLander-v3", continuous=True)`.
    pub fn continuous() -> Self {
        Self::with_settings(true, SolverSettings::default()).expect("default settings are valid")
    }

    /// Either variant with the given solver settings, which are checked.
    pub fn with_settings(continuous: bool, settings: SolverSettings) -> Result<Self, EnvError> {
        settings.check()?;
        let action_space = if continuous {
            Space::Box {
                shape: vec![2],
                low: vec![-1.0; 2],
                high: vec![1.0; 2],
            }
        } else {
            Space::Discrete { n: 4 }
        };
        let pi2 = 2.0 * std::f32::consts::PI;
        Ok(LunarLander {
            continuous,
            settings,
            world: None,
            rng: SeededRng::seed_from_u64(0),
            replay: None,
            prev_shaping: 0.0,
            last_parts: None,
            t: 0,
            running: false,
            obs_space: Space::Box {
                shape: vec![8],
                low: vec![-2.5, -2.5, -10.0, -10.0, -pi2, -10.0, 0.0, 0.0],
                high: vec![2.5, 2.5, 10.0, 10.0, pi2, 10.0, 1.0, 1.0],
            },
            action_space,
        })
    }

    /// The solver settings in use.
    pub fn settings(&self) -> &SolverSettings {
        &self.settings
    }

    /// The terrain of the current episode (`None` before the first reset).
    pub fn terrain(&self) -> Option<&Terrain> {
        self.world.as_ref().map(|w| &w.terrain)
    }

    /// The lander's physical state (`None` before the first reset).
    pub fn lander_state(&self) -> Option<LanderState> {
        let w = self.world.as_ref()?;
        let lander = &w.sim.bodies[physics::LANDER];
        let p = lander.origin();
        let legs = physics::LEGS.map(|b| &w.sim.bodies[b]);
        Some(LanderState {
            position: [p.x, p.y],
            velocity: [lander.v.x, lander.v.y],
            angle: lander.a,
            angular_velocity: lander.w,
            leg_positions: legs.map(|l| {
                let o = l.origin();
                [o.x, o.y]
            }),
            leg_angles: legs.map(|l| l.a),
            leg_contact: w.leg_contact,
            game_over: w.game_over,
            asleep: w.asleep,
        })
    }

    /// The parts of the last step's reward (`None` before the first reset).
    pub fn last_reward_parts(&self) -> Option<RewardParts> {
        self.last_parts
    }
}

fn to_obs(state: &[f64; 8]) -> Observation {
    Observation::vector(state.iter().map(|&v| v as f32).collect())
}

impl LunarLander {
    /// Resets from the original's random draws instead of a seed, to compare this port with
    /// Gymnasium's from the same terrain, push and engine dispersions (`bench/fidelity/`).
    ///
    /// `draws` are the values of the original's successive `np_random.uniform` calls: the 12
    /// terrain heights in `[0, H/2)`, the 2 components of the initial force in `[-1000, 1000)`,
    /// then 2 engine dispersions in `[-1, 1)` for every physics step, the reset's own no-op step
    /// first. The following steps go on taking dispersions from `draws`; a step for which two
    /// are not left is an error. The next [`Env::reset`] goes back to seeded draws.
    pub fn reset_replaying(&mut self, draws: Vec<f64>) -> Result<Reset, EnvError> {
        const FIRST: usize = CHUNKS + 1 + 2 + 2;
        if draws.len() < FIRST {
            return Err(EnvError::Other(format!(
                "LunarLander replay: a reset needs at least {FIRST} draws (12 heights, 2 force components, 2 dispersions), got {}",
                draws.len()
            )));
        }
        for (i, &d) in draws.iter().enumerate() {
            let (what, lo, hi) = match i {
                0..=CHUNKS => ("terrain height", 0.0, H / 2.0),
                12 | 13 => ("initial force component", -INITIAL_RANDOM, INITIAL_RANDOM),
                _ => ("dispersion", -1.0, 1.0),
            };
            if !(lo..=hi).contains(&d) {
                return Err(EnvError::Other(format!(
                    "LunarLander replay: draw {i} ({what}) = {d} is outside [{lo}, {hi}]"
                )));
            }
        }
        self.replay = Some((draws, 0));
        Ok(self.reset_from_draws())
    }

    /// The next random value in `[lo, hi)`: replayed, or drawn from the seeded generator.
    fn draw(&mut self, lo: f64, hi: f64) -> f64 {
        match &mut self.replay {
            Some((draws, next)) => {
                *next += 1;
                draws[*next - 1]
            }
            None => self.rng.random_range(lo..hi),
        }
    }

    /// The body of a reset, once the draws' source is set.
    fn reset_from_draws(&mut self) -> Reset {
        let mut height = [0.0; CHUNKS + 1];
        for h in &mut height {
            *h = self.draw(0.0, H / 2.0);
        }
        let fx = self.draw(-INITIAL_RANDOM, INITIAL_RANDOM);
        let fy = self.draw(-INITIAL_RANDOM, INITIAL_RANDOM);
        // The original pushes the lander and returns the observation of an internal no-op
        // step (its reward is dropped but it sets the shaping baseline). The world is built as
        // Box2D leaves it after that step; the step's two dispersion draws are still taken.
        let world = self.build_world(Terrain::from_heights(height), [fx, fy]);
        self.draw(-1.0, 1.0);
        self.draw(-1.0, 1.0);
        let state = world.state();
        self.world = Some(world);
        self.prev_shaping = shaping(&state);
        self.last_parts = None;
        self.t = 0;
        self.running = true;
        Reset::new(to_obs(&state))
    }
}

impl Env for LunarLander {
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn render(&self) -> Option<il_core::Frame> {
        self.frame()
    }

    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        self.rng = SeededRng::seed_from_u64(seed);
        self.replay = None;
        Ok(self.reset_from_draws())
    }

    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        if !self.running {
            return Err(EnvError::NotRunning);
        }
        self.action_space.check_action(action)?;
        if let Some((draws, next)) = &self.replay
            && draws.len() < next + 2
        {
            return Err(EnvError::Other(format!(
                "LunarLander replay: step {} needs 2 more dispersion draws and {} are left of {}",
                self.t,
                draws.len() - next,
                draws.len()
            )));
        }
        let (state, m_power, s_power) = self.physics_step(action);
        let shaping_now = shaping(&state);
        let mut reward = shaping_now - self.prev_shaping - 0.30 * m_power - 0.03 * s_power;
        self.last_parts = Some(RewardParts {
            shaping: shaping_now,
            prev_shaping: self.prev_shaping,
            m_power,
            s_power,
        });
        self.prev_shaping = shaping_now;
        self.t += 1;
        let w = self.world.as_ref().expect("running implies a world");
        let mut terminated = false;
        let mut success = false;
        if w.game_over || state[0].abs() >= 1.0 {
            terminated = true;
            reward = -100.0;
        }
        if w.asleep {
            terminated = true;
            success = true;
            reward = 100.0;
        }
        let truncated = !terminated && self.t >= MAX_STEPS;
        self.running = !(terminated || truncated);
        Ok(Step::new(to_obs(&state), reward, terminated, truncated).with_success(success))
    }
}
