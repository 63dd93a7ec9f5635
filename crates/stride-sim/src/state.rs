//! What a reward function can read about one robot after a control step.
//!
//! Every quantity is SI: metres, seconds, radians, newtons, newton-metres. Frames: "world" is fixed,
//! x forward (the direction of travel), y left, z up, gravity along −z; "body" is attached to the base
//! link (the pelvis), x forward, y left, z up when the robot stands upright. Joint arrays are indexed by
//! the robot's joint-index constants (for example `L_KNEE`); entries from `num_joints` on are 0. Foot
//! arrays are indexed by `LEFT_FOOT` / `RIGHT_FOOT`; entries from `num_feet` on are 0 or false.
//!
//! This file is self-contained on purpose: the same source is compiled into the simulator and into
//! every reward candidate, so both agree on the memory layout.

/// Length of every joint array.
pub const MAX_JOINTS: usize = 32;
/// Length of every foot array.
pub const MAX_FEET: usize = 4;

/// The robot's state after one control step (50 Hz by default), filled by the simulator.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    // ---- base (pelvis) pose and motion ----
    /// Base position in the world frame [m]. x grows as the robot moves forward.
    pub base_pos: [f64; 3],
    /// Base orientation as a unit quaternion (w, x, y, z), body frame to world frame.
    pub base_quat: [f64; 4],
    /// Base roll, pitch, yaw [rad] (z-y-x Euler angles of `base_quat`); 0, 0, 0 = upright facing +x.
    /// Positive pitch leans the torso forward (nose down).
    pub base_rpy: [f64; 3],
    /// Base linear velocity in the world frame [m/s]; `[0]` is the forward speed over the ground.
    pub base_lin_vel_world: [f64; 3],
    /// Base angular velocity in the world frame [rad/s]; `[2]` is the turning (yaw) rate.
    pub base_ang_vel_world: [f64; 3],
    /// Base linear velocity in the body frame [m/s].
    pub base_lin_vel: [f64; 3],
    /// Base angular velocity in the body frame [rad/s].
    pub base_ang_vel: [f64; 3],
    /// Height of the base origin above the terrain directly below it [m].
    pub base_height: f64,
    /// Standing height of the base above flat ground in the default pose [m] (a constant of the robot).
    pub base_height_nominal: f64,
    /// Unit gravity direction in the body frame; (0, 0, −1) when upright. Its x and y parts grow
    /// as the torso tilts: `[0] > 0` when leaning forward, `[1] > 0` when leaning to the left.
    pub projected_gravity: [f64; 3],

    // ---- joints (URDF order; see the joint table) ----
    /// Number of actuated joints in use (16 for the humanoid).
    pub num_joints: u32,
    /// Joint angles [rad].
    pub joint_pos: [f64; MAX_JOINTS],
    /// Joint angular velocities [rad/s].
    pub joint_vel: [f64; MAX_JOINTS],
    /// Torques the actuators applied during the last physics step [N·m], already clipped to effort limits.
    pub joint_torque: [f64; MAX_JOINTS],
    /// Lower joint limits [rad] (−1e9 for joints without limits).
    pub joint_pos_lower: [f64; MAX_JOINTS],
    /// Upper joint limits [rad] (+1e9 for joints without limits).
    pub joint_pos_upper: [f64; MAX_JOINTS],
    /// Joint speed limits from the URDF [rad/s] (not enforced by the simulator; penalise excess).
    pub joint_vel_limit: [f64; MAX_JOINTS],
    /// Joint torque limits from the URDF [N·m] (enforced by clipping).
    pub joint_effort_limit: [f64; MAX_JOINTS],
    /// The standing pose the actions are offsets from [rad].
    pub default_joint_pos: [f64; MAX_JOINTS],

    // ---- feet ----
    /// Number of feet in use (2 for the humanoid).
    pub num_feet: u32,
    /// Whether each foot touches the ground at the end of this step.
    pub foot_contact: [bool; MAX_FEET],
    /// Whether each foot touched down in this step (in contact now, not in the previous step).
    pub foot_first_contact: [bool; MAX_FEET],
    /// Total ground reaction force on each foot in the world frame [N]; `[i][2]` is the vertical load.
    pub foot_force: [[f64; 3]; MAX_FEET],
    /// Position of each foot's centre in the world frame [m].
    pub foot_pos: [[f64; 3]; MAX_FEET],
    /// Velocity of each foot's centre in the world frame, averaged over the last control step [m/s].
    pub foot_vel: [[f64; 3]; MAX_FEET],
    /// Height of each sole above the terrain directly below it [m]; about 0 when standing flat.
    pub foot_height: [f64; MAX_FEET],
    /// Time since each foot left the ground [s]; 0 while in contact.
    pub foot_air_time: [f64; MAX_FEET],
    /// Duration of each foot's last completed swing [s], set at touchdown.
    pub foot_last_air_time: [f64; MAX_FEET],
    /// Time since each foot touched down [s]; 0 while in the air.
    pub foot_contact_time: [f64; MAX_FEET],
    /// Whether any link other than a foot touches the ground (knees, hands, torso: a stumble or fall).
    pub body_contact: bool,

    // ---- actions and command ----
    /// The policy's action this step, one per joint (PD target = default + action_scale × action).
    pub action: [f64; MAX_JOINTS],
    /// The policy's action in the previous step.
    pub last_action: [f64; MAX_JOINTS],
    /// Scale from action to PD target offset [rad per unit action].
    pub action_scale: f64,
    /// Commanded velocity: forward [m/s], lateral [m/s], yaw rate [rad/s], in the heading frame.
    pub command: [f64; 3],

    // ---- time ----
    /// Time since the episode started [s].
    pub episode_time: f64,
    /// Episode length at which the episode times out [s].
    pub episode_length: f64,
    /// Control time step: time between two reward evaluations [s].
    pub dt: f64,
    /// Gait clock phase in [0, 1): advances by dt / gait_period each step; the left foot is meant
    /// to be in stance for phase < 0.5, the right foot for phase ≥ 0.5.
    pub gait_phase: f64,
    /// Period of the gait clock [s].
    pub gait_period: f64,
    /// Terrain difficulty level of this episode (0 = easiest).
    pub terrain_level: u32,
    /// True when the robot fell at this step (the episode ends with it).
    pub fallen: bool,
}

