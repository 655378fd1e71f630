//! The rapier2d world of LunarLander: the bodies and joints of a reset, and one physics step with its engines, contacts and Box2D's sleep rule.

use il_core::Action;
use il_core::rand::RngExt;
use rapier2d::prelude::*;

use super::{
    CHUNKS, FPS, H, HELIPAD_Y, LEG_AWAY, LEG_DOWN, LEG_H, LEG_SPRING_TORQUE, LEG_W, LunarLander, MAIN_ENGINE_POWER,
    MAIN_ENGINE_Y_LOCATION, SCALE, SIDE_ENGINE_AWAY, SIDE_ENGINE_HEIGHT, SIDE_ENGINE_POWER, Terrain, W, World,
};

/// The lander hull, in pixels, as in the original.
pub(super) const LANDER_POLY: [(f64, f64); 6] = [
    (-14.0, 17.0),
    (-17.0, 0.0),
    (-17.0, -10.0),
    (17.0, -10.0),
    (17.0, 0.0),
    (14.0, 17.0),
];
/// Box2D's sleeping rules (`b2_timeToSleep`, `b2_linearSleepTolerance`, `b2_angularSleepTolerance`).
pub(super) const TIME_TO_SLEEP: f32 = 0.5;
const LINEAR_SLEEP_TOLERANCE: f32 = 0.01;
const ANGULAR_SLEEP_TOLERANCE: f32 = 2.0 / 180.0 * std::f32::consts::PI;

/// A velocity motor this stiff is rigid up to its torque limit, as Box2D's is.
const MOTOR_DAMPING: f32 = 1.0e6;
/// Over how many radians before its limit a leg's motor target fades to zero.
const LIMIT_FADE: f32 = 0.02;

const GROUND: Group = Group::GROUP_1;
const LANDER: Group = Group::GROUP_2;
const LEGS: Group = Group::GROUP_3;

impl LunarLander {
    pub(super) fn build_world(&self, terrain: Terrain) -> World {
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
    pub(super) fn physics_step(&mut self, action: &Action) -> ([f64; 8], f64, f64) {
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
pub(super) fn engine_powers(action: &Action) -> (f64, f64, f64) {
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
