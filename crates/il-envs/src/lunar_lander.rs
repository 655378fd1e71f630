//! LunarLander: Gymnasium's LunarLander-v3 ported onto rapier2d, discrete and continuous.
//!
//! The facts of the port (constants, terrain, bodies, engines, observation, reward, termination)
//! follow `shared/specs/lunar_lander.md`; the solver settings chosen toward Box2D's behaviour are
//! in [`SolverSettings`] and the crate README.

use il_core::rand::{RngExt, SeedableRng};
use il_core::{Action, Env, EnvError, Observation, Reset, SeededRng, Space, Step};
use rapier2d::prelude::*;

/// Physics steps per second (one physics step per env step).
pub const FPS: f64 = 50.0;
/// Pixels per metre of the original's viewport.
pub const SCALE: f64 = 30.0;
/// Main engine impulse scale.
pub const MAIN_ENGINE_POWER: f64 = 13.0;
/// Side engine impulse scale.
pub const SIDE_ENGINE_POWER: f64 = 0.6;
/// Bound of each component of the initial random force, in newtons.
pub const INITIAL_RANDOM: f64 = 1000.0;
/// Horizontal offset of the legs, in pixels.
pub const LEG_AWAY: f64 = 20.0;
/// Vertical offset of the legs' joints, in pixels.
pub const LEG_DOWN: f64 = 18.0;
/// Half-width of a leg, in pixels.
pub const LEG_W: f64 = 2.0;
/// Half-height of a leg, in pixels.
pub const LEG_H: f64 = 8.0;
/// Maximum torque of the leg motors.
pub const LEG_SPRING_TORQUE: f64 = 40.0;
/// Height of the side engines above the body origin, in pixels.
pub const SIDE_ENGINE_HEIGHT: f64 = 14.0;
/// Lateral offset of the side engines, in pixels.
pub const SIDE_ENGINE_AWAY: f64 = 12.0;
/// Depth of the main engine below the body origin, in pixels.
pub const MAIN_ENGINE_Y_LOCATION: f64 = 4.0;
/// Viewport width in pixels.
pub const VIEWPORT_W: f64 = 600.0;
/// Viewport height in pixels.
pub const VIEWPORT_H: f64 = 400.0;
/// World width in metres.
pub const W: f64 = VIEWPORT_W / SCALE;
/// World height in metres.
pub const H: f64 = VIEWPORT_H / SCALE;
/// Number of terrain chunks.
pub const CHUNKS: usize = 11;
/// Height of the helipad (before smoothing).
pub const HELIPAD_Y: f64 = H / 4.0;
/// Left end of the helipad.
pub const HELIPAD_X1: f64 = 8.0;
/// Right end of the helipad.
pub const HELIPAD_X2: f64 = 12.0;
/// Time limit in agent steps (the reset's internal step is not counted).
pub const MAX_STEPS: usize = 1000;
/// Return at or above which an episode counts as solved.
pub const REWARD_THRESHOLD: f64 = 200.0;

/// The lander hull, in pixels, as in the original.
const LANDER_POLY: [(f64, f64); 6] = [
    (-14.0, 17.0),
    (-17.0, 0.0),
    (-17.0, -10.0),
    (17.0, -10.0),
    (17.0, 0.0),
    (14.0, 17.0),
];
/// Box2D's sleeping rules (`b2_timeToSleep`, `b2_linearSleepTolerance`, `b2_angularSleepTolerance`).
const TIME_TO_SLEEP: f32 = 0.5;
const LINEAR_SLEEP_TOLERANCE: f32 = 0.01;
const ANGULAR_SLEEP_TOLERANCE: f32 = 2.0 / 180.0 * std::f32::consts::PI;

/// A velocity motor this stiff is rigid up to its torque limit, as Box2D's is.
const MOTOR_DAMPING: f32 = 1.0e6;
/// Over how many radians before its limit a leg's motor target fades to zero.
const LIMIT_FADE: f32 = 0.02;

const GROUND: Group = Group::GROUP_1;
const LANDER: Group = Group::GROUP_2;
const LEGS: Group = Group::GROUP_3;

