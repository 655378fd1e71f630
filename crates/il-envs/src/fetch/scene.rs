//! The rapier3d scene of the Fetch tasks: floor, table, block and the two fingers on the gripper.
//!
//! World frame as in the original: z up, metres. The floor and table are fixed cuboids, the
//! block a dynamic 2 kg cube. The gripper is a kinematic body placed every substep where the
//! [`GripperServo`](super::gripper::GripperServo) puts the grip site; it carries the gripper
//! link's collision box (the palm, the bounding box of the original's mesh). Each finger is a
//! dynamic body moving along its slide joint (damping 1000, mass 4 + armature 100, range
//! `[0, 0.05]`); in PickAndPlace a position servo (kp 30000) drives it, which is what the
//! original's position actuators are. A blocked gripper (Reach, Push) has no actuators in the
//! original, only the damped joints, whose positions it resets to 0 after every step: the
//! fingers still give a little when the gripper accelerates or pushes. Fingers and palm touch
//! only the block (the original excludes the finger pair, and the table contact is the
//! servo's), so the block is the only thing the solver pushes against them.

use rapier3d::prelude::*;

use super::constants::{
    BLOCK_HALF, BLOCK_INERTIA, BLOCK_JOINT_DAMPING, BLOCK_MASS, FINGER_BODY_MASS, FINGER_BODY_Y,
    FINGER_CENTRE_ABOVE_GRIP, FINGER_DAMPING, FINGER_GEOM_INSET, FINGER_HALF, FINGER_KP, FINGER_MASS, FINGER_RANGE,
    FRICTION, GRAVITY, PALM_CENTRE, PALM_HALF, SUBSTEP, TABLE_CENTRE, TABLE_HALF, TABLE_TOP,
};

const STATIC_GROUP: Group = Group::GROUP_1;
const BLOCK_GROUP: Group = Group::GROUP_2;
const FINGER_GROUP: Group = Group::GROUP_3;

/// Solver iterations per substep. With rapier's default 4 the pushed block slips and turns more:
/// over 500 seeds the Push expert succeeded 96.6% of the time (99.0% at 8), 98.6% at 6.
const SOLVER_ITERATIONS: usize = 8;

/// Natural frequency of the block-finger contacts, Hz. Rapier's default (30 Hz) lets the
/// fingers' 700 N squeeze sink 4 mm into each side of the block; at 120 Hz the grasp closes
/// near the original's `q = 0.024` on the 5 cm block.
const CONTACT_FREQUENCY: f32 = 120.0;

fn v3(a: [f64; 3]) -> Vector {
    Vector::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

fn groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

/// A finger on its slide joint, servoed or not.
#[derive(Clone, Copy, Debug)]
struct ServoFinger {
    body: RigidBodyHandle,
    /// The servo's gain, N/m: the original's kp, or 0 where the gripper has no actuators.
    kp: f64,
    /// The servo's target joint position.
    target: f64,
    /// +1 for the right finger (opens towards +y), -1 for the left one.
    side: f64,
}

/// The block's state as the observation needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct BlockState {
    /// Centre position, metres.
    pub pos: [f64; 3],
    /// Rotation matrix, row-major (`m[row][col]`).
    pub rot: [[f64; 3]; 3],
    /// Linear velocity, m/s.
    pub linvel: [f64; 3],
    /// Angular velocity in the world frame, rad/s.
    pub angvel: [f64; 3],
}

/// The physics scene of one episode.
pub(crate) struct Scene {
    world: PhysicsWorld,
    gripper: RigidBodyHandle,
    block: Option<RigidBodyHandle>,
    fingers: [ServoFinger; 2],
    /// The gripper's velocity over the last substep.
    grip_vel: [f64; 3],
}

