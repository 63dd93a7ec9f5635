//! URDF robot + terrain → MJCF text that MuJoCo compiles.
//!
//! We write MJCF ourselves rather than letting MuJoCo parse the URDF because URDF cannot say what
//! the simulation needs: a free base, position actuators from the effort limits, armature, the
//! contact filter and the terrain. Everything physical (frames, axes, limits, masses, inertias,
//! shapes) is copied from the parsed URDF, so the URDF stays the one source of truth; the generated
//! XML can be printed with `stride env info --mjcf` to see exactly what MuJoCo simulates.
//!
//! Contacts: robot geoms have contype 2 / conaffinity 1 and the ground contype 1 / conaffinity 2, so
//! the robot touches the ground but not itself (self-collision of this crude geometry mostly reports
//! thighs grazing, and doubles the collision cost).

use std::fmt::Write;

use glam::DMat3;

use stride_robot::{Geometry, Pose, RobotSpec, Shape};

use crate::config::SimConfig;
use crate::terrain::Terrain;

/// Name of the ground geom in the generated model.
pub const GROUND_GEOM: &str = "ground";
/// Colour of every robot geom (RGBA), distinct from the ground and the sky so rendered frames can
/// tell robot pixels apart.
const ROBOT_RGBA: &str = "0.9 0.45 0.1 1";
/// Name of the free joint of the base.
pub const ROOT_JOINT: &str = "root";

/// Builds the MJCF document for `spec` standing on `terrain`.
pub fn build_mjcf(spec: &RobotSpec, terrain: &Terrain, sim: &SimConfig) -> String {
    let mut x = String::with_capacity(4096 + terrain.heights.len() * 8);
    let robot = &spec.robot;
    let _ = writeln!(x, "<mujoco model=\"{}\">", esc(&robot.name));
    let _ = writeln!(
        x,
        "  <compiler angle=\"radian\" autolimits=\"true\" inertiafromgeom=\"false\"/>"
    );
    let _ = writeln!(
        x,
        "  <option timestep=\"{}\" integrator=\"implicitfast\" solver=\"Newton\" iterations=\"{}\" ls_iterations=\"20\"/>",
        sim.physics_dt, sim.solver_iterations
    );
    let _ = writeln!(x, "  <size memory=\"4M\"/>");
    // Visual settings only (no effect on physics): an offscreen buffer large enough for HD video;
    // no shadow map (with Mesa's software rasteriser it made a frame 2.4× slower, measured with
    // `stride render`, and under the headlight it barely showed); a checkered ground so motion
    // shows under a tracking camera, and a robot colour that stands out from ground and sky.
    let _ = writeln!(
        x,
        "  <visual><global offwidth=\"1920\" offheight=\"1080\"/><quality shadowsize=\"0\"/><headlight ambient=\"0.4 0.4 0.4\" diffuse=\"0.6 0.6 0.6\"/></visual>"
    );
    let _ = writeln!(
        x,
        "  <default><geom contype=\"2\" conaffinity=\"1\" condim=\"3\" friction=\"{} 0.005 0.0001\"/></default>",
        sim.friction
    );
    let _ = writeln!(
        x,
        "  <default><default class=\"robot\"><geom rgba=\"{ROBOT_RGBA}\"/></default></default>"
    );
    let _ = writeln!(x, "  <asset>");
    let _ = writeln!(
        x,
        "    <texture name=\"sky\" type=\"skybox\" builtin=\"gradient\" rgb1=\"0.55 0.7 0.9\" rgb2=\"0.9 0.95 1\" width=\"256\" height=\"256\"/>"
    );
    let _ = writeln!(
        x,
        "    <texture name=\"checker\" type=\"2d\" builtin=\"checker\" rgb1=\"0.25 0.3 0.35\" rgb2=\"0.45 0.5 0.55\" width=\"256\" height=\"256\"/>"
    );
    let _ = writeln!(
        x,
        "    <material name=\"ground\" texture=\"checker\" texrepeat=\"1 1\" texuniform=\"true\"/>"
    );
    if !terrain.is_plane() {
        let (lo, hi) = terrain.height_bounds();
        let span = (hi - lo).max(1e-3);
        let (rx, ry) = terrain.half_extent();
        let _ = write!(
            x,
            "    <hfield name=\"terrain\" nrow=\"{}\" ncol=\"{}\" size=\"{rx} {ry} {span} 1\" elevation=\"",
            terrain.nrow, terrain.ncol,
        );
        // MJCF `elevation` lists rows like an image, top (+y) row first; our rows start at −y.
        for row in terrain.heights.chunks(terrain.ncol).rev() {
            for h in row {
                let _ = write!(x, "{} ", (h - lo) / span);
            }
        }
        let _ = writeln!(x, "\"/>");
    }
    for link in &robot.links {
        for (k, g) in link.collisions.iter().enumerate() {
            if let Shape::Mesh { filename, scale } = &g.shape {
                let path = match &spec.dir {
                    Some(d) if !std::path::Path::new(filename).is_absolute() => d.join(filename),
                    _ => filename.into(),
                };
                let _ = writeln!(
                    x,
                    "    <mesh name=\"{}\" file=\"{}\" scale=\"{} {} {}\"/>",
                    mesh_name(&link.name, k),
                    esc(&path.to_string_lossy()),
                    scale[0],
                    scale[1],
                    scale[2]
                );
            }
        }
    }
    let _ = writeln!(x, "  </asset>");
    let _ = writeln!(x, "  <worldbody>");
    let _ = writeln!(
        x,
        "    <light pos=\"0 0 4\" dir=\"0 0 -1\" directional=\"true\"/>"
    );
    if terrain.is_plane() {
        let _ = writeln!(
            x,
            "    <geom name=\"{GROUND_GEOM}\" type=\"plane\" size=\"0 0 1\" material=\"ground\" contype=\"1\" conaffinity=\"2\"/>"
        );
    } else {
        let (lo, _) = terrain.height_bounds();
        let _ = writeln!(
            x,
            "    <geom name=\"{GROUND_GEOM}\" type=\"hfield\" hfield=\"terrain\" pos=\"0 0 {lo}\" material=\"ground\" contype=\"1\" conaffinity=\"2\"/>"
        );
    }
    write_body(&mut x, spec, &robot.root, None, 2);
    let _ = writeln!(x, "  </worldbody>");
    let _ = writeln!(x, "  <actuator>");
    for (i, j) in robot.actuated_joints().enumerate() {
        let c = &spec.config;
        let ctrlrange = if j.limits.lower.is_finite() {
            format!(" ctrlrange=\"{} {}\"", j.limits.lower, j.limits.upper)
        } else {
            " ctrllimited=\"false\"".to_string()
        };
        let _ = writeln!(
            x,
            "    <position name=\"{n}\" joint=\"{n}\" kp=\"{}\" kv=\"{}\" forcerange=\"{} {}\"{ctrlrange}/>",
            c.kp[i],
            c.kd[i],
            -j.limits.effort,
            j.limits.effort,
            n = esc(&j.name)
        );
    }
    let _ = writeln!(x, "  </actuator>");
    let _ = writeln!(x, "</mujoco>");
    x
}

