//! The rapier2d world of LunarLander: the bodies and joints of a reset, and one physics step with its engines, contacts and Box2D's sleep rule.

use il_core::Action;
use rapier2d::prelude::*;

use super::contacts::{Bounds, EDGES, LegContacts};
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

/// Box2D's `b2_polygonRadius`: the skin around every polygon and edge.
const POLYGON_RADIUS: f32 = 0.01;

const GROUND: Group = Group::GROUP_1;
const LANDER: Group = Group::GROUP_2;
const LEGS: Group = Group::GROUP_3;

impl LunarLander {
    /// The world as Box2D leaves it after the original's reset step, for the terrain and the
    /// initial push `force` (see [`ResetState`]).
    pub(super) fn build_world(&self, terrain: Terrain, force: [f64; 2]) -> World {
        let start = ResetState::after_push(force);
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
        let bottom = physics.insert_collider(bottom, Some(ground));
        let vertices = (0..CHUNKS)
            .map(|i| Vector::new(terrain.chunk_x[i] as f32, terrain.smooth_y[i] as f32))
            .collect();
        let surface = ColliderBuilder::polyline(vertices, None)
            .friction(0.1)
            .friction_combine_rule(CoefficientCombineRule::GeometricMean)
            .collision_groups(ground_groups);
        let surface = physics.insert_collider(surface, Some(ground));
        // The edges' AABBs with Box2D's skin, in the order the original creates their fixtures.
        let mut edges = [Bounds::of_segment([0.0, 0.0], [W as f32, 0.0], POLYGON_RADIUS); EDGES];
        for (i, edge) in edges.iter_mut().enumerate().skip(1) {
            let a = [terrain.chunk_x[i - 1] as f32, terrain.smooth_y[i - 1] as f32];
            let b = [terrain.chunk_x[i] as f32, terrain.smooth_y[i] as f32];
            *edge = Bounds::of_segment(a, b, POLYGON_RADIUS);
        }

        let hull: Vec<Vector> = LANDER_POLY
            .iter()
            .map(|&(x, y)| Vector::new((x / SCALE) as f32, (y / SCALE) as f32))
            .collect();
        // Rapier turns a multibody's root about the root's origin, not its centre of mass
        // (a spinning lander's whole centre of mass wobbled by 0.1 m). So the lander's body
        // frame sits at its centre of mass, the hull drawn around it, and the original's
        // origin, from which the observation and the engines are measured, is `lander_com`
        // below it in body coordinates.
        let lander_com = ColliderBuilder::convex_hull(&hull)
            .expect("the lander hull is convex")
            .density(5.0)
            .build()
            .mass_properties()
            .local_com;
        let hull: Vec<Vector> = hull.iter().map(|&v| v - lander_com).collect();
        let origin = Vector::new(start.origin[0], start.origin[1]);
        let lander_body = RigidBodyBuilder::dynamic()
            .translation(origin + Rotation::new(start.angle) * lander_com)
            .rotation(start.angle)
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
            // The original creates each leg at angle `0.05 i` with its joint 0.63 m apart;
            // Box2D's position solver closes that gap during the reset's step. The leg is made
            // where Box2D leaves it (`start`); the joint's frame on the lander is turned by that
            // angle, so its coordinate starts at 0 there and the limits are shifted by it.
            let rel = start.leg_angles[k];
            let anchor2 = Vector::new((i * LEG_AWAY / SCALE) as f32, (LEG_DOWN / SCALE) as f32);
            let body = RigidBodyBuilder::dynamic()
                .translation(origin - Rotation::new(start.angle + rel) * anchor2)
                .rotation(start.angle + rel)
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
            let mut joint: GenericJoint = RevoluteJointBuilder::new()
                .local_anchor2(anchor2)
                .contacts_enabled(false)
                .motor_model(MotorModel::ForceBased)
                .motor_velocity((0.3 * i) as f32, MOTOR_DAMPING)
                .motor_max_force(LEG_SPRING_TORQUE as f32)
                .limits(limits.map(|l| l - rel))
                .build()
                .into();
            joint.set_local_frame1(Pose::new(-lander_com, rel));
            let joint = physics
                .multibody_joints
                .insert(lander, leg, joint, true)
                .expect("a leg joins the lander's multibody once");
            joints[k] = Some(joint);
            legs[k] = leg;
            leg_colliders[k] = leg_collider;
        }
        let (multibody, _) = physics
            .multibody_joints
            .get_mut(joints[0].expect("both legs are jointed"))
            .expect("the legs' joints make one multibody");
        // Rapier damps every angular degree of freedom of a multibody by default (0.1); Box2D
        // damps none of the original's bodies or joints.
        multibody.damping_mut().fill(0.0);
        // The velocities Box2D leaves: the root's (of its frame, the centre of mass) and the
        // legs' joints at rest.
        let mut v = multibody.generalized_velocity_mut();
        v.fill(0.0);
        v[0] = start.linvel[0];
        v[1] = start.linvel[1];
        v[2] = start.angvel;
        // The lander's angle goes into the root's angle coordinate too: rapier's 2D free joint
        // takes a root body's rotation without it, and its first integration would undo the
        // rotation.
        let mut turn = vec![0.0; multibody.ndofs()];
        turn[2] = start.angle;
        multibody.apply_displacements(&turn);
        // The link poses and body Jacobians the first observation reads.
        multibody.forward_kinematics(&physics.bodies, true);
        multibody.update_rigid_bodies(&mut physics.bodies, true);
        let leg_bounds = leg_colliders.map(|c| leg_bounds(&physics, c));
        World {
            lander,
            lander_com,
            legs,
            joints: joints.map(|j| j.expect("both legs are jointed")),
            lander_collider,
            leg_colliders,
            ground_colliders: [bottom, surface],
            leg_contacts: leg_bounds.map(|(tight, _)| LegContacts::new(tight, edges)),
            leg_bounds,
            steps: 0,
            physics,
            terrain,
            sleep_time: [0.0; 3],
            angle: start.angle,
            prev_wrapped_angle: start.angle,
            leg_contact: [false; 2],
            game_over: false,
        }
    }

    /// Fires the engines for `action`, steps the world once and returns (state, m_power, s_power).
    pub(super) fn physics_step(&mut self, action: &Action) -> ([f64; 8], f64, f64) {
        let (m_power, s_power, direction) = engine_powers(action);
        let d0 = self.draw(-1.0, 1.0) / SCALE;
        let d1 = self.draw(-1.0, 1.0) / SCALE;
        let margin = self.settings.touch_margin;
        let w = self.world.as_mut().expect("physics_step after reset");
        {
            let p = w.lander_origin();
            let lander = &mut w.physics.bodies[w.lander];
            let angle = f64::from(w.angle);
            let tip = (angle.sin(), angle.cos());
            let side = (-tip.1, tip.0);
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
        // The legs' last moves, as the broad phase saw them at the end of the previous step.
        let moves = [0, 1].map(|k| {
            let (tight, origin) = leg_bounds(&w.physics, w.leg_colliders[k]);
            let (tight0, origin0) = std::mem::replace(&mut w.leg_bounds[k], (tight, origin));
            (tight0.union(&tight), [origin[0] - origin0[0], origin[1] - origin0[1]])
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
        for (k, (swept, displacement)) in moves.into_iter().enumerate() {
            let mut edges = [false; EDGES];
            let leg = w.leg_colliders[k];
            for pair in np.contact_pairs_with(leg) {
                for m in pair.manifolds() {
                    let (ground, subshape) = if pair.collider1 == leg {
                        (pair.collider2, m.subshape2)
                    } else {
                        (pair.collider1, m.subshape1)
                    };
                    // The bottom edge is edge 0, the terrain's segments 1 to 10.
                    let edge = if ground == w.ground_colliders[0] {
                        0
                    } else {
                        subshape as usize + 1
                    };
                    if edge < EDGES && m.points.iter().any(|p| p.dist <= margin) {
                        edges[edge] = true;
                    }
                }
            }
            w.leg_contact[k] = w.leg_contacts[k].step(swept, displacement, edges, w.steps);
        }
        w.steps += 1;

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
        (w.state(), m_power, s_power)
    }
}

impl World {
    /// The original's 8 state values (before they become the f32 observation).
    pub(super) fn state(&self) -> [f64; 8] {
        let p = self.lander_origin();
        let (v, angvel) = self.lander_velocity();
        [
            (f64::from(p.x) - W / 2.0) / (W / 2.0),
            (f64::from(p.y) - (HELIPAD_Y + LEG_DOWN / SCALE)) / (H / 2.0),
            f64::from(v.x) * (W / 2.0) / FPS,
            f64::from(v.y) * (H / 2.0) / FPS,
            f64::from(self.angle),
            20.0 * f64::from(angvel) / FPS,
            if self.leg_contact[0] { 1.0 } else { 0.0 },
            if self.leg_contact[1] { 1.0 } else { 0.0 },
        ]
    }
}

/// The state Box2D 2.3 leaves the original's bodies in after the reset's step, which applies
/// the initial push to the lander while the position solver pulls the legs, created 0.63 m from
/// their joints, into place. It is exactly affine in the push (Box2D's solver is, in this one
/// configuration): the coefficients are fitted to Gymnasium 1.4 over seeds 0 to 299 by
/// `bench/fidelity/reset_fit.py`, largest residual 2e-5. The lander's origin, angle and
/// velocities, and the legs' angles from the lander (their joints at rest): rapier steps from
/// here, so the first observation and the shaping baseline are the original's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct ResetState {
    /// The lander's body origin, metres.
    pub origin: [f32; 2],
    /// The lander's angle, radians.
    pub angle: f32,
    /// The lander's centre-of-mass velocity, metres per second.
    pub linvel: [f32; 2],
    /// The lander's angular velocity, radians per second.
    pub angvel: f32,
    /// Each leg's angle from the lander (`legs[0]`, on the +x side, first).
    pub leg_angles: [f32; 2],
}

impl ResetState {
    pub fn after_push([fx, fy]: [f64; 2]) -> Self {
        let f = |x: f64| x as f32;
        ResetState {
            origin: [
                f(W / 2.0 + 7.982_685e-5 * fx + 1.6e-6),
                f(H + 8.066_316e-5 * fy + 2.135_585e-3),
            ],
            angle: f(-9.249_938e-6 * fx + 6.610_48e-6),
            linvel: [f(4.042_799e-3 * fx), f(4.033_161e-3 * fy - 0.2)],
            angvel: f(-4.578_771e-4 * fx),
            leg_angles: [f(0.491_877_7 - 2.746_418e-6 * fx), f(-0.492_151_7 - 2.750_187e-6 * fx)],
        }
    }
}

/// A leg's AABB with Box2D's polygon skin, and its origin.
fn leg_bounds(physics: &PhysicsWorld, leg: ColliderHandle) -> (Bounds, [f32; 2]) {
    let c = &physics.colliders[leg];
    let aabb = c.compute_aabb();
    let p = c.translation();
    let bounds = Bounds {
        lo: [aabb.mins.x - POLYGON_RADIUS, aabb.mins.y - POLYGON_RADIUS],
        hi: [aabb.maxs.x + POLYGON_RADIUS, aabb.maxs.y + POLYGON_RADIUS],
    };
    (bounds, [p.x, p.y])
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
