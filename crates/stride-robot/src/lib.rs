//! Robots as data: a URDF plus a small `robot.toml`, parsed into plain structs that the simulator
//! builds its MuJoCo model from and that the reward prompt describes to the LLM.
//!
//! The URDF is the one source of truth for joints (names, order, axes, limits, effort, velocity) and
//! links (masses, inertias, collision shapes); `robot.toml` adds what URDF cannot say (base link, feet,
//! standing pose, PD gains). Loading is strict: every problem is one [`RobotError`] naming the file,
//! the element or field, and the reason.
//!
//! ```
//! let spec = stride_robot::RobotSpec::humanoid16();
//! assert_eq!(spec.robot.num_dofs(), 16);
//! assert!(spec.robot.total_mass() > 30.0);
//! println!("{}", spec.joint_table());
//! ```
#![warn(missing_docs)]

mod config;
mod error;
mod mirror;
mod robot;
mod spec;
mod urdf;

pub use config::{PdGainsFile, RobotConfig, RobotConfigFile};
pub use error::RobotError;
pub use mirror::JointMirror;
pub use robot::{Geometry, Inertial, Joint, JointKind, JointLimits, Link, Pose, Robot, Shape};
pub use spec::RobotSpec;
pub use urdf::{load_urdf, parse_urdf};

/// The most actuated joints a robot may have: the length of `State.joint_*` arrays.
pub const MAX_JOINTS: usize = 32;
/// The most feet a robot may have: the length of `State.foot_*` arrays.
pub const MAX_FEET: usize = 4;