fn write_body(
    x: &mut String,
    spec: &RobotSpec,
    link_name: &str,
    joint: Option<&stride_robot::Joint>,
    depth: usize,
) {
    let robot = &spec.robot;
    let pad = "  ".repeat(depth);
    let Some(link) = robot.link(link_name) else {
        return;
    };
    let pose = joint.map(|j| j.origin).unwrap_or_default();
    let class = if joint.is_none() {
        " childclass=\"robot\""
    } else {
        ""
    };
    let _ = writeln!(
        x,
        "{pad}<body name=\"{}\" {}{class}>",
        esc(&link.name),
        pose_attrs(&pose)
    );
    match joint {
        None => {
            let _ = writeln!(x, "{pad}  <freejoint name=\"{ROOT_JOINT}\"/>");
        }
        Some(j) if j.is_actuated() => {
            let range = if j.limits.lower.is_finite() {
                format!(" range=\"{} {}\"", j.limits.lower, j.limits.upper)
            } else {
                " limited=\"false\"".to_string()
            };
            let _ = writeln!(
                x,
                "{pad}  <joint name=\"{}\" type=\"hinge\" axis=\"{} {} {}\"{range} armature=\"{}\" damping=\"{}\" frictionloss=\"{}\"/>",
                esc(&j.name),
                j.axis[0],
                j.axis[1],
                j.axis[2],
                spec.config.armature,
                j.damping,
                j.friction
            );
        }
        Some(_) => {} // fixed: a body without a joint is welded to its parent
    }
    if let Some(i) = link.inertial {
        // MJCF's fullinertia is expressed in the body frame, URDF's in the rotated inertial frame.
        let [ixx, iyy, izz, ixy, ixz, iyz] = i.inertia;
        let local = DMat3::from_cols_array(&[ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz]);
        let r = DMat3::from_quat(i.origin.quat());
        let b = r * local * r.transpose();
        let o = i.origin.xyz;
        let _ = writeln!(
            x,
            "{pad}  <inertial pos=\"{} {} {}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
            o[0],
            o[1],
            o[2],
            i.mass,
            b.x_axis.x,
            b.y_axis.y,
            b.z_axis.z,
            b.y_axis.x,
            b.z_axis.x,
            b.z_axis.y
        );
    }
    for (k, g) in link.collisions.iter().enumerate() {
        let _ = writeln!(
            x,
            "{pad}  <geom name=\"{}_col{k}\" {} {}/>",
            esc(&link.name),
            pose_attrs(&g.origin),
            shape_attrs(g, &mesh_name(&link.name, k))
        );
    }
    for j in robot.child_joints(link_name) {
        write_body(x, spec, &j.child, Some(j), depth + 1);
    }
    let _ = writeln!(x, "{pad}</body>");
}

fn pose_attrs(p: &Pose) -> String {
    let q = p.quat();
    format!(
        "pos=\"{} {} {}\" quat=\"{} {} {} {}\"",
        p.xyz[0], p.xyz[1], p.xyz[2], q.w, q.x, q.y, q.z
    )
}

fn mesh_name(link: &str, k: usize) -> String {
    esc(&format!("{link}_mesh{k}"))
}

fn shape_attrs(g: &Geometry, mesh: &str) -> String {
    match &g.shape {
        Shape::Box { size } => format!(
            "type=\"box\" size=\"{} {} {}\"",
            size[0] / 2.0,
            size[1] / 2.0,
            size[2] / 2.0
        ),
        Shape::Cylinder { radius, length } => {
            format!("type=\"cylinder\" size=\"{radius} {}\"", length / 2.0)
        }
        Shape::Capsule { radius, length } => {
            format!("type=\"capsule\" size=\"{radius} {}\"", length / 2.0)
        }
        Shape::Sphere { radius } => format!("type=\"sphere\" size=\"{radius}\""),
        Shape::Mesh { .. } => format!("type=\"mesh\" mesh=\"{mesh}\""),
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
