//! Box2D 2.3's revolute joint with a motor and limits (`b2RevoluteJoint`): its velocity constraints, warm started, and its position correction.

use super::shapes::{Body, Rot, Vec2, cross_sv};
use super::solver::{ANGULAR_SLOP, LINEAR_SLOP};

const MAX_ANGULAR_CORRECTION: f32 = 8.0 / 180.0 * std::f32::consts::PI;

/// Where a revolute joint's angle is against its limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum LimitState {
    Inactive,
    AtLower,
    AtUpper,
}

/// A revolute joint with a motor and limits (`b2RevoluteJoint`).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct RevoluteJoint {
    pub body_a: usize,
    pub body_b: usize,
    /// The anchor in body A's and body B's coordinates (from their origins).
    pub local_anchor_a: Vec2,
    pub local_anchor_b: Vec2,
    /// The joint's angle is `angle_b - angle_a - reference_angle`.
    pub reference_angle: f32,
    /// Limits of the joint's angle.
    pub lower: f32,
    pub upper: f32,
    pub motor_speed: f32,
    pub max_motor_torque: f32,
    /// Accumulated point (x, y) and limit (z) impulses, kept for warm starting.
    impulse: [f32; 3],
    motor_impulse: f32,
    state: LimitState,
    // The step's constraint geometry (`InitVelocityConstraints`).
    r_a: Vec2,
    r_b: Vec2,
    mass: [[f32; 3]; 3],
    motor_mass: f32,
}

impl RevoluteJoint {
    pub fn new(body_a: usize, body_b: usize, local_anchor_a: Vec2, local_anchor_b: Vec2) -> Self {
        RevoluteJoint {
            body_a,
            body_b,
            local_anchor_a,
            local_anchor_b,
            reference_angle: 0.0,
            lower: 0.0,
            upper: 0.0,
            motor_speed: 0.0,
            max_motor_torque: 0.0,
            impulse: [0.0; 3],
            motor_impulse: 0.0,
            state: LimitState::Inactive,
            r_a: Vec2::ZERO,
            r_b: Vec2::ZERO,
            mass: [[0.0; 3]; 3],
            motor_mass: 0.0,
        }
    }
}

/// `b2Mat22::Solve` on the upper-left 2 × 2 block of a symmetric 3 × 3 matrix (columns `m[i]`).
fn solve22(m: &[[f32; 3]; 3], b: Vec2) -> Vec2 {
    let (a11, a12, a21, a22) = (m[0][0], m[1][0], m[0][1], m[1][1]);
    let mut det = a11 * a22 - a12 * a21;
    if det != 0.0 {
        det = 1.0 / det;
    }
    Vec2::new(det * (a22 * b.x - a12 * b.y), det * (a11 * b.y - a21 * b.x))
}

