//! `stride prompt`: the environment is the context (State source, the code that fills it, joint
//! table, link masses, helpers, task), templates can be overridden, feedback becomes a reflection.

mod common;

use common::{fails_with, stride};

fn messages(args: &[&str]) -> Vec<serde_json::Value> {
    let o = stride(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn stride_prompt_carries_the_environment_code_and_the_robot() {
    let m = messages(&["prompt", "--task", "../../tasks/sprint.toml", "--json"]);
    assert_eq!(m.len(), 2);
    assert_eq!(m[0]["role"], "system");
    let user = m[1]["content"].as_str().unwrap();
    for needle in [
        "pub struct State",                  // State source, verbatim
        "fn update_state",                   // the code that fills it
        "| 3 | left_knee | (+0 +1 +0)",      // URDF joint table
        "| torso | 12.00 |",                 // link masses
        "pub const L_KNEE: usize = 3;",      // generated constants
        "pub fn exp_kernel",                 // helpers
        "flight phase",                      // task text
        "at least 1.5 m/s",                  // success criterion
        "positive hip pitch swings the leg", // robot notes
        "```rust",                           // code tip
        // The training every candidate gets, from the run's defaults: 600 000 steps of 64
        // environments × 24 steps per update.
        "for 600000 environment steps: 391 updates, about 188 s of experience per environment",
        "default angle + 0.25 rad × action",
        "repeats every 0.8 s",
    ] {
        assert!(user.contains(needle), "the initial prompt lacks `{needle}`");
    }
    // The rules that taught the robot to stand are gone, and the trap is named.
    let system = m[0]["content"].as_str().unwrap();
    assert!(!system.contains("within roughly ±1") && !system.contains("outweighs the penalties"));
    assert!(system.contains("standing trap"));
    for placeholder in [
        "{training_facts}",
        "{task_description}",
        "{state_source}",
        "{joint_table}",
        "{code_tip}",
        "{helpers_source}",
    ] {
        assert!(
            !user.contains(placeholder),
            "unfilled placeholder {placeholder}"
        );
    }
    assert!(
        stride_sim::STATE_SOURCE.lines().all(|l| user.contains(l)),
        "State source is verbatim"
    );
}

#[test]
fn eureka_prompt_and_reflection_with_feedback() {
    let dir = tempfile::tempdir().unwrap();
    let fb = dir.path().join("feedback.txt");
    std::fs::write(
        &fb,
        "forward_speed: max 0.03 mean 0.01 min 0.00\nsuccess rate: 0.00",
    )
    .unwrap();
    let m = messages(&[
        "prompt",
        "--task",
        "../../tasks/walk.toml",
        "--method",
        "eureka",
        "--feedback",
        fb.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(m.len(), 3);
    let user = m[1]["content"].as_str().unwrap();
    assert!(
        user.contains("pub struct State") && !user.contains("| idx | joint |"),
        "Eureka gets the code, not the URDF table"
    );
    let refl = m[2]["content"].as_str().unwrap();
    assert!(
        refl.contains("forward_speed: max 0.03") && refl.contains("rescale"),
        "{refl}"
    );

    let m = messages(&[
        "prompt",
        "--task",
        "../../tasks/walk.toml",
        "--feedback",
        fb.to_str().unwrap(),
        "--human",
        "the arms flail",
        "--json",
    ]);
    assert!(
        m[2]["content"]
            .as_str()
            .unwrap()
            .contains("A human watching the robot adds: the arms flail")
    );

    let over = dir.path().join("prompts");
    std::fs::create_dir(&over).unwrap();
    std::fs::write(
        over.join("system.md"),
        "CUSTOM SYSTEM for {task_description}",
    )
    .unwrap();
    let m = messages(&[
        "prompt",
        "--task",
        "../../tasks/walk.toml",
        "--prompts",
        over.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        m[0]["content"]
            .as_str()
            .unwrap()
            .starts_with("CUSTOM SYSTEM for Make the humanoid walk")
    );
}

#[test]
fn bad_prompt_input_is_one_clear_error() {
    fails_with(
        &["prompt", "--task", "/no/task.toml"],
        "/no/task.toml: cannot read",
    );
    fails_with(
        &[
            "prompt",
            "--task",
            "../../tasks/walk.toml",
            "--method",
            "greedy",
        ],
        "unknown method `greedy`",
    );
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("t.toml");
    std::fs::write(&t, "name = \"x\"\ndescription = \"\"\nterrains = [\"flat\"]\nepisode_length_s = 10.0\ncommand_speed = 1.0\ntarget_speed = 1.0\n").unwrap();
    fails_with(
        &["prompt", "--task", t.to_str().unwrap()],
        "description: must not be empty",
    );
    std::fs::write(&t, "name = \"x\"\n").unwrap();
    fails_with(&["prompt", "--task", t.to_str().unwrap()], "t.toml");
}