impl State {
    /// A state with every number zero and every flag false.
    pub const ZERO: State = State {
        base_pos: [0.0; 3],
        base_quat: [1.0, 0.0, 0.0, 0.0],
        base_rpy: [0.0; 3],
        base_lin_vel_world: [0.0; 3],
        base_ang_vel_world: [0.0; 3],
        base_lin_vel: [0.0; 3],
        base_ang_vel: [0.0; 3],
        base_height: 0.0,
        base_height_nominal: 0.0,
        projected_gravity: [0.0, 0.0, -1.0],
        num_joints: 0,
        joint_pos: [0.0; MAX_JOINTS],
        joint_vel: [0.0; MAX_JOINTS],
        joint_torque: [0.0; MAX_JOINTS],
        joint_pos_lower: [0.0; MAX_JOINTS],
        joint_pos_upper: [0.0; MAX_JOINTS],
        joint_vel_limit: [0.0; MAX_JOINTS],
        joint_effort_limit: [0.0; MAX_JOINTS],
        default_joint_pos: [0.0; MAX_JOINTS],
        num_feet: 0,
        foot_contact: [false; MAX_FEET],
        foot_first_contact: [false; MAX_FEET],
        foot_force: [[0.0; 3]; MAX_FEET],
        foot_pos: [[0.0; 3]; MAX_FEET],
        foot_vel: [[0.0; 3]; MAX_FEET],
        foot_height: [0.0; MAX_FEET],
        foot_air_time: [0.0; MAX_FEET],
        foot_last_air_time: [0.0; MAX_FEET],
        foot_contact_time: [0.0; MAX_FEET],
        body_contact: false,
        action: [0.0; MAX_JOINTS],
        last_action: [0.0; MAX_JOINTS],
        action_scale: 0.0,
        command: [0.0; 3],
        episode_time: 0.0,
        episode_length: 0.0,
        dt: 0.0,
        gait_phase: 0.0,
        gait_period: 0.0,
        terrain_level: 0,
        fallen: false,
    };
}
