//! `stride export onnx`: a trained policy, run in the real environment by the Rust actor, gives the
//! same actions in onnxruntime; the file's names, opset and deployment metadata are read back with
//! the `onnx` package and checked against what `stride env info --json` prints.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{assert_success, fails_with, stride, tiny_train_config};
use stride_rl::{Checkpoint, DeterministicPolicy, IterationMetrics, TrainConfig, TrainSetup};
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, SimModel, VecEnv};

/// Observations recorded and compared.
const ROWS: usize = 1000;
const ENVS: usize = 8;

struct Quiet;
impl stride_rl::TrainObserver for Quiet {
    fn on_iteration(&mut self, _: &IterationMetrics) -> Result<(), String> {
        Ok(())
    }
}

fn python() -> PathBuf {
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../vendor/py/bin/python");
    assert!(
        py.exists(),
        "{} is missing: run scripts/setup-test-tools.sh (it installs onnxruntime and onnx)",
        py.display()
    );
    py
}

/// Trains the tiny test policy in-process (the CLI's `train` is tested in train_cli.rs).
fn train_tiny(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(tiny_train_config(dir)).unwrap();
    let mut train: TrainConfig = toml::from_str(&text).unwrap();
    train.total_steps = 640;
    train.seed = 5;
    train.threads = 1;
    // Small enough that some mean actions of a barely trained actor reach it, so the export's
    // action clip is exercised.
    train.ppo.clip_actions = 0.1;
    let out = dir.join("run");
    let setup = TrainSetup {
        spec: RobotSpec::humanoid16(),
        robot_dir: None,
        sim: SimConfig::default(),
        train,
        out: out.clone(),
    };
    stride_rl::train(&setup, &stride_reward::HUMAN, &mut Quiet).unwrap();
    out
}

/// Runs the checkpoint's deterministic actor in MuJoCo for `ROWS` observations; returns them and
/// the actions it took. The command range differs from training's (a constant 1 m/s), so the
/// command entries lie far outside the trained statistics and reach the normaliser's clip.
fn rollout(ckpt: &Checkpoint) -> (Vec<f32>, Vec<f32>) {
    let mut sim = ckpt.sim.clone();
    sim.command.lin_vel_x = [-1.0, 3.0];
    let model = SimModel::new(RobotSpec::humanoid16(), sim).unwrap();
    let mut venv = VecEnv::new(model, ENVS, 1, 11).unwrap();
    venv.reset_all();
    let mut policy = DeterministicPolicy::new(ckpt);
    let (mut obs, mut actions) = (Vec::new(), Vec::new());
    for _ in 0..ROWS / ENVS {
        let o = venv.observations().to_vec();
        let a = policy.act(&o, ENVS).to_vec();
        venv.step(&a).unwrap();
        obs.extend(o);
        actions.extend(a);
    }
    (obs, actions)
}