/// Rapier solver settings, chosen to bring rapier's behaviour close to Box2D 2.3's as the
/// original uses it (see the crate README for why each value).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverSettings {
    /// Solver substeps per physics step (rapier's `num_solver_iterations`).
    pub substeps: usize,
    /// Projected Gauss-Seidel iterations inside each substep.
    pub pgs_iterations: usize,
    /// Natural frequency (Hz) of contacts against the static ground.
    pub contact_frequency: f32,
    /// Damping ratio of contacts against the static ground.
    pub contact_damping_ratio: f32,
    /// A leg or the hull counts as touching the ground when a contact point is closer than this
    /// (metres). Box2D counts a contact once the rounded skins overlap and rests
    /// `b2_linearSlop` = 0.005 deep; rapier rests at about zero depth, so the same margin is
    /// 0.005 above it.
    pub touch_margin: f32,
    /// Continuous collision against the ground (Box2D's `continuousPhysics`, on by default).
    pub ccd: bool,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            substeps: 4,
            pgs_iterations: 1,
            contact_frequency: 60.0,
            contact_damping_ratio: 1.0,
            touch_margin: 0.005,
            ccd: true,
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
        if self.substeps == 0 {
            return bad("substeps", self.substeps.to_string());
        }
        if self.pgs_iterations == 0 {
            return bad("pgs_iterations", self.pgs_iterations.to_string());
        }
        if !(self.contact_frequency.is_finite() && self.contact_frequency > 0.0) {
            return bad("contact_frequency", self.contact_frequency.to_string());
        }
        if !(self.contact_damping_ratio.is_finite() && self.contact_damping_ratio >= 0.0) {
            return bad("contact_damping_ratio", self.contact_damping_ratio.to_string());
        }
        if !(self.touch_margin.is_finite() && self.touch_margin >= 0.0) {
            return bad("touch_margin", self.touch_margin.to_string());
        }
        Ok(())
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
    /// Accumulated (unwrapped) body angle, radians.
    pub angle: f32,
    /// Angular velocity, radians per second.
    pub angular_velocity: f32,
    /// Body origins of the legs (`legs[0]` is on the +x side).
    pub leg_positions: [[f32; 2]; 2],
    /// Angles of the legs, radians (wrapped).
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
pub fn shaping(s: &[f64; 8]) -> f64 {
    -100.0 * (s[0] * s[0] + s[1] * s[1]).sqrt() - 100.0 * (s[2] * s[2] + s[3] * s[3]).sqrt() - 100.0 * s[4].abs()
        + 10.0 * s[6]
        + 10.0 * s[7]
}

struct World {
    physics: PhysicsWorld,
    lander: RigidBodyHandle,
    legs: [RigidBodyHandle; 2],
    joints: [MultibodyJointHandle; 2],
    lander_collider: ColliderHandle,
    leg_colliders: [ColliderHandle; 2],
    terrain: Terrain,
    /// Box2D's per-body sleep timers: lander, leg 0, leg 1.
    sleep_time: [f32; 3],
    angle: f32,
    prev_wrapped_angle: f32,
    leg_contact: [bool; 2],
    game_over: bool,
}

