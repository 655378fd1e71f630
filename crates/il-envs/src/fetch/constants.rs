//! The Fetch tasks' constants: geometry, masses, timing and the fitted gripper response.
//!
//! Values marked "spec" are read from Gymnasium-Robotics 1.4.2's MuJoCo v4 tasks (see
//! `docs/specs/fetch.md`); values marked "fit" are ours, fitted to the response measured there.

/// Physics substep, seconds (spec: `timestep = 0.002`).
pub(crate) const SUBSTEP: f64 = 0.002;
/// Physics substeps per env step (spec: `n_substeps = 20`).
pub(crate) const N_SUBSTEPS: usize = 20;
/// Control period, seconds: the factor the observed velocities are multiplied by.
pub(crate) const DT: f64 = SUBSTEP * N_SUBSTEPS as f64;
/// Episode length in steps (spec: `max_episode_steps = 50`).
pub(crate) const MAX_STEPS: usize = 50;
/// Success and reward threshold on the goal distance, metres (spec).
pub(crate) const DISTANCE_THRESHOLD: f64 = 0.05;
/// Scale of the position action, metres per unit action (spec: `pos_delta = a[0..3] * 0.05`).
pub(crate) const ACTION_SCALE: f64 = 0.05;
/// Gravity, m/s² (spec).
pub(crate) const GRAVITY: f64 = 9.81;

/// Half-range of the block's xy offset from the initial gripper position (spec: `obj_range`).
pub(crate) const OBJ_RANGE: f64 = 0.15;
/// The block starts at least this far (xy) from the initial gripper position (spec).
pub(crate) const OBJ_MIN_DISTANCE: f64 = 0.1;
/// Half-range of the goal's offset from the initial gripper position (spec: `target_range`).
pub(crate) const TARGET_RANGE: f64 = 0.15;
/// Largest height of an in-the-air PickAndPlace goal above the table goal height (spec).
pub(crate) const TARGET_AIR_MAX: f64 = 0.45;
/// Probability that a PickAndPlace goal is in the air (spec).
pub(crate) const TARGET_AIR_PROBABILITY: f64 = 0.5;
/// Height of the block's centre at rest in the original (spec: `height_offset`); table goals sit here.
pub(crate) const HEIGHT_OFFSET: f64 = 0.4246997;

/// Table centre, metres (spec: `table0`).
pub(crate) const TABLE_CENTRE: [f64; 3] = [1.3, 0.75, 0.2];
/// Table half-extents, metres (spec).
pub(crate) const TABLE_HALF: [f64; 3] = [0.25, 0.35, 0.2];
/// Height of the table top.
pub(crate) const TABLE_TOP: f64 = TABLE_CENTRE[2] + TABLE_HALF[2];
/// Friction of the table, the block and the fingers (spec: MuJoCo's sliding friction 1, mixed by max).
pub(crate) const FRICTION: f64 = 1.0;

/// Half-size of the cubic block, metres (spec: 5 cm cube).
pub(crate) const BLOCK_HALF: f64 = 0.025;
/// Mass of the block, kg (spec).
pub(crate) const BLOCK_MASS: f64 = 2.0;
/// Diagonal inertia of the block, kg m² (spec; also what a uniform 2 kg 5 cm cube has).
pub(crate) const BLOCK_INERTIA: f64 = 0.000833;
/// Damping of each of the block's free-joint degrees of freedom, N s/m and N m s/rad (spec).
pub(crate) const BLOCK_JOINT_DAMPING: f64 = 0.01;

/// Finger box half-extents in the world frame with the gripper pointing down, metres (spec).
pub(crate) const FINGER_HALF: [f64; 3] = [0.0135, 0.007, 0.0385];
/// Lateral offset of each finger body from the gripper axis at `q = 0`, metres (spec).
pub(crate) const FINGER_BODY_Y: f64 = 0.0159;
/// Inward offset of each finger box from its body, metres (spec).
pub(crate) const FINGER_GEOM_INSET: f64 = 0.008;
/// Height of the finger boxes' centre above the grip site, metres (spec).
pub(crate) const FINGER_CENTRE_ABOVE_GRIP: f64 = 0.02;
/// Finger joint range, metres (spec: slide joints `[0, 0.05]`).
pub(crate) const FINGER_RANGE: [f64; 2] = [0.0, 0.05];
/// Finger body mass plus the joint's armature, kg (spec: mass 4, armature 100).
pub(crate) const FINGER_MASS: f64 = 104.0;
/// Finger body mass alone, kg (spec): what the gripper's acceleration pulls on along the joint.
pub(crate) const FINGER_BODY_MASS: f64 = 4.0;
/// Centre of the gripper link's collision mesh's bounding box relative to the grip site, with
/// the gripper pointing down, metres (spec: measured on the MuJoCo model).
pub(crate) const PALM_CENTRE: [f64; 3] = [-0.00103, 0.00035, 0.11300];
/// Half-extents of that bounding box, metres (spec: its lowest point is 0.052 above the site).
pub(crate) const PALM_HALF: [f64; 3] = [0.0401, 0.0632, 0.0611];
/// Finger position servo gain, N/m (spec: `kp = 30000`).
pub(crate) const FINGER_KP: f64 = 30000.0;
/// Finger joint damping, N s/m (spec: 1000).
pub(crate) const FINGER_DAMPING: f64 = 1000.0;
/// Finger servo control range, metres (spec: `ctrlrange [0, 0.2]`).
pub(crate) const FINGER_CTRL_RANGE: [f64; 2] = [0.0, 0.2];

/// Stiffness of the fitted gripper response, 1/s² (fit: see the module docs of `gripper`).
pub(crate) const GRIPPER_STIFFNESS: f64 = 2800.0;
/// Damping of the fitted gripper response, 1/s (fit).
pub(crate) const GRIPPER_DAMPING: f64 = 119.0;
/// Constant acceleration of the gripper from gravity acting on the soft weld, m/s² (fit: gives the
/// measured 50-step zero-action drift of (+0.0008, 0, -0.007) m).
pub(crate) const GRIPPER_SAG: [f64; 3] = [0.0705, 0.0, -0.6165];
/// How far the fingertips reach below the grip site, metres (spec: the finger boxes' centre
/// 0.02 above the site, half height 0.0385).
pub(crate) const FINGERTIP_BELOW_GRIP: f64 = FINGER_HALF[2] - FINGER_CENTRE_ABOVE_GRIP;
/// Distance at which MuJoCo's contacts start acting, metres (spec: the gripper geoms' `margin`).
pub(crate) const CONTACT_MARGIN: f64 = 0.001;
/// Stiffness of the fingertips' contact with the table (and floor), 1/s², as an acceleration of
/// the grip site per metre inside the contact margin (fit: `bench/fidelity/table_fit.py`).
pub(crate) const SURFACE_STIFFNESS: f64 = 33000.0;
/// Damping of that contact, 1/s (fit, same script).
pub(crate) const SURFACE_DAMPING: f64 = 160.0;
/// Effective sliding friction of the fingertips on the table (fit, same script; MuJoCo's
/// coefficient is 1, its soft pyramidal-cone contact brakes less).
pub(crate) const SURFACE_FRICTION: f64 = 0.665;