impl Scene {
    /// Builds the scene with the grip site at `grip`, the block (if any) resting with its centre
    /// at `block_xy`, the fingers closed and servoed if `servo_fingers`.
    pub(crate) fn new(grip: [f64; 3], block_xy: Option<[f64; 2]>, servo_fingers: bool) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -GRAVITY as f32);
        let p = &mut world.integration_parameters;
        p.dt = SUBSTEP as f32;
        p.num_solver_iterations = SOLVER_ITERATIONS;
        p.contact_softness = SpringCoefficients::new(CONTACT_FREQUENCY, 10.0);

        let statics = groups(STATIC_GROUP, BLOCK_GROUP);
        world.insert(
            RigidBodyBuilder::fixed().translation(Vector::new(0.8, 0.75, -0.5)),
            ColliderBuilder::cuboid(5.0, 5.0, 0.5)
                .friction(FRICTION as f32)
                .collision_groups(statics),
        );
        world.insert(
            RigidBodyBuilder::fixed().translation(v3(TABLE_CENTRE)),
            ColliderBuilder::cuboid(TABLE_HALF[0] as f32, TABLE_HALF[1] as f32, TABLE_HALF[2] as f32)
                .friction(FRICTION as f32)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(statics),
        );

        let block = block_xy.map(|xy| {
            let h = BLOCK_HALF as f32;
            let (body, _) = world.insert(
                RigidBodyBuilder::dynamic()
                    .translation(v3([xy[0], xy[1], TABLE_TOP + BLOCK_HALF]))
                    .linear_damping((BLOCK_JOINT_DAMPING / BLOCK_MASS) as f32)
                    .angular_damping((BLOCK_JOINT_DAMPING / BLOCK_INERTIA) as f32)
                    .can_sleep(false),
                ColliderBuilder::cuboid(h, h, h)
                    .mass(BLOCK_MASS as f32)
                    .friction(FRICTION as f32)
                    .friction_combine_rule(CoefficientCombineRule::Max)
                    .collision_groups(groups(BLOCK_GROUP, STATIC_GROUP | FINGER_GROUP)),
            );
            body
        });

        let finger_groups = groups(FINGER_GROUP, BLOCK_GROUP);
        let finger_box = || {
            ColliderBuilder::cuboid(FINGER_HALF[0] as f32, FINGER_HALF[1] as f32, FINGER_HALF[2] as f32)
                .friction(FRICTION as f32)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(finger_groups)
        };
        let gripper = world.insert_body(RigidBodyBuilder::kinematic_position_based().translation(v3(grip)));
        world.insert_collider(
            ColliderBuilder::cuboid(PALM_HALF[0] as f32, PALM_HALF[1] as f32, PALM_HALF[2] as f32)
                .translation(v3(PALM_CENTRE))
                .friction(FRICTION as f32)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(finger_groups),
            Some(gripper),
        );
        let fingers = [1.0, -1.0].map(|side: f64| {
            let anchor = [0.0, side * FINGER_BODY_Y, FINGER_CENTRE_ABOVE_GRIP];
            let (body, _) = world.insert(
                RigidBodyBuilder::dynamic()
                    .translation(v3([grip[0], grip[1] + anchor[1], grip[2] + anchor[2]]))
                    .gravity_scale(0.0)
                    .lock_rotations()
                    .can_sleep(false),
                finger_box()
                    .translation(v3([0.0, -side * FINGER_GEOM_INSET, 0.0]))
                    .mass(FINGER_MASS as f32),
            );
            ServoFinger {
                body,
                kp: if servo_fingers { FINGER_KP } else { 0.0 },
                target: 0.0,
                side,
            }
        });
        Scene {
            world,
            gripper,
            block,
            fingers,
            grip_vel: [0.0; 3],
        }
    }

    /// Sets the finger servos' targets `[right, left]`.
    pub(crate) fn set_finger_targets(&mut self, targets: [f64; 2]) {
        for (finger, target) in self.fingers.iter_mut().zip(targets) {
            finger.target = target;
        }
    }

    /// Moves the grip site from `now` to `next` over one substep and advances the physics.
    ///
    /// The fingers are not jointed to the gripper: the finger servo is integrated here, along the
    /// joint axis, and the rest of the finger's motion is the gripper's. In the original the
    /// fingers' joint inertia is mostly armature (100 of 104 kg), which resists only motion along
    /// the joint, and the arm carries the 4 kg finger bodies; a rapier body has one mass in every
    /// direction, so a 104 kg finger on a rapier joint would lag the accelerating gripper by
    /// up to 2 cm (and rapier's joint solver took about 40% of the step time). Each substep
    /// sets each finger where the gripper and its joint position put it, with the gripper's
    /// velocity plus the joint velocity after the servo and joint force `kp (target - q) - kd q'`, the pull
    /// of the gripper's acceleration on the 4 kg finger body (`-4 a`, along the joint) and the
    /// joint limits; the solver then resolves the finger's contact with the block as a 104 kg body.
    pub(crate) fn substep(&mut self, now: [f64; 3], next: [f64; 3]) {
        let vel = [0, 1, 2].map(|k| (next[k] - now[k]) / SUBSTEP);
        let grip_acc_y = (vel[1] - self.grip_vel[1]) / SUBSTEP;
        for f in self.fingers {
            let rb = &mut self.world.bodies[f.body];
            let mut q = f.side * (f64::from(rb.translation().y) - now[1]) - FINGER_BODY_Y;
            let mut qd = f.side * (f64::from(rb.linvel().y) - self.grip_vel[1]);
            let force = f.kp * (f.target - q) - FINGER_DAMPING * qd - FINGER_BODY_MASS * f.side * grip_acc_y;
            qd += force / FINGER_MASS * SUBSTEP;
            // The joint limits stop the finger inelastically.
            if q <= FINGER_RANGE[0] {
                q = FINGER_RANGE[0];
                qd = qd.max(0.0);
            } else if q >= FINGER_RANGE[1] {
                q = FINGER_RANGE[1];
                qd = qd.min(0.0);
            }
            let y = f.side * (FINGER_BODY_Y + q);
            rb.set_translation(v3([now[0], now[1] + y, now[2] + FINGER_CENTRE_ABOVE_GRIP]), true);
            rb.set_linvel(v3([vel[0], vel[1] + f.side * qd, vel[2]]), true);
        }
        self.grip_vel = vel;
        self.world.bodies[self.gripper].set_next_kinematic_translation(v3(next));
        self.world.step();
    }

    /// Puts both fingers back at `q = 0`, keeping their velocities, as the original's blocked
    /// gripper does after every step (its observed finger positions are 0, its velocities not).
    pub(crate) fn close_fingers(&mut self) {
        let g = self.world.bodies[self.gripper].translation();
        for f in self.fingers {
            let y = f.side * FINGER_BODY_Y;
            let rb = &mut self.world.bodies[f.body];
            rb.set_translation(g + v3([0.0, y, FINGER_CENTRE_ABOVE_GRIP]), true);
        }
    }

    /// The block's state, if the task has one.
    pub(crate) fn block(&self) -> Option<BlockState> {
        let rb = &self.world.bodies[self.block?];
        let t = rb.translation();
        let m = Mat3::from_quat(*rb.rotation());
        let rot = [0, 1, 2].map(|r| [0, 1, 2].map(|c| f64::from(m.col(c)[r])));
        let lv = rb.linvel();
        let av = rb.angvel();
        Some(BlockState {
            pos: [t.x, t.y, t.z].map(f64::from),
            rot,
            linvel: [lv.x, lv.y, lv.z].map(f64::from),
            angvel: [av.x, av.y, av.z].map(f64::from),
        })
    }

    /// Finger joint positions and velocities `([q_r, q_l], [qd_r, qd_l])` relative to the gripper.
    pub(crate) fn fingers(&self) -> ([f64; 2], [f64; 2]) {
        let g = &self.world.bodies[self.gripper];
        let (gy, gvy) = (f64::from(g.translation().y), self.grip_vel[1]);
        let mut q = [0.0; 2];
        let mut qd = [0.0; 2];
        for (i, f) in self.fingers.iter().enumerate() {
            let rb = &self.world.bodies[f.body];
            q[i] = f.side * (f64::from(rb.translation().y) - gy) - FINGER_BODY_Y;
            qd[i] = f.side * (f64::from(rb.linvel().y) - gvy);
        }
        (q, qd)
    }

    /// Bits of every body's pose and velocity, in insertion order, for determinism checks.
    #[cfg(test)]
    pub(crate) fn state_bits(&self) -> Vec<u32> {
        let mut bits = Vec::new();
        for (_, rb) in self.world.rigid_bodies() {
            let t = rb.translation();
            let q = rb.rotation();
            let lv = rb.linvel();
            let av = rb.angvel();
            for x in [t.x, t.y, t.z, q.x, q.y, q.z, q.w, lv.x, lv.y, lv.z, av.x, av.y, av.z] {
                bits.push(x.to_bits());
            }
        }
        bits
    }
}
