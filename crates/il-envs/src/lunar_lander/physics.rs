//! LunarLander's world on the Box2D-style solver of `solver`: the bodies and joints of a reset, and one physics step with its engines and contacts.

use il_core::Action;

use super::contacts::{Bounds, EDGES, LegContacts};
use super::solver::{self, Body, Edge, Polygon, RevoluteJoint, Vec2};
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

/// The bodies of the solver's world: the lander, then the legs (`legs[0]`, on the +x side, first).
pub(super) const LANDER: usize = 0;
pub(super) const LEGS: [usize; 2] = [1, 2];

impl LunarLander {
    /// The world as Box2D leaves it after the original's reset step, for the terrain and the
    /// initial push `force` (see [`ResetState`]).
    pub(super) fn build_world(&self, terrain: Terrain, force: [f64; 2]) -> World {
        let start = ResetState::after_push(force);
        // The bottom edge (Box2D's default friction 0.2), then one edge per terrain chunk, in the
        // order the original creates their fixtures.
        let mut edges = vec![Edge {
            v1: Vec2::new(0.0, 0.0),
            v2: Vec2::new(W as f32, 0.0),
            friction: 0.2,
        }];
        for i in 0..CHUNKS - 1 {
            edges.push(Edge {
                v1: Vec2::new(terrain.chunk_x[i] as f32, terrain.smooth_y[i] as f32),
                v2: Vec2::new(terrain.chunk_x[i + 1] as f32, terrain.smooth_y[i + 1] as f32),
                friction: 0.1,
            });
        }
        let edge_bounds: [Bounds; EDGES] = std::array::from_fn(|e| {
            let (lo, hi) = edges[e].bounds();
            Bounds { lo, hi }
        });

        let hull: Vec<Vec2> = LANDER_POLY
            .iter()
            .map(|&(x, y)| Vec2::new((x / SCALE) as f32, (y / SCALE) as f32))
            .collect();
        let origin = Vec2::new(start.origin[0], start.origin[1]);
        let mut lander = Body::new(Polygon::new(&hull), 5.0, 0.1, origin, start.angle);
        lander.v = Vec2::new(start.linvel[0], start.linvel[1]);
        lander.w = start.angvel;
        let mut bodies = vec![lander];
        let mut joints = Vec::new();
        for (k, i) in [-1.0f64, 1.0].into_iter().enumerate() {
            // The original creates each leg at angle `0.05 i` with its joint 0.63 m apart;
            // Box2D's position solver closes that gap during the reset's step. The leg is made
            // where Box2D leaves it (`start`), its joint at rest.
            let angle = start.angle + start.leg_angles[k];
            let anchor = Vec2::new((i * LEG_AWAY / SCALE) as f32, (LEG_DOWN / SCALE) as f32);
            let at = origin - solver::Rot::new(angle).apply(anchor);
            // Box2D's default friction 0.2, as the original sets none for the legs.
            let mut leg = Body::new(
                Polygon::boxed((LEG_W / SCALE) as f32, (LEG_H / SCALE) as f32),
                1.0,
                0.2,
                at,
                angle,
            );
            leg.v = bodies[LANDER].v + solver::cross_sv(bodies[LANDER].w, leg.c - bodies[LANDER].c);
            leg.w = bodies[LANDER].w;
            bodies.push(leg);
            let mut joint = RevoluteJoint::new(LANDER, LEGS[k], Vec2::ZERO, anchor);
            // pybox2d's joint definition takes the bodies' angles at creation as the reference
            // (the leg's `0.05 i` less the lander's 0), so the limits hold the leg's angle from
            // the lander in [0.35, 0.85] or [-0.85, -0.35] (measured: `GetReferenceAngle()`).
            joint.reference_angle = (0.05 * i) as f32;
            (joint.lower, joint.upper) = if i < 0.0 { (0.4, 0.9) } else { (-0.9, -0.4) };
            joint.motor_speed = (0.3 * i) as f32;
            joint.max_motor_torque = LEG_SPRING_TORQUE as f32;
            joints.push(joint);
        }
        // Box2D's island lists the +x leg's joint last (joints are prepended to the lander's list).
        joints.reverse();
        let sim = solver::World::new(Vec2::new(0.0, -10.0), bodies, edges, joints);
        let leg_bounds = LEGS.map(|b| leg_bounds(&sim.bodies[b]));
        World {
            leg_contacts: leg_bounds.map(|(tight, _)| LegContacts::new(tight, edge_bounds)),
            leg_bounds,
            sim,
            steps: 0,
            terrain,
            asleep: false,
            leg_contact: [false; 2],
            game_over: false,
        }
    }

