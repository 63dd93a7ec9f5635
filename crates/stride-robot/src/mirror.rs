//! The robot's left–right mirror image, read from its URDF: which actuated joint is each joint's
//! counterpart (names in pairs: `left`/`right`, `l_`/`r_`, `_l`/`_r`), and whether its angle keeps or
//! flips sign in the mirror — found from the joint axes in the root frame, so it holds for any
//! robot whose two sides are mirror images in the sagittal (x–z) plane.
//!
//! Mirroring in the plane y = 0 maps a rotation about axis `a` by `q` to a rotation about `-M·a`
//! by `q`, with `M = diag(1, −1, 1)`: a counterpart whose axis is `−M·a` keeps the angle (pitch
//! joints), one whose axis is `M·a` flips it (roll and yaw joints).

use glam::DVec3;

use crate::error::RobotError;
use crate::spec::RobotSpec;

/// Each actuated joint's mirror counterpart (its own index for a joint on the midline) and the
/// sign its angle takes in the mirror image, by actuated index.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMirror {
    /// `(counterpart index, sign)` for each actuated joint.
    pub joints: Vec<(usize, f64)>,
}

const SIDE_TOKENS: [(&str, &str); 3] = [("left", "right"), ("Left", "Right"), ("LEFT", "RIGHT")];
const SIDE_AFFIXES: [(&str, &str); 2] = [("l", "r"), ("L", "R")];

/// The name of the joint on the other side, if `name` says which side it is on.
fn other_side(name: &str) -> Option<String> {
    for (a, b) in SIDE_TOKENS {
        if name.contains(a) {
            return Some(name.replace(a, b));
        }
        if name.contains(b) {
            return Some(name.replace(b, a));
        }
    }
    let parts: Vec<&str> = name.split('_').collect();
    for (a, b) in SIDE_AFFIXES {
        if let Some(i) = parts.iter().position(|p| *p == a || *p == b) {
            let mut p = parts.clone();
            p[i] = if parts[i] == a { b } else { a };
            return Some(p.join("_"));
        }
    }
    None
}

impl RobotSpec {
    /// The joints' mirror map, or an error naming the joint whose name, axis, limits or standing
    /// angle has no mirror image.
    pub fn mirror(&self) -> Result<JointMirror, RobotError> {
        let err = |message: String| RobotError::Config {
            path: self
                .dir
                .clone()
                .unwrap_or_else(|| "robots/humanoid16".into())
                .join("robot.urdf"),
            message: format!("no left-right mirror: {message}"),
        };
        let robot = &self.robot;
        let joints: Vec<_> = robot.actuated_joints().collect();
        let poses = robot.link_poses(&[]);
        let link_index = |name: &str| robot.links.iter().position(|l| l.name == name);
        let axes: Vec<DVec3> = joints
            .iter()
            .map(|j| {
                let parent = link_index(&j.parent).map_or(glam::DQuat::IDENTITY, |i| poses[i].1);
                (parent * j.origin.quat() * DVec3::from_array(j.axis)).normalize()
            })
            .collect();
        let mut out = Vec::with_capacity(joints.len());
        for (i, j) in joints.iter().enumerate() {
            let m = match other_side(&j.name) {
                None => i,
                Some(other) => robot.dof_index(&other).ok_or_else(|| {
                    err(format!(
                        "joint `{}` has no counterpart `{other}` among the actuated joints",
                        j.name
                    ))
                })?,
            };
            let reflected = axes[i] * DVec3::new(1.0, -1.0, 1.0);
            let sign = if (axes[m] + reflected).length() < 1e-6 {
                1.0
            } else if (axes[m] - reflected).length() < 1e-6 {
                -1.0
            } else {
                return Err(err(format!(
                    "the axis of `{}` {:?} is not the mirror image of the axis of `{}` {:?}",
                    joints[m].name,
                    axes[m].to_array(),
                    j.name,
                    axes[i].to_array()
                )));
            };
            let (li, lm) = (&j.limits, &joints[m].limits);
            let (lo, hi) = if sign > 0.0 {
                (li.lower, li.upper)
            } else {
                (-li.upper, -li.lower)
            };
            let default = self.config.default_pose[i] * sign;
            if (lo - lm.lower).abs() > 1e-6
                || (hi - lm.upper).abs() > 1e-6
                || (default - self.config.default_pose[m]).abs() > 1e-6
            {
                return Err(err(format!(
                    "the limits or standing angle of `{}` are not the mirror image of those of `{}`",
                    joints[m].name, j.name
                )));
            }
            out.push((m, sign));
        }
        Ok(JointMirror { joints: out })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_humanoid_pairs_its_sides_and_flips_roll_and_yaw_only() {
        let spec = RobotSpec::humanoid16();
        let m = spec.mirror().unwrap();
        let names: Vec<&str> = spec
            .robot
            .actuated_joints()
            .map(|j| j.name.as_str())
            .collect();
        for (i, &(k, sign)) in m.joints.iter().enumerate() {
            let (a, b) = (names[i], names[k]);
            assert_eq!(
                a.replace("left", "right"),
                b.replace("left", "right"),
                "{a} ↔ {b}"
            );
            assert_ne!(a, b, "every humanoid16 joint has a counterpart");
            let flips = a.contains("roll") || a.contains("yaw");
            assert_eq!(sign, if flips { -1.0 } else { 1.0 }, "{a}");
            assert_eq!(
                m.joints[k],
                (i, sign),
                "the mirror of the mirror is the joint"
            );
        }
    }

    #[test]
    fn side_names_pair_in_every_spelling() {
        assert_eq!(other_side("left_knee").as_deref(), Some("right_knee"));
        assert_eq!(other_side("RightHip").as_deref(), Some("LeftHip"));
        assert_eq!(other_side("l_ankle_roll").as_deref(), Some("r_ankle_roll"));
        assert_eq!(other_side("hip_R").as_deref(), Some("hip_L"));
        assert_eq!(other_side("waist_yaw"), None);
        assert_eq!(other_side("roll_link"), None);
    }

    #[test]
    fn a_robot_whose_sides_differ_has_no_mirror() {
        let mut spec = RobotSpec::humanoid16();
        let j = spec
            .robot
            .joints
            .iter_mut()
            .find(|j| j.name == "right_hip_roll")
            .unwrap();
        j.limits.upper = 0.5;
        let e = spec.mirror().unwrap_err().to_string();
        assert!(
            e.contains("right_hip_roll") && e.contains("left_hip_roll"),
            "{e}"
        );
        let mut spec = RobotSpec::humanoid16();
        spec.robot
            .joints
            .iter_mut()
            .find(|j| j.name == "left_knee")
            .unwrap()
            .axis = [1.0, 0.0, 0.0];
        let e = spec.mirror().unwrap_err().to_string();
        assert!(e.contains("axis") && e.contains("knee"), "{e}");
    }
}
