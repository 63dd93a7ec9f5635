//! Bad robot input gives one clear error naming the file, element or field, and the reason.

use std::path::Path;

use stride_robot::{RobotError, RobotSpec, parse_urdf};

const GOOD: &str = include_str!("../../../robots/humanoid16/robot.urdf");
const GOOD_TOML: &str = include_str!("../../../robots/humanoid16/robot.toml");

fn urdf_error(case: &str, text: &str) -> String {
    assert_ne!(text, GOOD, "case `{case}` did not change the URDF");
    let e = parse_urdf(text, Path::new("bad/robot.urdf")).expect_err(case);
    let msg = e.to_string();
    assert!(
        msg.starts_with("bad/robot.urdf"),
        "error should name the file: {msg}"
    );
    msg
}

#[test]
fn malformed_and_unsupported_urdfs_are_rejected_with_line_element_and_reason() {
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "not xml",
            "<robot name='r'><link name='a'></robot>",
            &["not well-formed XML"],
        ),
        (
            "wrong root",
            "<model name='x'/>",
            &["<model>", "root element must be <robot>"],
        ),
        (
            "prismatic",
            &GOOD.replacen(
                r#"name="left_knee" type="revolute""#,
                r#"name="left_knee" type="prismatic""#,
                1,
            ),
            &[
                "<joint>",
                "left_knee",
                "unsupported type `prismatic`",
                "line",
            ],
        ),
        (
            "missing parent link",
            &GOOD.replacen(
                r#"<parent link="left_thigh"/>"#,
                r#"<parent link="left_thy"/>"#,
                1,
            ),
            &["parent link `left_thy` is not defined"],
        ),
        (
            "bad number",
            &GOOD.replacen(r#"<mass value="4.0"/>"#, r#"<mass value="four"/>"#, 1),
            &["<mass>", "`four` is not a finite number"],
        ),
        (
            "negative mass",
            &GOOD.replacen(r#"<mass value="4.0"/>"#, r#"<mass value="-4.0"/>"#, 1),
            &["<mass>", "must be > 0"],
        ),
        (
            "nan limit",
            &GOOD.replacen(
                r#"lower="0.0" upper="2.3""#,
                r#"lower="NaN" upper="2.3""#,
                1,
            ),
            &["<limit>", "not a finite number"],
        ),
        (
            "inverted limits",
            &GOOD.replacen(
                r#"lower="0.0" upper="2.3""#,
                r#"lower="2.3" upper="0.0""#,
                1,
            ),
            &["lower (2.3) must be below upper (0)"],
        ),
        (
            "zero axis",
            &GOOD.replacen(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 0 0"/>"#, 1),
            &["<axis>", "must not be zero"],
        ),
        (
            "short triple",
            &GOOD.replacen(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 1"/>"#, 1),
            &["needs 3 numbers"],
        ),
        (
            "missing limit",
            &GOOD.replacen(
                r#"<limit lower="0.0" upper="2.3" effort="120" velocity="20"/>"#,
                "",
                1,
            ),
            &["missing <limit>"],
        ),
        (
            "unknown shape",
            &GOOD.replace(r#"<sphere radius="0.09"/>"#, r#"<cone radius="0.09"/>"#),
            &["unsupported shape `cone`"],
        ),
        (
            "duplicate link",
            &GOOD.replacen(r#"<link name="head">"#, r#"<link name="torso">"#, 1),
            &["duplicate link name `torso`"],
        ),
        (
            "two parents",
            &GOOD.replacen(r#"<child link="head"/>"#, r#"<child link="torso"/>"#, 1),
            &["more than one parent"],
        ),
    ];
    for (name, text, needles) in cases {
        let msg = urdf_error(name, text);
        for n in *needles {
            assert!(
                msg.contains(n),
                "case `{name}`: `{msg}` should mention `{n}`"
            );
        }
    }
}

fn write_robot(dir: &Path, urdf: &str, toml: &str) {
    std::fs::write(dir.join("robot.urdf"), urdf).unwrap();
    std::fs::write(dir.join("robot.toml"), toml).unwrap();
}

#[test]
fn robot_folder_errors_name_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let missing = RobotSpec::load(&dir.path().join("nope")).unwrap_err();
    assert!(matches!(missing, RobotError::Io { .. }), "{missing}");
    assert!(missing.to_string().contains("nope/robot.urdf"), "{missing}");

    let cases: &[(&str, String, &str)] = &[
        (
            "unknown joint in pose",
            GOOD_TOML.replace("left_knee = 0.4", "left_kne = 0.4"),
            "default_pose.left_kne",
        ),
        (
            "pose outside limits",
            GOOD_TOML.replace("left_knee = 0.4", "left_knee = 3.0"),
            "outside the joint limits",
        ),
        (
            "bad foot",
            GOOD_TOML.replace("\"left_foot\"", "\"left_hand\""),
            "feet: no link named `left_hand`",
        ),
        (
            "base not root",
            GOOD_TOML.replace("base_link = \"pelvis\"", "base_link = \"torso\""),
            "root link",
        ),
        (
            "typo field",
            GOOD_TOML.replace("action_scale", "action_scal"),
            "unknown field `action_scal`",
        ),
        (
            "unmatched gains",
            GOOD_TOML.replace("elbow = 20.0", "wrist = 20.0"),
            "pd.stiffness: no key matches joint `left_elbow`",
        ),
        (
            "negative gain",
            GOOD_TOML.replace("knee = 400.0", "knee = -1.0"),
            "pd.stiffness.knee",
        ),
        (
            "nan scale",
            GOOD_TOML.replace("action_scale = 0.25", "action_scale = nan"),
            "action_scale",
        ),
        ("not toml", "base_link = ".to_string(), "robot.toml"),
    ];
    for (name, toml, needle) in cases {
        write_robot(dir.path(), GOOD, toml);
        let msg = RobotSpec::load(dir.path()).expect_err(name).to_string();
        assert!(
            msg.contains("robot.toml"),
            "case `{name}` should name robot.toml: {msg}"
        );
        assert!(
            msg.contains(needle),
            "case `{name}`: `{msg}` should mention `{needle}`"
        );
    }
    write_robot(dir.path(), GOOD, GOOD_TOML);
    let spec = RobotSpec::load(dir.path()).unwrap();
    assert_eq!(spec.robot, RobotSpec::humanoid16().robot);
}

#[test]
fn parsed_humanoid_has_the_papers_joint_layout() {
    let spec = RobotSpec::humanoid16();
    let names: Vec<&str> = spec
        .robot
        .actuated_joints()
        .map(|j| j.name.as_str())
        .collect();
    for side in ["left", "right"] {
        for j in [
            "hip_roll",
            "hip_pitch",
            "hip_yaw",
            "knee",
            "ankle_pitch",
            "ankle_roll",
            "shoulder_pitch",
            "elbow",
        ] {
            assert!(
                names.contains(&format!("{side}_{j}").as_str()),
                "missing {side}_{j}"
            );
        }
    }
    assert_eq!(names.len(), 16);
    assert_eq!(spec.robot.root, "pelvis");
    for j in spec.robot.actuated_joints() {
        assert!(
            j.limits.effort > 0.0 && j.limits.velocity > 0.0 && j.limits.lower < j.limits.upper
        );
    }
    assert!(spec.joint_table().lines().count() == 18);
}