/// LunarLander-v3 on rapier2d. Observation: 8 values (see the crate README); actions: 4 discrete
/// (nothing, left engine, main engine, right engine) or 2 continuous in `[-1, 1]`.
///
/// The episode terminates on a crash (`-100`), on leaving the screen sideways (`-100`) or when
/// the lander comes to rest (`+100`, a success), and is truncated after [`MAX_STEPS`] steps.
pub struct LunarLander {
    continuous: bool,
    settings: SolverSettings,
    world: Option<World>,
    rng: SeededRng,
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
        let b = &w.physics.bodies;
        let lander = &b[w.lander];
        let v = lander.linvel();
        let p = lander.translation();
        let leg = |i: usize| {
            let t = b[w.legs[i]].translation();
            [t.x, t.y]
        };
        Some(LanderState {
            position: [p.x, p.y],
            velocity: [v.x, v.y],
            angle: w.angle,
            angular_velocity: lander.angvel(),
            leg_positions: [leg(0), leg(1)],
            leg_angles: [b[w.legs[0]].rotation().angle(), b[w.legs[1]].rotation().angle()],
            leg_contact: w.leg_contact,
            game_over: w.game_over,
            asleep: w.sleep_time.iter().all(|&s| s >= TIME_TO_SLEEP),
        })
    }

    /// The parts of the last step's reward (`None` before the first reset).
    pub fn last_reward_parts(&self) -> Option<RewardParts> {
        self.last_parts
    }

    fn build_world(&self, terrain: Terrain) -> World {
        let s = &self.settings;
        let mut physics = PhysicsWorld {
            gravity: Vector::new(0.0, -10.0),
            ..PhysicsWorld::default()
        };
        let p = &mut physics.integration_parameters;
        p.dt = (1.0 / FPS) as f32;
        p.num_solver_iterations = s.substeps;
        p.num_internal_pgs_iterations = s.pgs_iterations;
        let softness = SpringCoefficients::new(s.contact_frequency, s.contact_damping_ratio);
        p.static_contact_softness = softness;
        p.contact_softness = softness;
        p.max_ccd_substeps = usize::from(s.ccd);
        // Recycled contacts keep distances up to 5 cm stale, which would blur the leg flags.
        p.contact_recycling = false;

        let ground_groups = InteractionGroups::new(GROUND, LANDER | LEGS, InteractionTestMode::And);
        let ground = physics.insert_body(RigidBodyBuilder::fixed());
        let bottom = ColliderBuilder::segment(Vector::new(0.0, 0.0), Vector::new(W as f32, 0.0))
            .friction(0.2)
            .friction_combine_rule(CoefficientCombineRule::GeometricMean)
            .collision_groups(ground_groups);
        physics.insert_collider(bottom, Some(ground));
        let vertices = (0..CHUNKS)
            .map(|i| Vector::new(terrain.chunk_x[i] as f32, terrain.smooth_y[i] as f32))
            .collect();
        let surface = ColliderBuilder::polyline(vertices, None)
            .friction(0.1)
            .friction_combine_rule(CoefficientCombineRule::GeometricMean)
            .collision_groups(ground_groups);
        physics.insert_collider(surface, Some(ground));

        let (x0, y0) = ((W / 2.0) as f32, H as f32);
        let hull: Vec<Vector> = LANDER_POLY
            .iter()
            .map(|&(x, y)| Vector::new((x / SCALE) as f32, (y / SCALE) as f32))
            .collect();
        let lander_body = RigidBodyBuilder::dynamic()
            .translation(Vector::new(x0, y0))
            .can_sleep(false)
            .ccd_enabled(false);
        let lander_collider = ColliderBuilder::convex_hull(&hull)
            .expect("the lander hull is convex")
            .density(5.0)
            .friction(0.1)
            .restitution(0.0)
            .friction_combine_rule(CoefficientCombineRule::GeometricMean)
            .collision_groups(InteractionGroups::new(LANDER, GROUND, InteractionTestMode::And));
        let (lander, lander_collider) = physics.insert(lander_body, lander_collider);

        let mut legs = [lander; 2];
        let mut leg_colliders = [lander_collider; 2];
        let mut joints = [None; 2];
        for (k, i) in [-1.0f64, 1.0].into_iter().enumerate() {
            let body = RigidBodyBuilder::dynamic()
                .translation(Vector::new((W / 2.0 - i * LEG_AWAY / SCALE) as f32, y0))
                .rotation((i * 0.05) as f32)
                .can_sleep(false);
            // Box2D's default friction 0.2, as the original sets none for the legs.
            let collider = ColliderBuilder::cuboid((LEG_W / SCALE) as f32, (LEG_H / SCALE) as f32)
                .density(1.0)
                .friction(0.2)
                .restitution(0.0)
                .friction_combine_rule(CoefficientCombineRule::GeometricMean)
                .collision_groups(InteractionGroups::new(LEGS, GROUND, InteractionTestMode::And));
            let (leg, leg_collider) = physics.insert(body, collider);
            let limits = if i < 0.0 { [0.4, 0.9] } else { [-0.9, -0.4] };
            let joint = RevoluteJointBuilder::new()
                .local_anchor1(Vector::new(0.0, 0.0))
                .local_anchor2(Vector::new((i * LEG_AWAY / SCALE) as f32, (LEG_DOWN / SCALE) as f32))
                .contacts_enabled(false)
                .motor_model(MotorModel::ForceBased)
                .motor_velocity((0.3 * i) as f32, MOTOR_DAMPING)
                .motor_max_force(LEG_SPRING_TORQUE as f32)
                .limits(limits);
            let joint = physics
                .multibody_joints
                .insert(lander, leg, joint, true)
                .expect("a leg joins the lander's multibody once");
            joints[k] = Some(joint);
            legs[k] = leg;
            leg_colliders[k] = leg_collider;
        }
        World {
            physics,
            lander,
            legs,
            joints: joints.map(|j| j.expect("both legs are jointed")),
            lander_collider,
            leg_colliders,
            terrain,
            sleep_time: [0.0; 3],
            angle: 0.0,
            prev_wrapped_angle: 0.0,
            leg_contact: [false; 2],
            game_over: false,
        }
    }

    /// Fires the engines for `action`, steps the world once and returns (state, m_power, s_power).
    fn physics_step(&mut self, action: &Action) -> ([f64; 8], f64, f64) {
        let (m_power, s_power, direction) = engine_powers(action);
        let d0 = self.rng.random_range(-1.0..1.0) / SCALE;
        let d1 = self.rng.random_range(-1.0..1.0) / SCALE;
        let margin = self.settings.touch_margin;
        let w = self.world.as_mut().expect("physics_step after reset");
        {
            let lander = &mut w.physics.bodies[w.lander];
            let angle = f64::from(w.angle);
            let tip = (angle.sin(), angle.cos());
            let side = (-tip.1, tip.0);
            let p = lander.translation();
            let (px, py) = (f64::from(p.x), f64::from(p.y));
            if m_power > 0.0 {
                let ox = tip.0 * (MAIN_ENGINE_Y_LOCATION / SCALE + 2.0 * d0) + side.0 * d1;
                let oy = -tip.1 * (MAIN_ENGINE_Y_LOCATION / SCALE + 2.0 * d0) - side.1 * d1;
                let impulse = Vector::new(
                    (-ox * MAIN_ENGINE_POWER * m_power) as f32,
                    (-oy * MAIN_ENGINE_POWER * m_power) as f32,
                );
                lander.add_force_at_point(
                    impulse * FPS as f32,
                    Vector::new((px + ox) as f32, (py + oy) as f32),
                    true,
                );
            }
            if s_power > 0.0 {
                let ox = tip.0 * d0 + side.0 * (3.0 * d1 + direction * SIDE_ENGINE_AWAY / SCALE);
                let oy = -tip.1 * d0 - side.1 * (3.0 * d1 + direction * SIDE_ENGINE_AWAY / SCALE);
                let impulse = Vector::new(
                    (-ox * SIDE_ENGINE_POWER * s_power) as f32,
                    (-oy * SIDE_ENGINE_POWER * s_power) as f32,
                );
                // The 17 (not SIDE_ENGINE_AWAY) is in the original.
                let at = Vector::new(
                    (px + ox - tip.0 * 17.0 / SCALE) as f32,
                    (py + oy + tip.1 * SIDE_ENGINE_HEIGHT / SCALE) as f32,
                );
                lander.add_force_at_point(impulse * FPS as f32, at, true);
            }
        }
        set_leg_motors(w);
        let handles = [w.lander, w.legs[0], w.legs[1]];
        let before = handles.map(|h| {
            let b = &w.physics.bodies[h];
            (b.center_of_mass(), b.rotation().angle())
        });
        w.physics.step();
        let lander = &mut w.physics.bodies[w.lander];
        lander.reset_forces(false);
        lander.reset_torques(false);

        // Contacts as Box2D's listener sees them: computed at the start of the step.
        let touching = |narrow: &NarrowPhase, c: ColliderHandle| {
            narrow.contact_pairs_with(c).any(|pair| {
                pair.manifolds()
                    .iter()
                    .any(|m| m.points.iter().any(|p| p.dist <= margin))
            })
        };
        let np = &w.physics.narrow_phase;
        if touching(np, w.lander_collider) {
            w.game_over = true;
        }
        w.leg_contact = [touching(np, w.leg_colliders[0]), touching(np, w.leg_colliders[1])];

        let bodies = &w.physics.bodies;
        let dt = (1.0 / FPS) as f32;
        // Box2D's sleep rule, on the motion each body made this step. The reported velocities
        // of bodies resting in a multibody carry a phantom part that never moves them (see
        // `set_leg_motors`), so the displacement rate stands in for them, as rapier's own
        // sleeping does.
        for ((timer, h), (com0, angle0)) in w.sleep_time.iter_mut().zip(handles).zip(before) {
            let b = &bodies[h];
            let lin = (b.center_of_mass() - com0).length() / dt;
            let ang = wrap_angle(b.rotation().angle() - angle0).abs() / dt;
            let still = lin <= LINEAR_SLEEP_TOLERANCE && ang <= ANGULAR_SLEEP_TOLERANCE;
            *timer = if still { *timer + dt } else { 0.0 };
        }
        // Box2D keeps the body angle unwrapped; rapier's rotation is a unit complex number.
        let lander = &bodies[w.lander];
        let wrapped = lander.rotation().angle();
        let delta = wrap_angle(wrapped - w.prev_wrapped_angle);
        w.angle += delta;
        w.prev_wrapped_angle = wrapped;

        let p = lander.translation();
        let v = lander.linvel();
        let state = [
            (f64::from(p.x) - W / 2.0) / (W / 2.0),
            (f64::from(p.y) - (HELIPAD_Y + LEG_DOWN / SCALE)) / (H / 2.0),
            f64::from(v.x) * (W / 2.0) / FPS,
            f64::from(v.y) * (H / 2.0) / FPS,
            f64::from(w.angle),
            20.0 * f64::from(lander.angvel()) / FPS,
            if w.leg_contact[0] { 1.0 } else { 0.0 },
            if w.leg_contact[1] { 1.0 } else { 0.0 },
        ];
        (state, m_power, s_power)
    }
}

