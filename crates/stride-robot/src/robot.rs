//! The parsed robot: links and joints as plain data, in URDF order.

use glam::{DMat3, DQuat, DVec3};
use serde::Serialize;

/// A rigid transform from a parent frame, as URDF `<origin xyz rpy>` writes it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    /// Translation in the parent frame \[m\].
    pub xyz: [f64; 3],
    /// Fixed-axis roll, pitch, yaw \[rad\] (URDF convention: R = Rz(yaw)·Ry(pitch)·Rx(roll)).
    pub rpy: [f64; 3],
}

impl Default for Pose {
    fn default() -> Self {
        Pose {
            xyz: [0.0; 3],
            rpy: [0.0; 3],
        }
    }
}

impl Pose {
    /// The rotation as a unit quaternion.
    pub fn quat(&self) -> DQuat {
        let [r, p, y] = self.rpy;
        DQuat::from_rotation_z(y) * DQuat::from_rotation_y(p) * DQuat::from_rotation_x(r)
    }

    /// The translation as a vector.
    pub fn translation(&self) -> DVec3 {
        DVec3::from_array(self.xyz)
    }
}

/// A collision or visual shape.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Shape {
    /// Full side lengths \[m\].
    Box {
        /// x, y, z side lengths \[m\].
        size: [f64; 3],
    },
    /// Cylinder along the local z axis.
    Cylinder {
        /// \[m\]
        radius: f64,
        /// Full length \[m\].
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// \[m\]
        radius: f64,
    },
    /// Capsule along the local z axis (the `<capsule>` extension of urdf-rs and Drake).
    Capsule {
        /// \[m\]
        radius: f64,
        /// Length of the cylindrical part, without the caps \[m\].
        length: f64,
    },
    /// A mesh file (STL or OBJ), resolved against the robot folder.
    Mesh {
        /// Absolute or robot-folder-relative path (`package://` prefixes are stripped).
        filename: String,
        /// Per-axis scale.
        scale: [f64; 3],
    },
}

/// A shape placed in its link's frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Geometry {
    /// Placement in the link frame.
    pub origin: Pose,
    /// The shape.
    pub shape: Shape,
}

/// Mass properties of a link, about its centre of mass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Inertial {
    /// Centre-of-mass frame in the link frame.
    pub origin: Pose,
    /// \[kg\]
    pub mass: f64,
    /// ixx, iyy, izz, ixy, ixz, iyz in the centre-of-mass frame \[kg·m²\].
    pub inertia: [f64; 6],
}

/// A rigid body of the robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Link {
    /// Unique link name.
    pub name: String,
    /// Mass properties; `None` for a massless link (allowed only if it is fixed to a massive one).
    pub inertial: Option<Inertial>,
    /// Collision shapes.
    pub collisions: Vec<Geometry>,
}

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Hinge with position limits.
    Revolute,
    /// Hinge without position limits.
    Continuous,
    /// Rigid connection; the child is welded to the parent.
    Fixed,
}

/// Limits from `<limit>`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointLimits {
    /// Lower position limit \[rad\] (−∞ for continuous joints).
    pub lower: f64,
    /// Upper position limit \[rad\] (+∞ for continuous joints).
    pub upper: f64,
    /// Maximum torque \[N·m\].
    pub effort: f64,
    /// Maximum speed \[rad/s\].
    pub velocity: f64,
}

/// A joint between two links.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Joint {
    /// Unique joint name.
    pub name: String,
    /// Revolute, continuous or fixed.
    pub kind: JointKind,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// Child frame in the parent frame at zero joint angle.
    pub origin: Pose,
    /// Unit rotation axis in the joint (child) frame.
    pub axis: [f64; 3],
    /// Limits; present for every actuated joint.
    pub limits: JointLimits,
    /// Viscous damping \[N·m·s/rad\].
    pub damping: f64,
    /// Dry (Coulomb) friction \[N·m\].
    pub friction: f64,
}

impl Joint {
    /// Whether the joint has a degree of freedom (revolute or continuous).
    pub fn is_actuated(&self) -> bool {
        self.kind != JointKind::Fixed
    }
}

