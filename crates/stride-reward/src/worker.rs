//! The worker side of the sandbox: `stride worker smoke` builds its test states, seals itself
//! (Landlock and seccomp), loads the library and runs the smoke test. Everything here runs in the
//! child process only.

use std::path::Path;

use stride_robot::RobotSpec;

use crate::check::WorkerAnswer;
use crate::failure::{Failure, FailureClass};
use crate::loader::LoadedReward;
use crate::sandbox::{FsPolicy, seal};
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
    // Sealed before the candidate's library is loaded: its code never runs unfenced.
    let fs = FsPolicy {
        read: vec![library.to_path_buf()],
        write: Vec::new(),
    };
    if let Err(e) = seal(&fs) {
        return internal(format!("internal: {e}"));
    }
    let reward = match LoadedReward::load(library, "candidate") {
        Ok(r) => r,
        Err(f) => return WorkerAnswer::Failure(f),
    };
    match smoke_test(|s, p, t| reward.call(s, p, t), &states) {
        Ok(report) => WorkerAnswer::Ok(report),
        Err(f) => WorkerAnswer::Failure(f),
    }
}
