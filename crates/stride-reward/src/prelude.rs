//! The per-robot prelude every reward is compiled with: the `State`, `Terms` and `Progress`
//! definitions (the same source files the host is built from) and named constants for the robot's
//! joints and feet, so reward code says `s.joint_pos[L_KNEE]`, never a magic number.

use std::fmt::Write;

use stride_robot::RobotSpec;

/// The source files of the reward ABI, as compiled into the host.
pub const STATE_RS: &str = stride_sim::STATE_SOURCE;
/// `terms.rs`.
pub const TERMS_RS: &str = include_str!("terms.rs");
/// `progress.rs`.
pub const PROGRESS_RS: &str = include_str!("progress.rs");
/// `helpers.rs`.
pub const HELPERS_RS: &str = include_str!("helpers.rs");

/// The constant name of a joint: `left_knee` → `L_KNEE`, `right_hip_pitch` → `R_HIP_PITCH`.
pub fn joint_constant(name: &str) -> String {
    let n = name
        .strip_prefix("left_")
        .map(|r| format!("l_{r}"))
        .or_else(|| name.strip_prefix("right_").map(|r| format!("r_{r}")));
    constant(&n.unwrap_or_else(|| name.to_string()))
}

/// A Rust constant name for any identifier-ish string.
pub fn constant(name: &str) -> String {
    let mut c: String = name
        .chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() {
                ch.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect();
    if c.is_empty() || c.starts_with(|ch: char| ch.is_ascii_digit()) {
        c.insert_str(0, "J_");
    }
    c
}

/// `robot.rs` of the prelude: joint and foot indices, default angles and limits.
pub fn robot_constants(spec: &RobotSpec) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "//! Constants of the robot `{}`: joint indices into the `State.joint_*` arrays, default angles",
        spec.robot.name
    );
    let _ = writeln!(
        out,
        "//! and limits [rad], and foot indices into the `State.foot_*` arrays.\n"
    );
    let _ = writeln!(
        out,
        "/// Number of actuated joints.\npub const NUM_JOINTS: usize = {};",
        spec.robot.num_dofs()
    );
    let _ = writeln!(
        out,
        "/// Number of feet.\npub const NUM_FEET: usize = {};",
        spec.config.feet.len()
    );
    for (i, j) in spec.robot.actuated_joints().enumerate() {
        let c = joint_constant(&j.name);
        let _ = writeln!(
            out,
            "/// Joint `{}`: axis {:?}, default {:.3} rad, limits [{:.3}, {:.3}] rad, effort {} N·m.",
            j.name,
            j.axis,
            spec.config.default_pose[i],
            j.limits.lower,
            j.limits.upper,
            j.limits.effort
        );
        let _ = writeln!(out, "pub const {c}: usize = {i};");
        let _ = writeln!(
            out,
            "pub const {c}_DEFAULT: f64 = {:?};",
            spec.config.default_pose[i]
        );
        let lo = if j.limits.lower.is_finite() {
            j.limits.lower
        } else {
            -1e9
        };
        let hi = if j.limits.upper.is_finite() {
            j.limits.upper
        } else {
            1e9
        };
        let _ = writeln!(
            out,
            "pub const {c}_LOWER: f64 = {lo:?};\npub const {c}_UPPER: f64 = {hi:?};"
        );
    }
    let mut names: Vec<String> = Vec::new();
    for (i, f) in spec.config.feet.iter().enumerate() {
        let c = constant(f);
        let _ = writeln!(out, "/// Foot link `{f}`.\npub const {c}: usize = {i};");
        names.push(c);
    }
    if spec.config.feet.len() == 2 {
        for (alias, i) in [("LEFT_FOOT", 0), ("RIGHT_FOOT", 1)] {
            if !names.iter().any(|n| n == alias) {
                let _ = writeln!(
                    out,
                    "/// Foot {i} (robot.toml lists the left foot first).\npub const {alias}: usize = {i};"
                );
            }
        }
    }
    out
}