    /// Fires the engines for `action`, steps the world once and returns (state, m_power, s_power).
    pub(super) fn physics_step(&mut self, action: &Action) -> ([f64; 8], f64, f64) {
        let (m_power, s_power, direction) = engine_powers(action);
        let d0 = self.draw(-1.0, 1.0) / SCALE;
        let d1 = self.draw(-1.0, 1.0) / SCALE;
        let iterations = self.settings.iterations();
        let w = self.world.as_mut().expect("physics_step after reset");
        {
            let lander = &mut w.sim.bodies[LANDER];
            let p = lander.origin();
            let angle = f64::from(lander.a);
            let tip = (angle.sin(), angle.cos());
            let side = (-tip.1, tip.0);
            let (px, py) = (f64::from(p.x), f64::from(p.y));
            if m_power > 0.0 {
                let ox = tip.0 * (MAIN_ENGINE_Y_LOCATION / SCALE + 2.0 * d0) + side.0 * d1;
                let oy = -tip.1 * (MAIN_ENGINE_Y_LOCATION / SCALE + 2.0 * d0) - side.1 * d1;
                let impulse = Vec2::new(
                    (-ox * MAIN_ENGINE_POWER * m_power) as f32,
                    (-oy * MAIN_ENGINE_POWER * m_power) as f32,
                );
                lander.apply_impulse(impulse, Vec2::new((px + ox) as f32, (py + oy) as f32));
            }
            if s_power > 0.0 {
                let ox = tip.0 * d0 + side.0 * (3.0 * d1 + direction * SIDE_ENGINE_AWAY / SCALE);
                let oy = -tip.1 * d0 - side.1 * (3.0 * d1 + direction * SIDE_ENGINE_AWAY / SCALE);
                let impulse = Vec2::new(
                    (-ox * SIDE_ENGINE_POWER * s_power) as f32,
                    (-oy * SIDE_ENGINE_POWER * s_power) as f32,
                );
                // The 17 (not SIDE_ENGINE_AWAY) is in the original.
                let at = Vec2::new(
                    (px + ox - tip.0 * 17.0 / SCALE) as f32,
                    (py + oy + tip.1 * SIDE_ENGINE_HEIGHT / SCALE) as f32,
                );
                lander.apply_impulse(impulse, at);
            }
        }
        // The legs' last moves, as the broad phase saw them at the end of the previous step.
        let moves = [0, 1].map(|k| {
            let (tight, origin) = leg_bounds(&w.sim.bodies[LEGS[k]]);
            let (tight0, origin0) = std::mem::replace(&mut w.leg_bounds[k], (tight, origin));
            (tight0.union(&tight), [origin[0] - origin0[0], origin[1] - origin0[1]])
        });
        // Box2D's step: the contacts (and the listener's events) first, then the solve.
        w.sim.collide();
        if (0..EDGES).any(|e| w.sim.touching(LANDER, e)) {
            w.game_over = true;
        }
        for (k, (swept, displacement)) in moves.into_iter().enumerate() {
            let touching: [bool; EDGES] = std::array::from_fn(|e| w.sim.touching(LEGS[k], e));
            w.leg_contact[k] = w.leg_contacts[k].step(swept, displacement, touching, w.steps);
        }
        w.asleep = w.sim.solve((1.0 / FPS) as f32, iterations);
        // The listener's events of the time-of-impact pass, which ends Box2D's step.
        for &(body, edge, touching) in &w.sim.toi_events {
            if body == LANDER {
                w.game_over |= touching;
            } else if let Some(k) = LEGS.iter().position(|&l| l == body) {
                w.leg_contact[k] = w.leg_contacts[k].event(edge, touching, w.steps);
            }
        }
        w.steps += 1;
        (w.state(), m_power, s_power)
    }
}

impl World {
    /// The original's 8 state values (before they become the f32 observation).
    pub(super) fn state(&self) -> [f64; 8] {
        let lander = &self.sim.bodies[LANDER];
        let p = lander.origin();
        [
            (f64::from(p.x) - W / 2.0) / (W / 2.0),
            (f64::from(p.y) - (HELIPAD_Y + LEG_DOWN / SCALE)) / (H / 2.0),
            f64::from(lander.v.x) * (W / 2.0) / FPS,
            f64::from(lander.v.y) * (H / 2.0) / FPS,
            f64::from(lander.a),
            20.0 * f64::from(lander.w) / FPS,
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
/// velocities, and the legs' angles from the lander (their joints at rest): the solver steps from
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
fn leg_bounds(leg: &Body) -> (Bounds, [f32; 2]) {
    let (lo, hi) = leg.shape.bounds(leg.transform());
    let p = leg.origin();
    (Bounds { lo, hi }, [p.x, p.y])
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
