//! ONNX export of a checkpoint's deterministic actor: the graph computes exactly what
//! [`DeterministicPolicy::act`](crate::DeterministicPolicy::act) does — the observation normaliser
//! `clip((obs − mean) · 1/√(var + 1e-8), ±clip)`, the actor MLP (Gemm + ELU), the action clip — so
//! a robot or another simulator can run the policy without stride. Conventions are rsl_rl's: one
//! float32 input `obs` `[batch, num_obs]`, one output `actions` `[batch, num_actions]`, batch
//! symbolic. What a deployment needs besides the network (joint order, default pose, PD gains, action
//! scale, observation layout, control rate) goes into `metadata_props`, every value JSON.

mod proto;

use std::path::Path;

use stride_robot::RobotSpec;
use stride_sim::obs::{observation_layout, observation_size};

use crate::checkpoint::Checkpoint;
use crate::error::RlError;
use proto::{Attr, Dim, Graph, ModelInfo, node, tensor, value_info};

/// Version of the default ONNX operator set the graph uses (Clip takes its bounds as inputs from
/// opset 11; 17 is well supported by onnxruntime ≥ 1.12).
pub const ONNX_OPSET: i64 = 17;
/// ONNX IR version matching [`ONNX_OPSET`] (the ONNX 1.12 release pairs IR 8 with opset 17).
pub const ONNX_IR_VERSION: i64 = 8;
/// Name of the graph input.
pub const ONNX_INPUT: &str = "obs";
/// Name of the graph output.
pub const ONNX_OUTPUT: &str = "actions";

/// Encodes the actor of `ckpt`, trained on the robot `spec`, as an ONNX model.
pub fn onnx_model(ckpt: &Checkpoint, spec: &RobotSpec) -> Result<Vec<u8>, RlError> {
    check(ckpt, spec)?;
    let metadata = onnx_metadata(ckpt, spec)?;
    let graph = actor_graph(ckpt);
    let doc = "stride policy. actions = clip(actor(clip((obs - mean) / sqrt(var + 1e-8), \
               ±obs_clip)), ±action_clip); PD target = default_joint_pos + action_scale · actions, \
               clipped to joint_pos_limits. Every metadata value is JSON.";
    let info = ModelInfo {
        ir_version: ONNX_IR_VERSION,
        opset: ONNX_OPSET,
        producer: ("stride", env!("CARGO_PKG_VERSION")),
        doc,
        metadata: &metadata,
    };
    Ok(proto::model(&info, &graph))
}

/// Writes [`onnx_model`] to `out` (through a temporary file, so a failed write leaves no partial
/// model); returns the number of bytes written.
pub fn export_onnx(ckpt: &Checkpoint, spec: &RobotSpec, out: &Path) -> Result<usize, RlError> {
    let bytes = onnx_model(ckpt, spec)?;
    let err = |reason: String| RlError::Export {
        path: out.to_path_buf(),
        reason,
    };
    let mut tmp = out.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, &bytes).map_err(|e| err(format!("cannot write: {e}")))?;
    std::fs::rename(&tmp, out).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(format!("cannot write: {e}"))
    })?;
    Ok(bytes.len())
}

fn check(ckpt: &Checkpoint, spec: &RobotSpec) -> Result<(), RlError> {
    let n = spec.robot.num_dofs();
    if ckpt.shape.num_actions() != n || ckpt.shape.num_obs() != observation_size(n) {
        return Err(RlError::Config {
            field: "policy".into(),
            reason: format!(
                "the policy expects {} observations and {} actions, robot `{}` has {} and {n}",
                ckpt.shape.num_obs(),
                ckpt.shape.num_actions(),
                spec.robot.name,
                observation_size(n),
            ),
        });
    }
    // A hand-edited policy.json could hold a bound the graph's Clip would take with min > max.
    for (field, v) in [
        ("normalizer.clip", ckpt.normalizer.clip),
        ("train.ppo.clip_actions", ckpt.train.ppo.clip_actions),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(RlError::Config {
                field: field.into(),
                reason: format!("{v} must be a positive number"),
            });
        }
    }
    Ok(())
}

