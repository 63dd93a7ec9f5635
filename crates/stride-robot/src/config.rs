//! `robot.toml`: what a URDF does not say — which link is the base, which are feet, the standing pose,
//! PD gains and action scale. Parsed raw ([`RobotConfigFile`]), then resolved per actuated joint
//! against the URDF ([`RobotConfig`]), so a typo in a joint name is an error, not a zero.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::RobotError;
use crate::robot::Robot;

/// `robot.toml` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfigFile {
    /// Name of the floating-base link; must be the URDF's root link.
    pub base_link: String,
    /// Links whose ground contacts count as foot contacts, in `State.foot_*` order (left first).
    pub feet: Vec<String>,
    /// PD target = default pose + `action_scale` × action \[rad per unit action\]. Default 0.25.
    #[serde(default = "default_action_scale")]
    pub action_scale: f64,
    /// Armature added to every actuated joint \[kg·m²\]. Default 0.01.
    #[serde(default = "default_armature")]
    pub armature: f64,
    /// Base height above the terrain under which the robot counts as fallen \[m\]. Default 0.4.
    #[serde(default = "default_fall_height")]
    pub fall_height: f64,
    /// Standing pose by joint name \[rad\]; joints not named are 0.
    #[serde(default)]
    pub default_pose: BTreeMap<String, f64>,
    /// PD gains by joint-name pattern.
    pub pd: PdGainsFile,
    /// Free text for the LLM: sign conventions and anything else a reward writer should know.
    #[serde(default)]
    pub notes: String,
}

/// `[pd]` of `robot.toml`: gains keyed by a substring of joint names; the longest matching key wins.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdGainsFile {
    /// Proportional gain \[N·m/rad\].
    pub stiffness: BTreeMap<String, f64>,
    /// Derivative gain \[N·m·s/rad\].
    pub damping: BTreeMap<String, f64>,
}

fn default_action_scale() -> f64 {
    0.25
}
fn default_armature() -> f64 {
    0.01
}
fn default_fall_height() -> f64 {
    0.4
}

/// The robot configuration resolved against a [`Robot`]: one value per actuated joint, in URDF order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotConfig {
    /// The floating-base link (the URDF root).
    pub base_link: String,
    /// Foot link names, in `State.foot_*` order.
    pub feet: Vec<String>,
    /// \[rad per unit action\]
    pub action_scale: f64,
    /// \[kg·m²\]
    pub armature: f64,
    /// \[m\]
    pub fall_height: f64,
    /// Standing pose per actuated joint \[rad\].
    pub default_pose: Vec<f64>,
    /// Proportional gain per actuated joint \[N·m/rad\].
    pub kp: Vec<f64>,
    /// Derivative gain per actuated joint \[N·m·s/rad\].
    pub kd: Vec<f64>,
    /// Notes for the LLM (sign conventions).
    pub notes: String,
}

impl RobotConfigFile {
    /// Parses TOML text; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RobotError> {
        toml::from_str(text).map_err(|e| RobotError::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Checks every field against the robot and resolves per-joint values.
    pub fn resolve(&self, robot: &Robot, path: &Path) -> Result<RobotConfig, RobotError> {
        let bad = |message: String| RobotError::Config {
            path: path.to_path_buf(),
            message,
        };
        if self.base_link != robot.root {
            return Err(bad(format!(
                "base_link: `{}` must be the URDF's root link `{}`",
                self.base_link, robot.root
            )));
        }
        if self.feet.is_empty() || self.feet.len() > crate::MAX_FEET {
            return Err(bad(format!(
                "feet: needs 1 to {} link names, got {}",
                crate::MAX_FEET,
                self.feet.len()
            )));
        }
        for f in &self.feet {
            match robot.link(f) {
                None => return Err(bad(format!("feet: no link named `{f}` in the URDF"))),
                Some(l) if l.collisions.is_empty() => {
                    return Err(bad(format!(
                        "feet: link `{f}` has no collision geometry to touch the ground"
                    )));
                }
                Some(_) => {}
            }
        }
        for (name, v, lo, hi) in [
            ("action_scale", self.action_scale, 1e-6, 10.0),
            ("armature", self.armature, 0.0, 10.0),
            ("fall_height", self.fall_height, 0.0, 100.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(bad(format!("{name}: {v} is outside [{lo}, {hi}]")));
            }
        }
        for (name, q) in &self.default_pose {
            let Some(j) = robot.actuated_joints().find(|j| &j.name == name) else {
                return Err(bad(format!(
                    "default_pose.{name}: no actuated joint of that name"
                )));
            };
            if !q.is_finite() || *q < j.limits.lower || *q > j.limits.upper {
                return Err(bad(format!(
                    "default_pose.{name}: {q} rad is outside the joint limits [{}, {}]",
                    j.limits.lower, j.limits.upper
                )));
            }
        }
        let gains = |table: &BTreeMap<String, f64>, field: &str| -> Result<Vec<f64>, RobotError> {
            for (k, v) in table {
                if !v.is_finite() || *v < 0.0 {
                    return Err(bad(format!(
                        "pd.{field}.{k}: {v} must be a finite number >= 0"
                    )));
                }
            }
            robot
                .actuated_joints()
                .map(|j| {
                    table
                        .iter()
                        .filter(|(k, _)| j.name.contains(k.as_str()))
                        .max_by_key(|(k, _)| k.len())
                        .map(|(_, v)| *v)
                        .ok_or_else(|| {
                            bad(format!("pd.{field}: no key matches joint `{}`", j.name))
                        })
                })
                .collect()
        };
        Ok(RobotConfig {
            base_link: self.base_link.clone(),
            feet: self.feet.clone(),
            action_scale: self.action_scale,
            armature: self.armature,
            fall_height: self.fall_height,
            default_pose: robot
                .actuated_joints()
                .map(|j| self.default_pose.get(&j.name).copied().unwrap_or(0.0))
                .collect(),
            kp: gains(&self.pd.stiffness, "stiffness")?,
            kd: gains(&self.pd.damping, "damping")?,
            notes: self.notes.trim().to_string(),
        })
    }
}
