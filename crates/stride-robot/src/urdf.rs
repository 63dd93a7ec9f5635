//! URDF → [`Robot`]. Strict: anything stride cannot simulate faithfully is an error naming the line,
//! element and reason, never a silent default.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use roxmltree::{Document, Node};

use crate::error::RobotError;
use crate::robot::{Geometry, Inertial, Joint, JointKind, JointLimits, Link, Pose, Robot, Shape};

/// Parses URDF text; `path` is only used in error messages.
pub fn parse_urdf(text: &str, path: &Path) -> Result<Robot> {
    let doc = Document::parse(text).map_err(|e| RobotError::Xml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Parser {
        path: path.to_path_buf(),
        doc: &doc,
    }
    .robot()
}

/// Reads and parses a URDF file.
pub fn load_urdf(path: &Path) -> Result<Robot> {
    let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_urdf(&text, path)
}

struct Parser<'a, 'input> {
    path: PathBuf,
    doc: &'a Document<'input>,
}

type Result<T> = std::result::Result<T, RobotError>;

impl Parser<'_, '_> {
    fn err(&self, node: Node, reason: impl Into<String>) -> RobotError {
        RobotError::Urdf {
            path: self.path.clone(),
            line: self.doc.text_pos_at(node.range().start).row,
            element: node.tag_name().name().to_string(),
            reason: reason.into(),
        }
    }

    fn attr<'n>(&self, node: Node<'n, '_>, name: &str) -> Result<&'n str> {
        node.attribute(name)
            .ok_or_else(|| self.err(node, format!("missing attribute `{name}`")))
    }

    fn number(&self, node: Node, name: &str, text: &str) -> Result<f64> {
        match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(
                node,
                format!("attribute `{name}`: `{text}` is not a finite number"),
            )),
        }
    }

    fn positive(&self, node: Node, name: &str) -> Result<f64> {
        let v = self.number(node, name, self.attr(node, name)?)?;
        if v <= 0.0 {
            return Err(self.err(node, format!("attribute `{name}` must be > 0, got {v}")));
        }
        Ok(v)
    }

    fn triple(&self, node: Node, name: &str, default: [f64; 3]) -> Result<[f64; 3]> {
        let Some(text) = node.attribute(name) else {
            return Ok(default);
        };
        let parts: Vec<&str> = text.split_whitespace().collect();
        if parts.len() != 3 {
            return Err(self.err(
                node,
                format!("attribute `{name}` needs 3 numbers, got `{text}`"),
            ));
        }
        let mut out = [0.0; 3];
        for (o, p) in out.iter_mut().zip(parts) {
            *o = self.number(node, name, p)?;
        }
        Ok(out)
    }

    fn origin(&self, parent: Node) -> Result<Pose> {
        match child(parent, "origin") {
            None => Ok(Pose::default()),
            Some(o) => Ok(Pose {
                xyz: self.triple(o, "xyz", [0.0; 3])?,
                rpy: self.triple(o, "rpy", [0.0; 3])?,
            }),
        }
    }

    fn robot(&self) -> Result<Robot> {
        let root = self.doc.root_element();
        if root.tag_name().name() != "robot" {
            return Err(self.err(root, "the root element must be <robot>"));
        }
        let name = self.attr(root, "name")?.to_string();
        let mut links = Vec::new();
        let mut joints = Vec::new();
        let mut link_nodes = HashMap::new();
        for node in root.children().filter(Node::is_element) {
            match node.tag_name().name() {
                "link" => {
                    let link = self.link(node)?;
                    if link_nodes.insert(link.name.clone(), node).is_some() {
                        return Err(self.err(node, format!("duplicate link name `{}`", link.name)));
                    }
                    links.push(link);
                }
                "joint" => joints.push((node, self.joint(node)?)),
                // Materials, transmissions and simulator extensions do not change the dynamics we build.
                _ => {}
            }
        }
        if links.is_empty() {
            return Err(self.err(root, "the robot has no <link>"));
        }
        let mut joint_names = HashSet::new();
        let mut parent_of: HashMap<&str, &str> = HashMap::new();
        for (node, j) in &joints {
            if !joint_names.insert(j.name.as_str()) {
                return Err(self.err(*node, format!("duplicate joint name `{}`", j.name)));
            }
            for (role, l) in [("parent", &j.parent), ("child", &j.child)] {
                if !link_nodes.contains_key(l.as_str()) {
                    return Err(self.err(*node, format!("{role} link `{l}` is not defined")));
                }
            }
            if parent_of
                .insert(j.child.as_str(), j.parent.as_str())
                .is_some()
            {
                return Err(self.err(
                    *node,
                    format!("link `{}` has more than one parent joint", j.child),
                ));
            }
        }
        let roots: Vec<&Link> = links
            .iter()
            .filter(|l| !parent_of.contains_key(l.name.as_str()))
            .collect();
        if roots.len() != 1 {
            let names: Vec<&str> = roots.iter().map(|l| l.name.as_str()).collect();
            return Err(self.err(
                root,
                format!("the links must form one tree with one root; roots: {names:?}"),
            ));
        }
        // A cycle would leave some link unreachable from the root.
        for l in &links {
            let mut cur = l.name.as_str();
            let mut steps = 0;
            while let Some(p) = parent_of.get(cur) {
                cur = p;
                steps += 1;
                if steps > links.len() {
                    return Err(self.err(link_nodes[l.name.as_str()], "the joints form a cycle"));
                }
            }
        }
        let root_name = roots[0].name.clone();
        let robot = Robot {
            name,
            links,
            joints: joints.into_iter().map(|(_, j)| j).collect(),
            root: root_name,
        };
        if robot.num_dofs() == 0 {
            return Err(self.err(
                root,
                "the robot has no revolute or continuous joint to actuate",
            ));
        }
        Ok(robot)
    }

    fn link(&self, node: Node) -> Result<Link> {
        let name = self.attr(node, "name")?.to_string();
        let inertial = match child(node, "inertial") {
            None => None,
            Some(i) => {
                let mass_node = child(i, "mass").ok_or_else(|| self.err(i, "missing <mass>"))?;
                let mass = self.positive(mass_node, "value")?;
                let inn = child(i, "inertia").ok_or_else(|| self.err(i, "missing <inertia>"))?;
                let mut inertia = [0.0; 6];
                for (k, key) in ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"]
                    .iter()
                    .enumerate()
                {
                    inertia[k] = match inn.attribute(*key) {
                        Some(t) => self.number(inn, key, t)?,
                        None if k >= 3 => 0.0,
                        None => return Err(self.err(inn, format!("missing attribute `{key}`"))),
                    };
                }
                if inertia[..3].iter().any(|&d| d <= 0.0) {
                    return Err(self.err(inn, "principal moments ixx, iyy, izz must be > 0"));
                }
                Some(Inertial {
                    origin: self.origin(i)?,
                    mass,
                    inertia,
                })
            }
        };
        let mut collisions = Vec::new();
        for c in node.children().filter(|c| c.has_tag_name("collision")) {
            let g = child(c, "geometry").ok_or_else(|| self.err(c, "missing <geometry>"))?;
            collisions.push(Geometry {
                origin: self.origin(c)?,
                shape: self.shape(g)?,
            });
        }
        Ok(Link {
            name,
            inertial,
            collisions,
        })
    }

    fn shape(&self, geometry: Node) -> Result<Shape> {
        let mut shapes = geometry.children().filter(Node::is_element);
        let s = shapes
            .next()
            .ok_or_else(|| self.err(geometry, "empty <geometry>"))?;
        if shapes.next().is_some() {
            return Err(self.err(geometry, "<geometry> must hold exactly one shape"));
        }
        Ok(match s.tag_name().name() {
            "box" => {
                let size = self.triple(s, "size", [f64::NAN; 3])?;
                if s.attribute("size").is_none() || size.iter().any(|&v| v <= 0.0) {
                    return Err(self.err(s, "attribute `size` needs 3 positive side lengths"));
                }
                Shape::Box { size }
            }
            "cylinder" => Shape::Cylinder {
                radius: self.positive(s, "radius")?,
                length: self.positive(s, "length")?,
            },
            "capsule" => Shape::Capsule {
                radius: self.positive(s, "radius")?,
                length: self.positive(s, "length")?,
            },
            "sphere" => Shape::Sphere {
                radius: self.positive(s, "radius")?,
            },
            "mesh" => {
                let filename = self.attr(s, "filename")?;
                let filename = filename
                    .strip_prefix("package://")
                    .unwrap_or(filename)
                    .to_string();
                let scale = self.triple(s, "scale", [1.0; 3])?;
                Shape::Mesh { filename, scale }
            }
            other => {
                return Err(self.err(
                    s,
                    format!(
                        "unsupported shape `{other}` (use box, cylinder, capsule, sphere or mesh)"
                    ),
                ));
            }
        })
    }

    fn joint(&self, node: Node) -> Result<Joint> {
        let name = self.attr(node, "name")?.to_string();
        let kind = match self.attr(node, "type")? {
            "revolute" => JointKind::Revolute,
            "continuous" => JointKind::Continuous,
            "fixed" => JointKind::Fixed,
            other => {
                return Err(self.err(
                    node,
                    format!("joint `{name}`: unsupported type `{other}` (stride supports revolute, continuous and fixed)"),
                ));
            }
        };
        let link_attr = |tag: &str| -> Result<String> {
            let n = child(node, tag)
                .ok_or_else(|| self.err(node, format!("joint `{name}`: missing <{tag}>")))?;
            Ok(self.attr(n, "link")?.to_string())
        };
        let (parent, child_link) = (link_attr("parent")?, link_attr("child")?);
        let axis = match child(node, "axis") {
            None => [1.0, 0.0, 0.0],
            Some(a) => {
                let v = self.triple(a, "xyz", [1.0, 0.0, 0.0])?;
                let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if n < 1e-9 {
                    return Err(self.err(a, format!("joint `{name}`: the axis must not be zero")));
                }
                [v[0] / n, v[1] / n, v[2] / n]
            }
        };
        let limits = match (kind, child(node, "limit")) {
            (JointKind::Fixed, _) => JointLimits {
                lower: 0.0,
                upper: 0.0,
                effort: 0.0,
                velocity: 0.0,
            },
            (_, None) => {
                return Err(self.err(node, format!("joint `{name}`: missing <limit> (effort and velocity are needed for actuators)")));
            }
            (_, Some(l)) => {
                let (lower, upper) = if kind == JointKind::Continuous {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    let lo = self.number(l, "lower", l.attribute("lower").unwrap_or("0"))?;
                    let hi = self.number(l, "upper", l.attribute("upper").unwrap_or("0"))?;
                    if lo >= hi {
                        return Err(self.err(
                            l,
                            format!("joint `{name}`: lower ({lo}) must be below upper ({hi})"),
                        ));
                    }
                    (lo, hi)
                };
                JointLimits {
                    lower,
                    upper,
                    effort: self.positive(l, "effort")?,
                    velocity: self.positive(l, "velocity")?,
                }
            }
        };
        let (mut damping, mut friction) = (0.0, 0.0);
        if let Some(d) = child(node, "dynamics") {
            for (key, out) in [("damping", &mut damping), ("friction", &mut friction)] {
                if let Some(t) = d.attribute(key) {
                    *out = self.number(d, key, t)?;
                    if *out < 0.0 {
                        return Err(self.err(d, format!("attribute `{key}` must be >= 0")));
                    }
                }
            }
        }
        Ok(Joint {
            name,
            kind,
            parent,
            child: child_link,
            origin: self.origin(node)?,
            axis,
            limits,
            damping,
            friction,
        })
    }
}

fn child<'a, 'i>(node: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    node.children().find(|c| c.has_tag_name(tag))
}