/// `a` wrapped into `[-pi, pi]`.
fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::PI;
    if a > PI {
        a - 2.0 * PI
    } else if a < -PI {
        a + 2.0 * PI
    } else {
        a
    }
}

/// Leg `k`'s motor target: Box2D's `0.3 i` toward the limit, or zero once the joint sits at the
/// limit. Rapier's multibody limits act on positions only, so a motor driving into its limit
/// leaves a phantom joint velocity that the contacts turn into a lander that never comes to
/// rest; Box2D's limit row cancels that velocity, which a zero target reproduces.
fn set_leg_motors(w: &mut World) {
    let lander_angle = w.physics.bodies[w.lander].rotation().angle();
    for (k, i) in [-1.0f32, 1.0].into_iter().enumerate() {
        let leg_angle = w.physics.bodies[w.legs[k]].rotation().angle();
        let rel = wrap_angle(leg_angle - lander_angle);
        // Distance to the closing limit: 0.4 for i = -1 (the angle falls toward it), -0.4 for
        // i = +1. The target fades to zero over the last LIMIT_FADE radians, so the leg settles
        // on its limit instead of chattering against it.
        let gap = if i < 0.0 { rel - 0.4 } else { -0.4 - rel };
        let target = 0.3 * i * (gap / LIMIT_FADE).clamp(0.0, 1.0);
        if let Some((multibody, link)) = w.physics.multibody_joints.get_mut(w.joints[k])
            && let Some(link) = multibody.link_mut(link)
        {
            link.joint
                .data
                .set_motor_velocity(JointAxis::AngX, target, MOTOR_DAMPING);
        }
    }
}

