//! A robot folder (`robot.urdf` + `robot.toml`) loaded and checked as a whole.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use crate::config::{RobotConfig, RobotConfigFile};
use crate::error::RobotError;
use crate::robot::Robot;
use crate::urdf::parse_urdf;

const HUMANOID16_URDF: &str = include_str!("../../../robots/humanoid16/robot.urdf");
const HUMANOID16_TOML: &str = include_str!("../../../robots/humanoid16/robot.toml");

/// A robot and its resolved configuration, ready to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// The parsed URDF.
    pub robot: Robot,
    /// `robot.toml`, resolved per actuated joint.
    pub config: RobotConfig,
    /// Folder that relative mesh paths are resolved against (`None` for the built-in robot).
    pub dir: Option<PathBuf>,
}

impl RobotSpec {
    /// The shipped 16-DoF humanoid (`robots/humanoid16`), compiled into the binary.
    pub fn humanoid16() -> Self {
        Self::from_texts(
            HUMANOID16_URDF,
            HUMANOID16_TOML,
            Path::new("robots/humanoid16"),
            None,
        )
        .expect("the shipped humanoid16 robot is valid (checked by tests)")
    }

    /// Loads `DIR/robot.urdf` and `DIR/robot.toml`.
    pub fn load(dir: &Path) -> Result<Self, RobotError> {
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read_to_string(&path).map_err(|source| RobotError::Io { path, source })
        };
        let (urdf, toml) = (read("robot.urdf")?, read("robot.toml")?);
        Self::from_texts(&urdf, &toml, dir, Some(dir.to_path_buf()))
    }

    fn from_texts(
        urdf: &str,
        toml: &str,
        dir: &Path,
        mesh_dir: Option<PathBuf>,
    ) -> Result<Self, RobotError> {
        let robot = parse_urdf(urdf, &dir.join("robot.urdf"))?;
        if robot.num_dofs() > crate::MAX_JOINTS {
            return Err(RobotError::Config {
                path: dir.join("robot.urdf"),
                message: format!(
                    "{} actuated joints; stride supports at most {}",
                    robot.num_dofs(),
                    crate::MAX_JOINTS
                ),
            });
        }
        let toml_path = dir.join("robot.toml");
        let config = RobotConfigFile::parse(toml, &toml_path)?.resolve(&robot, &toml_path)?;
        Ok(RobotSpec {
            robot,
            config,
            dir: mesh_dir,
        })
    }

    /// The joint table the LLM reads: index, name, axis, limits, default angle, effort, velocity, gains.
    pub fn joint_table(&self) -> String {
        let mut out = String::from(
            "| idx | joint | axis | lower [rad] | upper [rad] | default [rad] | effort [N*m] | velocity [rad/s] | kp | kd |\n\
             |---|---|---|---|---|---|---|---|---|---|\n",
        );
        let c = &self.config;
        for (i, j) in self.robot.actuated_joints().enumerate() {
            let [x, y, z] = j.axis;
            let _ = writeln!(
                out,
                "| {i} | {} | ({x:+.0} {y:+.0} {z:+.0}) | {:.2} | {:.2} | {:.2} | {:.0} | {:.0} | {:.0} | {:.1} |",
                j.name,
                j.limits.lower,
                j.limits.upper,
                c.default_pose[i],
                j.limits.effort,
                j.limits.velocity,
                c.kp[i],
                c.kd[i]
            );
        }
        out
    }

    /// The link table: name, mass, and which links are the base and the feet.
    pub fn link_table(&self) -> String {
        let mut out = String::from("| link | mass [kg] | role |\n|---|---|---|\n");
        for l in &self.robot.links {
            let role = if l.name == self.config.base_link {
                "base".to_string()
            } else if let Some(i) = self.config.feet.iter().position(|f| f == &l.name) {
                format!("foot {i}")
            } else {
                String::new()
            };
            let _ = writeln!(
                out,
                "| {} | {:.2} | {role} |",
                l.name,
                l.inertial.map_or(0.0, |i| i.mass)
            );
        }
        out
    }

    /// Height of the robot standing in its default pose: highest minus lowest collision point \[m\].
    pub fn standing_height(&self) -> f64 {
        let (lo, hi) = self.robot.vertical_extent(&self.config.default_pose);
        hi - lo
    }
}