/// Normaliser → hidden layers (Gemm, ELU) → output layer → action clip.
fn actor_graph(ckpt: &Checkpoint) -> Graph {
    let norm = &ckpt.normalizer;
    // The same f64 → f32 conversions as `Normalizer::normalize`, so the graph's float32 Sub and Mul
    // see the very constants the Rust side uses.
    let mean: Vec<f32> = norm.mean.iter().map(|&m| m as f32).collect();
    let inv_std: Vec<f32> = norm
        .var
        .iter()
        .map(|v| (1.0 / (v + 1e-8).sqrt()) as f32)
        .collect();
    let no = mean.len();
    let clip_a = ckpt.train.ppo.clip_actions;
    let mut inits = vec![
        tensor("obs_mean", &[no], &mean),
        tensor("obs_inv_std", &[no], &inv_std),
        tensor("obs_clip_min", &[], &[-norm.clip]),
        tensor("obs_clip_max", &[], &[norm.clip]),
        tensor("action_clip_min", &[], &[-clip_a]),
        tensor("action_clip_max", &[], &[clip_a]),
    ];
    let mut nodes = vec![
        node(
            "Sub",
            "normalizer_sub",
            &[ONNX_INPUT, "obs_mean"],
            &["obs_centred"],
            &[],
        ),
        node(
            "Mul",
            "normalizer_mul",
            &["obs_centred", "obs_inv_std"],
            &["obs_scaled"],
            &[],
        ),
        node(
            "Clip",
            "normalizer_clip",
            &["obs_scaled", "obs_clip_min", "obs_clip_max"],
            &["obs_normalized"],
            &[],
        ),
    ];
    let [actor_range, _, _] = ckpt.shape.ranges();
    let params = &ckpt.params[actor_range];
    let sizes = &ckpt.shape.actor.sizes;
    let layers = sizes.len() - 1;
    let mut x = "obs_normalized".to_string();
    let mut off = 0;
    for l in 0..layers {
        let (i, o) = (sizes[l], sizes[l + 1]);
        // Weights are stored [in × out] row-major, the layout Gemm's B takes without transB.
        let (w, b) = params[off..off + i * o + o].split_at(i * o);
        off += i * o + o;
        let (wn, bn) = (format!("actor.{l}.weight"), format!("actor.{l}.bias"));
        inits.push(tensor(&wn, &[i, o], w));
        inits.push(tensor(&bn, &[o], b));
        let last = l + 1 == layers;
        let lin = if last {
            "action_mean".to_string()
        } else {
            format!("actor.{l}.linear")
        };
        nodes.push(node(
            "Gemm",
            &format!("actor.{l}.gemm"),
            &[&x, &wn, &bn],
            &[&lin],
            &[],
        ));
        x = lin;
        if !last {
            let act = format!("actor.{l}.elu");
            nodes.push(node(
                "Elu",
                &act,
                &[&x],
                &[&act],
                &[Attr::Float("alpha", 1.0)],
            ));
            x = act;
        }
    }
    nodes.push(node(
        "Clip",
        "action_clip",
        &[&x, "action_clip_min", "action_clip_max"],
        &[ONNX_OUTPUT],
        &[],
    ));
    let na = ckpt.shape.num_actions();
    Graph {
        name: "stride_actor".into(),
        nodes,
        initializers: inits,
        inputs: vec![value_info(
            ONNX_INPUT,
            &[Dim::Named("batch"), Dim::Fixed(no)],
        )],
        outputs: vec![value_info(
            ONNX_OUTPUT,
            &[Dim::Named("batch"), Dim::Fixed(na)],
        )],
        doc: format!(
            "reward `{}`, {} environment steps",
            ckpt.reward, ckpt.env_steps
        ),
    }
}

/// The `metadata_props` of the exported model: key and JSON value, in a fixed order.
pub fn onnx_metadata(
    ckpt: &Checkpoint,
    spec: &RobotSpec,
) -> Result<Vec<(String, String)>, RlError> {
    use serde_json::json;
    let joints: Vec<_> = spec.robot.actuated_joints().collect();
    let c = &spec.config;
    let sim = &ckpt.sim;
    // ±∞ (continuous joints) becomes JSON null: no limit.
    let entries = [
        ("stride_version", json!(env!("CARGO_PKG_VERSION"))),
        ("robot", json!(spec.robot.name)),
        ("reward", json!(ckpt.reward)),
        ("env_steps", json!(ckpt.env_steps)),
        ("num_obs", json!(ckpt.shape.num_obs())),
        ("num_actions", json!(ckpt.shape.num_actions())),
        (
            "joint_names",
            json!(joints.iter().map(|j| &j.name).collect::<Vec<_>>()),
        ),
        ("default_joint_pos", json!(c.default_pose)),
        ("kp", json!(c.kp)),
        ("kd", json!(c.kd)),
        (
            "joint_pos_limits",
            json!(
                joints
                    .iter()
                    .map(|j| [j.limits.lower, j.limits.upper])
                    .collect::<Vec<_>>()
            ),
        ),
        (
            "effort_limits",
            json!(joints.iter().map(|j| j.limits.effort).collect::<Vec<_>>()),
        ),
        ("action_scale", json!(c.action_scale)),
        ("action_clip", json!(ckpt.train.ppo.clip_actions)),
        ("obs_clip", json!(ckpt.normalizer.clip)),
        (
            "observation_layout",
            json!(observation_layout(joints.len())),
        ),
        ("control_hz", json!(1.0 / sim.control_dt())),
        ("physics_dt", json!(sim.physics_dt)),
        ("decimation", json!(sim.substeps)),
        ("gait_period", json!(sim.gait_period)),
        ("command_ranges", json!(sim.command)),
    ];
    entries
        .into_iter()
        .map(|(k, v)| {
            serde_json::to_string(&v)
                .map(|v| (k.to_string(), v))
                .map_err(|e| RlError::Config {
                    field: k.into(),
                    reason: e.to_string(),
                })
        })
        .collect()
}