/// `b2Mat33::Solve33`, by Cramer's rule as Box2D (columns `m[i]`).
fn solve33(m: &[[f32; 3]; 3], b: [f32; 3]) -> [f32; 3] {
    let cross = |u: [f32; 3], v: [f32; 3]| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let dot = |u: [f32; 3], v: [f32; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let (ex, ey, ez) = (m[0], m[1], m[2]);
    let mut det = dot(ex, cross(ey, ez));
    if det != 0.0 {
        det = 1.0 / det;
    }
    [
        det * dot(b, cross(ey, ez)),
        det * dot(ex, cross(b, ez)),
        det * dot(ex, cross(ey, b)),
    ]
}

impl RevoluteJoint {
    /// The inverse masses and inertias of the two bodies: `(m_a, I_a, m_b, I_b)`.
    fn inverse_masses(&self, bodies: &[Body]) -> (f32, f32, f32, f32) {
        let (a, b) = (&bodies[self.body_a], &bodies[self.body_b]);
        (a.inv_mass, a.inv_i, b.inv_mass, b.inv_i)
    }

    /// `b2RevoluteJoint::InitVelocityConstraints`, warm start included.
    pub(super) fn init(&mut self, bodies: &mut [Body]) {
        let joint = self;
        let (a, b) = (&bodies[joint.body_a], &bodies[joint.body_b]);
        let (ma, mb, ia, ib) = (a.inv_mass, b.inv_mass, a.inv_i, b.inv_i);
        joint.r_a = Rot::new(a.a).apply(joint.local_anchor_a - a.local_center);
        joint.r_b = Rot::new(b.a).apply(joint.local_anchor_b - b.local_center);
        let (ra, rb) = (joint.r_a, joint.r_b);
        joint.mass = [
            [
                ma + mb + ra.y * ra.y * ia + rb.y * rb.y * ib,
                -ra.y * ra.x * ia - rb.y * rb.x * ib,
                -ra.y * ia - rb.y * ib,
            ],
            [
                -ra.y * ra.x * ia - rb.y * rb.x * ib,
                ma + mb + ra.x * ra.x * ia + rb.x * rb.x * ib,
                ra.x * ia + rb.x * ib,
            ],
            [-ra.y * ia - rb.y * ib, ra.x * ia + rb.x * ib, ia + ib],
        ];
        joint.motor_mass = ia + ib;
        if joint.motor_mass > 0.0 {
            joint.motor_mass = 1.0 / joint.motor_mass;
        }
        // Box2D's `e_equalLimits` state is left out: the limits are always apart here.
        let angle = b.a - a.a - joint.reference_angle;
        if angle <= joint.lower {
            if joint.state != LimitState::AtLower {
                joint.impulse[2] = 0.0;
            }
            joint.state = LimitState::AtLower;
        } else if angle >= joint.upper {
            if joint.state != LimitState::AtUpper {
                joint.impulse[2] = 0.0;
            }
            joint.state = LimitState::AtUpper;
        } else {
            joint.state = LimitState::Inactive;
            joint.impulse[2] = 0.0;
        }
        let p = Vec2::new(joint.impulse[0], joint.impulse[1]);
        let angular = joint.motor_impulse + joint.impulse[2];
        let (ra, rb) = (joint.r_a, joint.r_b);
        let (ja, jb) = (joint.body_a, joint.body_b);
        let a = &mut bodies[ja];
        a.v -= ma * p;
        a.w -= ia * (ra.cross(p) + angular);
        let b = &mut bodies[jb];
        b.v += mb * p;
        b.w += ib * (rb.cross(p) + angular);
    }

    /// One pass of `b2RevoluteJoint::SolveVelocityConstraints`: the motor, then the limit with
    /// the point (or the point alone). Returns the largest change of an impulse.
    pub(super) fn solve_velocity(&mut self, bodies: &mut [Body], dt: f32) -> f32 {
        let joint = self;
        let (ja, jb) = (joint.body_a, joint.body_b);
        let (ma, ia, mb, ib) = joint.inverse_masses(bodies);
        let (mut va, mut wa) = (bodies[ja].v, bodies[ja].w);
        let (mut vb, mut wb) = (bodies[jb].v, bodies[jb].w);
        let (ra, rb) = (joint.r_a, joint.r_b);
        let mut change = 0.0f32;

        let c_dot = wb - wa - joint.motor_speed;
        let old = joint.motor_impulse;
        let max = dt * joint.max_motor_torque;
        joint.motor_impulse = (old - joint.motor_mass * c_dot).clamp(-max, max);
        let impulse = joint.motor_impulse - old;
        change = change.max(impulse.abs());
        wa -= ia * impulse;
        wb += ib * impulse;

        if joint.state != LimitState::Inactive {
            let c_dot1 = vb + cross_sv(wb, rb) - va - cross_sv(wa, ra);
            let c_dot2 = wb - wa;
            let mut impulse = solve33(&joint.mass, [-c_dot1.x, -c_dot1.y, -c_dot2]);
            let new_z = joint.impulse[2] + impulse[2];
            let clamped = match joint.state {
                LimitState::AtLower => new_z < 0.0,
                LimitState::AtUpper => new_z > 0.0,
                LimitState::Inactive => false,
            };
            if clamped {
                let m = &joint.mass;
                let rhs = -c_dot1 + joint.impulse[2] * Vec2::new(m[2][0], m[2][1]);
                let reduced = solve22(m, rhs);
                impulse = [reduced.x, reduced.y, -joint.impulse[2]];
                joint.impulse[0] += reduced.x;
                joint.impulse[1] += reduced.y;
                joint.impulse[2] = 0.0;
            } else {
                for (acc, d) in joint.impulse.iter_mut().zip(impulse) {
                    *acc += d;
                }
            }
            change = change.max(impulse[0].abs()).max(impulse[1].abs()).max(impulse[2].abs());
            let p = Vec2::new(impulse[0], impulse[1]);
            va -= ma * p;
            wa -= ia * (ra.cross(p) + impulse[2]);
            vb += mb * p;
            wb += ib * (rb.cross(p) + impulse[2]);
        } else {
            let c_dot = vb + cross_sv(wb, rb) - va - cross_sv(wa, ra);
            let impulse = solve22(&joint.mass, -c_dot);
            joint.impulse[0] += impulse.x;
            joint.impulse[1] += impulse.y;
            change = change.max(impulse.x.abs()).max(impulse.y.abs());
            va -= ma * impulse;
            wa -= ia * ra.cross(impulse);
            vb += mb * impulse;
            wb += ib * rb.cross(impulse);
        }
        (bodies[ja].v, bodies[ja].w) = (va, wa);
        (bodies[jb].v, bodies[jb].w) = (vb, wb);
        change
    }

    /// One pass of `b2RevoluteJoint::SolvePositionConstraints`: the limit's angle, then the
    /// anchors. True when both errors are within the slops.
    pub(super) fn solve_position(&self, bodies: &mut [Body]) -> bool {
        let joint = self;
        let (ja, jb) = (joint.body_a, joint.body_b);
        let (ma, ia, mb, ib) = joint.inverse_masses(bodies);
        let (mut ca, mut aa) = (bodies[ja].c, bodies[ja].a);
        let (mut cb, mut ab) = (bodies[jb].c, bodies[jb].a);
        let mut angular_error = 0.0f32;
        if joint.state != LimitState::Inactive {
            let angle = ab - aa - joint.reference_angle;
            let c = match joint.state {
                LimitState::AtLower => {
                    let c = angle - joint.lower;
                    angular_error = -c;
                    (c + ANGULAR_SLOP).clamp(-MAX_ANGULAR_CORRECTION, 0.0)
                }
                _ => {
                    let c = angle - joint.upper;
                    angular_error = c;
                    (c - ANGULAR_SLOP).clamp(0.0, MAX_ANGULAR_CORRECTION)
                }
            };
            let limit_impulse = -joint.motor_mass * c;
            aa -= ia * limit_impulse;
            ab += ib * limit_impulse;
        }
        let ra = Rot::new(aa).apply(joint.local_anchor_a - bodies[ja].local_center);
        let rb = Rot::new(ab).apply(joint.local_anchor_b - bodies[jb].local_center);
        let c = cb + rb - ca - ra;
        let position_error = c.length();
        let k11 = ma + mb + ia * ra.y * ra.y + ib * rb.y * rb.y;
        let k12 = -ia * ra.x * ra.y - ib * rb.x * rb.y;
        let k22 = ma + mb + ia * ra.x * ra.x + ib * rb.x * rb.x;
        let k = [[k11, k12, 0.0], [k12, k22, 0.0], [0.0; 3]];
        let impulse = -solve22(&k, c);
        ca -= ma * impulse;
        aa -= ia * ra.cross(impulse);
        cb += mb * impulse;
        ab += ib * rb.cross(impulse);
        (bodies[ja].c, bodies[ja].a) = (ca, aa);
        (bodies[jb].c, bodies[jb].a) = (cb, ab);
        position_error <= LINEAR_SLOP && angular_error <= ANGULAR_SLOP
    }
}