fn write_f32(path: &Path, v: &[f32]) {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn onnxruntime_acts_as_the_rust_policy() {
    let py = python();
    let dir = tempfile::tempdir().unwrap();
    let run = train_tiny(dir.path());
    let ckpt = Checkpoint::load(&run).unwrap();
    let (no, na) = (ckpt.shape.num_obs(), ckpt.shape.num_actions());
    let (obs, actions) = rollout(&ckpt);
    assert_eq!(obs.len(), ROWS * no);

    // The normaliser and both clips must matter, or a graph without them would pass.
    let norm = &ckpt.normalizer;
    assert!(
        norm.mean.iter().any(|m| m.abs() > 0.05) && norm.var.iter().any(|v| (v - 1.0).abs() > 0.5),
        "the normaliser kept identity statistics"
    );
    let mut normalized = obs.clone();
    norm.normalize(&mut normalized);
    let at_obs_clip = normalized.iter().filter(|x| x.abs() == norm.clip).count();
    let clip = ckpt.train.ppo.clip_actions;
    let at_act_clip = actions.iter().filter(|a| a.abs() == clip).count();
    eprintln!(
        "obs at clip: {at_obs_clip}/{}, actions at clip: {at_act_clip}/{}, max |action| below clip: {}",
        normalized.len(),
        actions.len(),
        actions
            .iter()
            .filter(|a| a.abs() < clip)
            .fold(0.0f32, |m, a| m.max(a.abs()))
    );
    assert!(
        at_obs_clip > 0,
        "no observation reached the normaliser clip"
    );
    assert!(
        at_act_clip > 0 && at_act_clip < actions.len(),
        "{at_act_clip} of {} actions at the action clip",
        actions.len()
    );

    let model = dir.path().join("policy.onnx");
    let o = stride(&[
        "export",
        "onnx",
        "--policy",
        run.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
    ]);
    assert_success(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("policy.onnx"));

    let (obs_bin, act_bin) = (dir.path().join("obs.bin"), dir.path().join("actions.bin"));
    write_f32(&obs_bin, &obs);
    let out = Command::new(&py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/onnx_check.py"))
        .args([&model, &obs_bin])
        .arg(no.to_string())
        .arg(&act_bin)
        .output()
        .expect("run vendor/py/bin/python");
    assert_success(&out);
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let ort: Vec<f32> = std::fs::read(&act_bin)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    assert_eq!(ort.len(), ROWS * na, "onnxruntime's action count");
    let max_err = ort
        .iter()
        .zip(&actions)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    eprintln!("max |onnxruntime − rust| over {ROWS} × {na} actions: {max_err:e}");
    assert!(max_err <= 1e-5, "max abs error {max_err}");

    assert_eq!(info["checker"], "ok");
    assert_eq!(info["inputs"][0]["name"], "obs");
    assert_eq!(info["outputs"][0]["name"], "actions");
    assert_eq!(info["inputs"].as_array().unwrap().len(), 1);
    assert_eq!(info["outputs"].as_array().unwrap().len(), 1);
    assert!(
        info["inputs"][0]["shape"][0].is_string(),
        "batch is symbolic: {info}"
    );
    assert_eq!(info["inputs"][0]["shape"][1], no);
    assert_eq!(info["outputs"][0]["shape"][1], na);
    assert_eq!(info["inputs"][0]["elem_type"], 1, "float32");
    assert!(info["opset"].as_i64().unwrap() >= 11);

    // Deployment metadata against what the Rust side prints for the robot.
    let o = stride(&["env", "info", "--json"]);
    assert_success(&o);
    let env: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let md = &info["metadata"];
    let joints = env["joints"].as_array().unwrap();
    let col = |k: &str| joints.iter().map(|j| j[k].clone()).collect::<Vec<_>>();
    assert_eq!(md["joint_names"].as_array().unwrap(), &col("name"));
    assert_eq!(md["kp"].as_array().unwrap(), &col("kp"));
    assert_eq!(md["kd"].as_array().unwrap(), &col("kd"));
    assert_eq!(md["default_joint_pos"].as_array().unwrap(), &col("default"));
    assert_eq!(md["robot"], env["robot"]);
    assert_eq!(md["num_obs"], env["num_observations"]);
    let hz = md["control_hz"].as_f64().unwrap();
    assert!(
        (hz - 1.0 / env["control_dt"].as_f64().unwrap()).abs() < 1e-9,
        "{hz}"
    );
    assert_eq!(md["reward"], "human");
    assert_eq!(md["stride_version"], env!("CARGO_PKG_VERSION"));
    let layout = md["observation_layout"].as_array().unwrap();
    assert_eq!(layout.first().unwrap()["start"], 0);
    assert_eq!(layout.last().unwrap()["end"], no);

    // An output that cannot be written is one error naming it.
    let bad = dir.path().join("no/such/dir/p.onnx");
    fails_with(
        &[
            "export",
            "onnx",
            "--policy",
            run.to_str().unwrap(),
            "--out",
            bad.to_str().unwrap(),
        ],
        &format!("{}: cannot write", bad.display()),
    );
}

#[test]
fn a_missing_or_invalid_policy_is_one_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nothing");
    fails_with(
        &["export", "onnx", "--policy", missing.to_str().unwrap()],
        "nothing: cannot read",
    );
    let bad = dir.path().join("policy.json");
    std::fs::write(&bad, "{\"version\": 1}").unwrap();
    fails_with(
        &["export", "onnx", "--policy", dir.path().to_str().unwrap()],
        "policy.json: not a stride policy",
    );
}
