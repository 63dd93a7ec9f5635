//! The `stride env` commands end to end: output on good input, one clear error (exit code 2,
//! never a panic) on bad input.

mod common;

use common::{fails_with, stride};

#[test]
fn env_info_describes_the_robot_and_sizes() {
    let out = stride(&["env", "info"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("humanoid16") && text.contains("observation 62, action 16"),
        "{text}"
    );
    assert!(text.contains("| 3 | left_knee |"), "{text}");

    let out = stride(&["env", "info", "--json", "--terrain", "random-uniform"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["joints"].as_array().unwrap().len(), 16);
    assert_eq!(v["num_actions"], 16);
    assert_eq!(v["substeps"], 4);
    assert_eq!(v["terrain"]["kind"], "random-uniform");
    assert!(
        v["terrain"]["random_uniform"]["height_range"]
            .as_f64()
            .unwrap()
            > 0.0
    );

    let out = stride(&["env", "info", "--mjcf"]);
    assert!(
        String::from_utf8(out.stdout)
            .unwrap()
            .contains("<position name=\"left_knee\"")
    );
}

#[test]
fn env_bench_reports_env_and_bare_mujoco_rates() {
    let out = stride(&[
        "env",
        "bench",
        "--terrain",
        "wave",
        "--envs",
        "4",
        "--threads",
        "2",
        "--seconds",
        "0.6",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for k in ["env_steps_per_s", "mj_steps_per_s", "efficiency"] {
        assert!(v[k].as_f64().unwrap() > 0.0, "{k}: {v}");
    }
    assert_eq!(v["substeps"], 4);
    assert_eq!(v["terrain"], "wave");
}

#[test]
fn bad_input_is_one_clear_error() {
    fails_with(
        &["env", "info", "--terrain", "stairs"],
        "unknown terrain `stairs`",
    );
    fails_with(
        &["env", "bench", "--terrain", "ice", "--seconds", "0.1"],
        "unknown terrain `ice`",
    );
    fails_with(
        &["env", "info", "--robot", "/no/such/robot"],
        "/no/such/robot/robot.urdf: cannot read",
    );
    fails_with(&["env", "bench", "--envs", "0", "--seconds", "0.1"], "envs");
    fails_with(
        &["env", "bench", "--threads", "0", "--seconds", "0.1"],
        "threads",
    );
    fails_with(&["env", "bench", "--seconds", "NaN"], "--seconds");
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("sim.toml");
    std::fs::write(&cfg, "[terrain.wave]\namplitude = -3\n").unwrap();
    fails_with(
        &[
            "env",
            "info",
            "--sim-config",
            cfg.to_str().unwrap(),
            "--terrain",
            "wave",
        ],
        "terrain.wave.amplitude",
    );
    std::fs::write(&cfg, "substeps = \"four\"\n").unwrap();
    fails_with(
        &["env", "info", "--sim-config", cfg.to_str().unwrap()],
        "sim.toml",
    );
    std::fs::write(
        dir.path().join("robot.urdf"),
        "<robot name='x'><link name='a'/>",
    )
    .unwrap();
    std::fs::write(dir.path().join("robot.toml"), "").unwrap();
    fails_with(
        &["env", "info", "--robot", dir.path().to_str().unwrap()],
        "not well-formed XML",
    );
}
