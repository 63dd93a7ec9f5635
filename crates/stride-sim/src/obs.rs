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

use std::ops::Range;

use serde::Serialize;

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

/// One named block of the observation vector, for whoever feeds a deployed policy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObsBlock {
    /// Block name (see the table in this module's docs).
    pub name: &'static str,
    /// Indices of the block in the observation vector.
    #[serde(flatten)]
    pub range: Range<usize>,
    /// Factor each entry is multiplied by, one per entry.
    pub scale: Vec<f64>,
}

/// The blocks of the observation for `n` joints, in order, tiling `0..observation_size(n)`: the
/// table in this module's docs, as data (checked against [`write_observation`] by the tests).
pub fn observation_layout(n: usize) -> Vec<ObsBlock> {
    let blocks: [(&'static str, Vec<f64>); 8] = [
        ("projected_gravity", vec![1.0; 3]),
        ("base_ang_vel", vec![ANG_VEL_SCALE; 3]),
        ("base_lin_vel", vec![LIN_VEL_SCALE; 3]),
        ("joint_pos_minus_default", vec![1.0; n]),
        ("joint_vel", vec![JOINT_VEL_SCALE; n]),
        ("last_action", vec![1.0; n]),
        (
            "command_vx_vy_yaw_rate",
            vec![LIN_VEL_SCALE, LIN_VEL_SCALE, ANG_VEL_SCALE],
        ),
        ("gait_clock_sin_cos", vec![1.0; 2]),
    ];
    let mut start = 0;
    blocks
        .into_iter()
        .map(|(name, scale)| {
            let range = start..start + scale.len();
            start = range.end;
            ObsBlock { name, range, scale }
        })
        .collect()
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

/// The observation's left–right mirror image as a signed permutation: entry `i` of the mirrored
/// observation is `sign · obs[source]` for `(source, sign) = map[i]`. Polar vectors (gravity,
/// linear velocity) flip their y component, axial ones (angular velocity) their x and z, the
/// command its lateral speed and yaw rate, joint blocks swap sides by `joints` (from
/// `RobotSpec::mirror`), and the gait clock moves half a period, so the foot that the clock puts in
/// stance swaps sides with the legs.
pub fn mirror_observation(joints: &[(usize, f64)]) -> Vec<(usize, f32)> {
    let n = joints.len();
    let mut map = Vec::with_capacity(observation_size(n));
    map.extend([(0, 1.0), (1, -1.0), (2, 1.0)]);
    map.extend([(3, -1.0), (4, 1.0), (5, -1.0)]);
    map.extend([(6, 1.0), (7, -1.0), (8, 1.0)]);
    for block in 0..3 {
        let base = 9 + block * n;
        map.extend(joints.iter().map(|&(k, s)| (base + k, s as f32)));
    }
    let c = 9 + 3 * n;
    map.extend([(c, 1.0), (c + 1, -1.0), (c + 2, -1.0)]);
    map.extend([(c + 3, -1.0), (c + 4, -1.0)]);
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mirrored_observation_is_the_observation_of_the_mirrored_state() {
        // Two joints that swap sides (a roll pair, sign −1) and one on the midline (pitch, +1).
        let joints = [(1, -1.0), (0, -1.0), (2, 1.0)];
        let n = joints.len();
        let mut s = State::ZERO;
        s.num_joints = n as u32;
        s.projected_gravity = [0.1, -0.2, -0.9];
        s.base_ang_vel = [1.0, 2.0, 3.0];
        s.base_lin_vel = [-1.0, 0.5, 0.25];
        s.joint_pos[..3].copy_from_slice(&[0.3, -0.1, 0.2]);
        s.joint_vel[..3].copy_from_slice(&[2.0, 1.0, -4.0]);
        s.action[..3].copy_from_slice(&[0.5, 0.25, -0.125]);
        s.command = [1.5, -0.5, 0.7];
        s.gait_phase = 0.125;
        // The same state seen in the mirror y → −y, by hand.
        let mut m = s;
        m.projected_gravity = [0.1, 0.2, -0.9];
        m.base_ang_vel = [-1.0, 2.0, -3.0];
        m.base_lin_vel = [-1.0, -0.5, 0.25];
        m.joint_pos[..3].copy_from_slice(&[0.1, -0.3, 0.2]);
        m.joint_vel[..3].copy_from_slice(&[-1.0, -2.0, -4.0]);
        m.action[..3].copy_from_slice(&[-0.25, -0.5, -0.125]);
        m.command = [1.5, 0.5, -0.7];
        m.gait_phase = 0.625;
        let (mut o, mut want) = (
            vec![0.0f32; observation_size(n)],
            vec![0.0f32; observation_size(n)],
        );
        write_observation(&s, &mut o);
        write_observation(&m, &mut want);
        let map = mirror_observation(&joints);
        let got: Vec<f32> = map.iter().map(|&(k, sign)| sign * o[k]).collect();
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!((g - w).abs() < 1e-6, "entry {i}: {g} against {w}");
        }
    }

    #[test]
    fn layout_matches_the_written_observation() {
        let n = 5;
        let mut s = State::ZERO;
        s.num_joints = n as u32;
        s.projected_gravity = [0.1, -0.2, -0.9];
        s.base_ang_vel = [1.0, 2.0, 3.0];
        s.base_lin_vel = [-1.0, 0.5, 0.25];
        for i in 0..n {
            s.joint_pos[i] = 0.3 * i as f64;
            s.default_joint_pos[i] = 0.1;
            s.joint_vel[i] = 2.0 - i as f64;
            s.action[i] = -0.5 * i as f64;
        }
        s.command = [1.5, -0.5, 0.7];
        s.gait_phase = 0.125;
        let mut out = vec![0.0f32; observation_size(n)];
        write_observation(&s, &mut out);
        let layout = observation_layout(n);
        assert_eq!(layout.last().unwrap().range.end, out.len());
        let sin_cos = [
            (0.25 * std::f64::consts::PI).sin(),
            (0.25 * std::f64::consts::PI).cos(),
        ];
        let raw: Vec<Vec<f64>> = vec![
            s.projected_gravity.to_vec(),
            s.base_ang_vel.to_vec(),
            s.base_lin_vel.to_vec(),
            (0..n).map(|i| s.joint_pos[i] - 0.1).collect(),
            s.joint_vel[..n].to_vec(),
            s.action[..n].to_vec(),
            s.command.to_vec(),
            sin_cos.to_vec(),
        ];
        for (b, raw) in layout.iter().zip(raw) {
            let want: Vec<f32> = raw
                .iter()
                .zip(&b.scale)
                .map(|(x, k)| (x * k) as f32)
                .collect();
            assert_eq!(&out[b.range.clone()], &want[..], "block {}", b.name);
        }
        let json = serde_json::to_value(&layout[1]).unwrap();
        assert_eq!(json["start"], 3);
        assert_eq!(json["end"], 6);
    }
}