/// Main power, side power and side direction of an (already checked) action.
fn engine_powers(action: &Action) -> (f64, f64, f64) {
    match action {
        Action::Discrete(2) => (1.0, 0.0, 0.0),
        Action::Discrete(a @ (1 | 3)) => (0.0, 1.0, *a as f64 - 2.0),
        Action::Discrete(_) => (0.0, 0.0, 0.0),
        Action::Continuous(a) => {
            let (a0, a1) = (f64::from(a[0]).clamp(-1.0, 1.0), f64::from(a[1]).clamp(-1.0, 1.0));
            let m = if a0 > 0.0 {
                (a0.clamp(0.0, 1.0) + 1.0) * 0.5
            } else {
                0.0
            };
            let (s, dir) = if a1.abs() > 0.5 {
                (a1.abs().clamp(0.5, 1.0), a1.signum())
            } else {
                (0.0, 0.0)
            };
            (m, s, dir)
        }
    }
}

fn to_obs(state: &[f64; 8]) -> Observation {
    Observation::vector(state.iter().map(|&v| v as f32).collect())
}

impl Env for LunarLander {
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        self.rng = SeededRng::seed_from_u64(seed);
        let mut height = [0.0; CHUNKS + 1];
        for h in &mut height {
            *h = self.rng.random_range(0.0..H / 2.0);
        }
        let mut world = self.build_world(Terrain::from_heights(height));
        let fx = self.rng.random_range(-INITIAL_RANDOM..INITIAL_RANDOM);
        let fy = self.rng.random_range(-INITIAL_RANDOM..INITIAL_RANDOM);
        world.physics.bodies[world.lander].add_force(Vector::new(fx as f32, fy as f32), true);
        self.world = Some(world);
        // The original returns the observation of an internal no-op step; its reward is dropped
        // but it sets the shaping baseline.
        let noop = if self.continuous {
            Action::Continuous(vec![0.0, 0.0])
        } else {
            Action::Discrete(0)
        };
        let (state, _, _) = self.physics_step(&noop);
        self.prev_shaping = shaping(&state);
        self.last_parts = None;
        self.t = 0;
        self.running = true;
        Ok(Reset::new(to_obs(&state)))
    }

    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        if !self.running {
            return Err(EnvError::NotRunning);
        }
        self.action_space.check_action(action)?;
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
        if w.sleep_time.iter().all(|&s| s >= TIME_TO_SLEEP) {
            terminated = true;
            success = true;
            reward = 100.0;
        }
        let truncated = !terminated && self.t >= MAX_STEPS;
        self.running = !(terminated || truncated);
        Ok(Step::new(to_obs(&state), reward, terminated, truncated).with_success(success))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(env: &mut LunarLander, seed: u64, actions: impl IntoIterator<Item = Action>) -> Vec<Step> {
        env.reset(seed).unwrap();
        let mut out = vec![];
        for a in actions {
            let step = env.step(&a).unwrap();
            let done = step.done();
            out.push(step);
            if done {
                break;
            }
        }
        out
    }

    #[test]
    fn the_terrain_wraps_around_and_flattens_the_pad() {
        let mut height = [0.0; CHUNKS + 1];
        for (i, h) in height.iter_mut().enumerate() {
            *h = 0.1 * i as f64;
        }
        let t = Terrain::from_heights(height);
        // Index -1 is the last raw height, as in Python.
        assert!((t.smooth_y[0] - 0.33 * (1.1 + 0.0 + 0.1)).abs() < 1e-12);
        for i in 4..=6 {
            assert!(
                (t.smooth_y[i] - 0.99 * HELIPAD_Y).abs() < 1e-12,
                "chunk {i}: {}",
                t.smooth_y[i]
            );
        }
        assert_eq!(t.chunk_x[4], HELIPAD_X1);
        assert_eq!(t.chunk_x[6], HELIPAD_X2);
        assert_eq!(t.chunk_x[CHUNKS - 1], W);
    }

    #[test]
    fn the_bodies_have_the_originals_mass() {
        let mut env = LunarLander::discrete();
        env.reset(0).unwrap();
        let w = env.world.as_ref().unwrap();
        let lander = &w.physics.bodies[w.lander];
        assert!((lander.mass() - 4.8167).abs() < 1e-3, "lander mass {}", lander.mass());
        assert!((lander.local_center_of_mass().y - 0.1013).abs() < 1e-3);
        let leg = &w.physics.bodies[w.legs[0]];
        assert!((leg.mass() - 0.0711).abs() < 1e-3, "leg mass {}", leg.mass());
    }

    #[test]
    fn a_lander_left_alone_falls_and_crashes() {
        for seed in 0..5 {
            let mut env = LunarLander::discrete();
            let steps = run(&mut env, seed, std::iter::repeat_n(Action::Discrete(0), MAX_STEPS));
            let last = steps.last().unwrap();
            assert!(last.terminated && !last.truncated, "seed {seed}");
            assert_eq!(last.reward, -100.0);
            assert_eq!(last.success, Some(false));
            assert!(steps.len() < 200, "seed {seed}: fell for {} steps", steps.len());
            let state = env.lander_state().unwrap();
            assert!(state.game_over || state.position[0] <= 0.0 || state.position[0] >= W as f32);
            // It fell: far below its start, and faster and faster until the ground.
            assert!(state.position[1] < 6.0, "seed {seed}: y {}", state.position[1]);
            let vy: Vec<f32> = steps[..20].iter().map(|s| s.obs.to_vec()[3]).collect();
            assert!(vy.windows(2).all(|w| w[1] < w[0]), "seed {seed}: {vy:?}");
        }
    }

    #[test]
    fn the_main_engine_pushes_along_the_bodys_up_axis() {
        let tilt = || std::iter::repeat_n(Action::Discrete(1), 25);
        let mut checked = 0;
        for seed in 0..10 {
            let mut env = LunarLander::discrete();
            let a = run(&mut env, seed, tilt().chain([Action::Discrete(2)]));
            let va = env.lander_state().unwrap();
            let b = run(&mut env, seed, tilt().chain([Action::Discrete(0)]));
            let vb = env.lander_state().unwrap();
            if a.len() < 26 || b.len() < 26 || a[24].obs.to_vec()[6] + a[24].obs.to_vec()[7] > 0.0 {
                continue;
            }
            let angle = vb.angle;
            assert!(
                angle.abs() > 0.1,
                "seed {seed}: the side engine did not tilt the lander ({angle})"
            );
            let dv = [va.velocity[0] - vb.velocity[0], va.velocity[1] - vb.velocity[1]];
            let up = [-angle.sin(), angle.cos()];
            let along = dv[0] * up[0] + dv[1] * up[1];
            let across = dv[0] * up[1] - dv[1] * up[0];
            // 13 * (4/30 + 2 d0) with |d0| <= 1/30, over the lander and its legs (4.96 kg).
            assert!(along > 0.15 && along < 0.6, "seed {seed}: along {along}");
            // The dispersion tilts the jet by at most atan((1/30) / (2/30)).
            assert!(
                across.abs() <= 0.5 * along + 1e-3,
                "seed {seed}: across {across} along {along}"
            );
            checked += 1;
        }
        assert!(checked >= 5, "only {checked} seeds checked");
    }

    #[test]
    fn rewards_are_the_shaping_differences_minus_fuel() {
        let obs_shaping = |o: &Observation| {
            let v: Vec<f64> = o.to_vec().into_iter().map(f64::from).collect();
            shaping(&v.try_into().unwrap())
        };
        let mut rng = SeededRng::seed_from_u64(9);
        for (seed, continuous) in [(1, false), (2, false), (3, true)] {
            let mut env = if continuous {
                LunarLander::continuous()
            } else {
                LunarLander::discrete()
            };
            let mut prev = obs_shaping(&env.reset(seed).unwrap().obs);
            for _ in 0..MAX_STEPS {
                let a = if continuous {
                    Action::Continuous(vec![rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)])
                } else {
                    Action::Discrete(rng.random_range(0..4))
                };
                let (m, s, _) = engine_powers(&a);
                let step = env.step(&a).unwrap();
                let parts = env.last_reward_parts().unwrap();
                assert_eq!(parts.m_power, m);
                assert_eq!(parts.s_power, s);
                if step.terminated {
                    assert!(step.reward == -100.0 || step.reward == 100.0, "{}", step.reward);
                    break;
                }
                let now = obs_shaping(&step.obs);
                let want = now - prev - 0.3 * m - 0.03 * s;
                assert!((step.reward - want).abs() < 2e-3, "reward {} vs {want}", step.reward);
                assert!((parts.shaping - now).abs() < 2e-3 && (parts.prev_shaping - prev).abs() < 2e-3);
                prev = now;
                if step.truncated {
                    break;
                }
            }
        }
    }

    #[test]
    fn the_continuous_throttle_maps_like_the_original() {
        assert_eq!(engine_powers(&Action::Continuous(vec![0.0, 0.0])), (0.0, 0.0, 0.0));
        assert_eq!(engine_powers(&Action::Continuous(vec![0.5, 0.5])), (0.75, 0.0, 0.0));
        assert_eq!(engine_powers(&Action::Continuous(vec![1.0, -0.75])), (1.0, 0.75, -1.0));
        assert_eq!(engine_powers(&Action::Continuous(vec![-1.0, 1.0])), (0.0, 1.0, 1.0));
        assert_eq!(engine_powers(&Action::Discrete(1)), (0.0, 1.0, -1.0));
        assert_eq!(engine_powers(&Action::Discrete(3)), (0.0, 1.0, 1.0));
    }

    #[test]
    fn bad_settings_and_actions_are_errors() {
        let err = LunarLander::with_settings(
            false,
            SolverSettings {
                substeps: 0,
                ..SolverSettings::default()
            },
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("`substeps` = 0"), "{err}");
        let bad = SolverSettings {
            contact_frequency: f32::NAN,
            ..SolverSettings::default()
        };
        assert!(
            LunarLander::with_settings(true, bad)
                .unwrap_err()
                .to_string()
                .contains("contact_frequency")
        );
        let mut env = LunarLander::discrete();
        assert!(matches!(env.step(&Action::Discrete(0)), Err(EnvError::NotRunning)));
        env.reset(0).unwrap();
        assert!(env.step(&Action::Discrete(4)).unwrap_err().to_string().contains("0..4"));
        assert!(env.step(&Action::Continuous(vec![0.0, 0.0])).is_err());
    }

    /// FNV-1a over the bits of every observation and reward.
    fn trajectory_hash(continuous: bool) -> u64 {
        let mut hash = 0xcbf2_9ce4_8422_2325u64;
        let mut eat = |bits: u64| {
            for b in bits.to_le_bytes() {
                hash = (hash ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        let mut env = if continuous {
            LunarLander::continuous()
        } else {
            LunarLander::discrete()
        };
        for seed in 0..3u64 {
            for v in env.reset(seed).unwrap().obs.to_vec() {
                eat(u64::from(v.to_bits()));
            }
            for t in 0..MAX_STEPS as u64 {
                let k = (t * 7 + seed) % 4;
                let a = if continuous {
                    Action::Continuous(vec![k as f32 / 3.0, 1.0 - 2.0 * ((t / 5) % 2) as f32])
                } else {
                    Action::Discrete(k as usize)
                };
                let step = env.step(&a).unwrap();
                for v in step.obs.to_vec() {
                    eat(u64::from(v.to_bits()));
                }
                eat(step.reward.to_bits());
                if step.done() {
                    break;
                }
            }
        }
        hash
    }

    #[test]
    fn the_same_seed_gives_a_bit_identical_trajectory() {
        const GOLDEN: [u64; 2] = [0xd65e_4a65_aed3_bda9, 0xfae4_0c11_6219_0f3d];
        let got = [trajectory_hash(false), trajectory_hash(true)];
        assert_eq!(got, [trajectory_hash(false), trajectory_hash(true)], "two runs differ");
        assert_eq!(
            got, GOLDEN,
            "the LunarLander trajectories changed (new hashes {got:#x?}); if the change is intended, \
             set GOLDEN in crates/il-envs/src/lunar_lander.rs to the new hashes"
        );
    }
}
