//! The policy's observation vector, assembled from [`State`].
//!
//! Layout (n = number of joints), legged_gym scales so every block is of order 1 before the
//! trainer's running normaliser sees it:
//!
//! | slice | content | scale |
//! |---|---|---|
//! | 0..3 | projected gravity (body frame) | 1 |
//! | 3..6 | base angular velocity (body frame) | 0.25 |
//! | 6..9 | base linear velocity (body frame) | 2.0 |
//! | 9..9+n | joint position − default | 1 |
//! | 9+n..9+2n | joint velocity | 0.05 |
//! | 9+2n..9+3n | the action applied in the step just taken | 1 |
//! | 9+3n..12+3n | command (vx, vy, yaw rate) | 2, 2, 0.25 |
//! | 12+3n..14+3n | gait clock sin(2π·phase), cos(2π·phase) | 1 |

use crate::state::State;

/// Angular velocity scale.
pub const ANG_VEL_SCALE: f64 = 0.25;
/// Linear velocity scale.
pub const LIN_VEL_SCALE: f64 = 2.0;
/// Joint velocity scale.
pub const JOINT_VEL_SCALE: f64 = 0.05;

/// Observation size for `n` joints.
pub fn observation_size(n: usize) -> usize {
    14 + 3 * n
}

/// Writes the observation of `s` into `out` (length [`observation_size`]).
pub fn write_observation(s: &State, out: &mut [f32]) {
    let n = s.num_joints as usize;
    debug_assert_eq!(out.len(), observation_size(n));
    let mut k = 0;
    let mut put = |v: f64| {
        out[k] = v as f32;
        k += 1;
    };
    s.projected_gravity.iter().for_each(|&v| put(v));
    s.base_ang_vel.iter().for_each(|&v| put(v * ANG_VEL_SCALE));
    s.base_lin_vel.iter().for_each(|&v| put(v * LIN_VEL_SCALE));
    (0..n).for_each(|i| put(s.joint_pos[i] - s.default_joint_pos[i]));
    (0..n).for_each(|i| put(s.joint_vel[i] * JOINT_VEL_SCALE));
    (0..n).for_each(|i| put(s.action[i]));
    put(s.command[0] * LIN_VEL_SCALE);
    put(s.command[1] * LIN_VEL_SCALE);
    put(s.command[2] * ANG_VEL_SCALE);
    let phase = std::f64::consts::TAU * s.gait_phase;
    put(phase.sin());
    put(phase.cos());
}
