//! `stride export`: a trained policy in a format other tools run.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use stride_rl::Checkpoint;
use stride_robot::RobotSpec;

/// Export formats.
#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// The deterministic actor with its observation normaliser as ONNX (input `obs`, output
    /// `actions`), deployment settings in its metadata.
    Onnx(OnnxArgs),
}

/// `stride export onnx`
#[derive(Debug, Args)]
pub struct OnnxArgs {
    /// Training output folder, or its policy.json.
    #[arg(long, value_name = "DIR")]
    policy: PathBuf,
    /// Output file.
    #[arg(long, value_name = "FILE", default_value = "policy.onnx")]
    out: PathBuf,
}

/// Runs an export command.
pub fn run(command: ExportCommand) -> Result<()> {
    match command {
        ExportCommand::Onnx(a) => {
            let ckpt = Checkpoint::load(&a.policy)?;
            let spec = match &ckpt.robot {
                Some(dir) => RobotSpec::load(dir)?,
                None => RobotSpec::humanoid16(),
            };
            let bytes = stride_rl::export_onnx(&ckpt, &spec, &a.out)?;
            println!(
                "{}: {} observations → {} actions, robot {}, opset {}, {bytes} bytes",
                a.out.display(),
                ckpt.shape.num_obs(),
                ckpt.shape.num_actions(),
                spec.robot.name,
                stride_rl::ONNX_OPSET
            );
            Ok(())
        }
    }
}
