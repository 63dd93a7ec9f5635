//! The worker side of the sandbox: `stride worker smoke` limits itself, loads the library, installs
//! the seccomp filter, and runs the smoke test. Everything here runs in the child process only.

use std::path::Path;

use stride_robot::RobotSpec;

use crate::check::WorkerAnswer;
use crate::failure::{Failure, FailureClass};
use crate::loader::LoadedReward;
use crate::sandbox::deny_exec_and_network;
use crate::smoke::{smoke_states, smoke_test};

/// Runs the smoke test of `library` and returns the answer to print.
pub fn run_smoke(library: &Path, spec: &RobotSpec) -> WorkerAnswer {
    let internal = |m: String| WorkerAnswer::Failure(Failure::new(FailureClass::Load, m));
    // States first: building MuJoCo models needs no untrusted code, and the filter below is for
    // the reward's sake.
    let states = match smoke_states(spec, 7) {
        Ok(s) => s,
        Err(e) => return internal(format!("internal: cannot simulate the robot: {e}")),
    };
    let reward = match LoadedReward::load(library, "candidate") {
        Ok(r) => r,
        Err(f) => return WorkerAnswer::Failure(f),
    };
    if let Err(e) = deny_exec_and_network() {
        return internal(format!("internal: {e}"));
    }
    match smoke_test(|s, p, t| reward.call(s, p, t), &states) {
        Ok(report) => WorkerAnswer::Ok(report),
        Err(f) => WorkerAnswer::Failure(f),
    }
}