/// A robot parsed from a URDF: links and joints in document order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Robot {
    /// `<robot name>`.
    pub name: String,
    /// All links, in document order.
    pub links: Vec<Link>,
    /// All joints, fixed ones included, in document order.
    pub joints: Vec<Joint>,
    /// The link no joint has as child.
    pub root: String,
}

impl Robot {
    /// The joints with a degree of freedom, in URDF order: the order of actions, `State.joint_*` and
    /// the MuJoCo actuators.
    pub fn actuated_joints(&self) -> impl Iterator<Item = &Joint> {
        self.joints.iter().filter(|j| j.is_actuated())
    }

    /// Number of actuated joints.
    pub fn num_dofs(&self) -> usize {
        self.actuated_joints().count()
    }

    /// Index of an actuated joint by name.
    pub fn dof_index(&self, name: &str) -> Option<usize> {
        self.actuated_joints().position(|j| j.name == name)
    }

    /// A link by name.
    pub fn link(&self, name: &str) -> Option<&Link> {
        self.links.iter().find(|l| l.name == name)
    }

    /// The joints whose parent is `link`, in document order.
    pub fn child_joints<'a>(&'a self, link: &'a str) -> impl Iterator<Item = &'a Joint> + 'a {
        self.joints.iter().filter(move |j| j.parent == link)
    }

    /// Total mass of all links \[kg\].
    pub fn total_mass(&self) -> f64 {
        self.links
            .iter()
            .filter_map(|l| l.inertial)
            .map(|i| i.mass)
            .sum()
    }

    /// World pose of every link with all joints at the given angles (by actuated index; missing → 0)
    /// and the root at the origin, in `links` order.
    pub fn link_poses(&self, joint_angles: &[f64]) -> Vec<(DVec3, DQuat)> {
        let mut poses = vec![(DVec3::ZERO, DQuat::IDENTITY); self.links.len()];
        let index = |name: &str| self.links.iter().position(|l| l.name == name);
        let mut stack = vec![self.root.as_str()];
        let mut dof = std::collections::HashMap::new();
        for (i, j) in self.actuated_joints().enumerate() {
            dof.insert(j.name.as_str(), joint_angles.get(i).copied().unwrap_or(0.0));
        }
        while let Some(parent) = stack.pop() {
            let Some(pi) = index(parent) else { continue };
            let (ppos, prot) = poses[pi];
            for j in self.child_joints(parent) {
                let Some(ci) = index(&j.child) else { continue };
                let q = dof.get(j.name.as_str()).copied().unwrap_or(0.0);
                let rot =
                    prot * j.origin.quat() * DQuat::from_axis_angle(DVec3::from_array(j.axis), q);
                poses[ci] = (ppos + prot * j.origin.translation(), rot);
                stack.push(&j.child);
            }
        }
        poses
    }

    /// Lowest and highest z of all primitive collision shapes at the given pose (meshes are skipped:
    /// their extent is known only once MuJoCo loads them) \[m\], root at the origin.
    pub fn vertical_extent(&self, joint_angles: &[f64]) -> (f64, f64) {
        let poses = self.link_poses(joint_angles);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (link, (pos, rot)) in self.links.iter().zip(poses) {
            for g in &link.collisions {
                let gpos = pos + rot * g.origin.translation();
                let grot = DMat3::from_quat(rot * g.origin.quat());
                let half_z = match g.shape {
                    Shape::Box { size } => {
                        let h = DVec3::from_array(size) * 0.5;
                        (0..3).map(|c| grot.row(2)[c].abs() * h[c]).sum::<f64>()
                    }
                    Shape::Sphere { radius } => radius,
                    Shape::Capsule { radius, length } => {
                        grot.z_axis.z.abs() * length / 2.0 + radius
                    }
                    Shape::Cylinder { radius, length } => {
                        let c = grot.z_axis.z.abs();
                        c * length / 2.0 + (1.0 - c * c).max(0.0).sqrt() * radius
                    }
                    Shape::Mesh { .. } => continue,
                };
                lo = lo.min(gpos.z - half_z);
                hi = hi.max(gpos.z + half_z);
            }
        }
        (lo, hi)
    }
}
