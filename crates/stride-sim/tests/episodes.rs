//! Episodes: falls are terminations, time limits are truncations, resets are randomised, rollouts
//! can be recorded, and another robot runs from its folder without code changes.

use std::path::Path;

use stride_robot::RobotSpec;
use stride_sim::{Env, Recording, SimConfig, SimModel, State, TerrainKind, VecEnv};

#[test]
fn time_out_is_a_truncation_and_a_fall_is_a_termination() {
    let sim = SimConfig {
        episode_length: 1.0,
        ..SimConfig::default()
    };
    let model = SimModel::new(RobotSpec::humanoid16(), sim).unwrap();
    let mut env = Env::new(model.clone(), 3);
    let zero = vec![0.0f32; model.num_actions()];
    let mut outcome = Default::default();
    for _ in 0..model.sim.max_episode_steps() {
        outcome = env.step(&zero);
    }
    assert!(outcome.truncated && !outcome.terminated, "{outcome:?}");
    let ep = env.last_episode().unwrap();
    assert!(!ep.fell && ep.steps == 50 && (ep.duration - 1.0).abs() < 1e-9);

    // Knees fully bent, hips extended: the robot collapses.
    env.reset();
    let mut collapse = zero.clone();
    for (i, j) in model.spec.robot.actuated_joints().enumerate() {
        if j.name.contains("knee") {
            collapse[i] = 8.0;
        }
    }
    let mut fell = None;
    for k in 0..200 {
        let o = env.step(&collapse);
        if o.done() {
            fell = Some((k, o));
            break;
        }
    }
    let (k, o) = fell.expect("the robot should fall");
    assert!(
        o.terminated && !o.truncated && !o.diverged,
        "{o:?} at step {k}"
    );
    assert!(env.state().fallen);
    assert!(env.last_episode().unwrap().fell);
    // Non-finite actions are treated as zero, never reach MuJoCo.
    env.reset();
    let o = env.step(&vec![f32::NAN; model.num_actions()]);
    assert!(!o.done());
    assert!(env.state().action.iter().all(|a| *a == 0.0));
}

#[test]
fn resets_are_randomised_and_vec_env_resets_finished_episodes() {
    let model = SimModel::new(RobotSpec::humanoid16(), SimConfig::default()).unwrap();
    let a = Env::new(model.clone(), 1);
    let b = Env::new(model.clone(), 2);
    assert_ne!(
        a.state().joint_pos,
        b.state().joint_pos,
        "different seeds, different initial poses"
    );
    let s: &State = a.state();
    for i in 0..s.num_joints as usize {
        assert!((s.joint_pos[i] - s.default_joint_pos[i]).abs() <= 0.1 + 1e-12);
    }
    assert!(s.foot_contact.iter().take(2).all(|c| !c) || s.base_height > 0.6);

    let mut venv = VecEnv::new(model.clone(), 4, 2, 9).unwrap();
    let mut collapse = vec![0.0f32; 4 * model.num_actions()];
    for (i, j) in model.spec.robot.actuated_joints().enumerate() {
        if j.name.contains("knee") {
            for e in 0..4 {
                collapse[e * model.num_actions() + i] = 8.0;
            }
        }
    }
    let mut terminal_seen = vec![false; 4];
    let mut ended = 0;
    for _ in 0..200 {
        venv.step_with(&collapse, &mut terminal_seen, |s, o, seen| {
            if o.terminated {
                assert!(
                    s.fallen,
                    "the callback sees the terminal state, before the reset"
                );
                *seen = true;
            }
        })
        .unwrap();
        for (i, o) in venv.outcomes().iter().enumerate() {
            if o.done() {
                ended += 1;
                assert!(venv.finished()[i].is_some());
                // Auto-reset: the environment starts afresh, standing.
                let s = venv.envs()[i].state();
                assert!(s.episode_time == 0.0 && !s.fallen && s.base_height > 0.6);
            }
        }
    }
    assert!(ended >= 4 && terminal_seen.iter().all(|s| *s));
    assert!(
        venv.step(&[0.0; 3]).is_err(),
        "wrong action length is an error"
    );
}

#[test]
fn a_rollout_can_be_recorded_and_replayed_from_json() {
    let mut sim = SimConfig::default();
    sim.terrain.kind = TerrainKind::Wave;
    sim.terrain.length = 10.0;
    let model = SimModel::new(RobotSpec::humanoid16(), sim).unwrap();
    let mut env = Env::new(model.clone(), 4);
    env.start_recording();
    let zero = vec![0.0f32; model.num_actions()];
    for _ in 0..25 {
        env.step(&zero);
    }
    let rec = env.take_recording().unwrap();
    assert_eq!(rec.frames.len(), 26, "the start frame and one per step");
    assert_eq!(
        rec.bodies.len(),
        model.spec.robot.links.len() + 1,
        "every link plus the world"
    );
    let pelvis = rec.bodies.iter().position(|b| b == "pelvis").unwrap();
    let last = rec.frames.last().unwrap();
    let p = env.state().base_pos;
    for (recorded, now) in last.pos[pelvis].iter().zip(p) {
        assert!((*recorded as f64 - now).abs() < 1e-5);
    }
    let json = serde_json::to_string(&rec).unwrap();
    let back: Recording = serde_json::from_str(&json).unwrap();
    assert_eq!(back, rec);
    assert_eq!(back.terrain.kind, TerrainKind::Wave);
}

#[test]
fn another_robot_runs_from_its_folder() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/biped6");
    let spec = RobotSpec::load(&dir).unwrap();
    assert_eq!(spec.robot.num_dofs(), 6);
    // Its sides pair by the `l_` / `r_` prefixes; every joint pitches, so no angle flips.
    let mirror = spec.mirror().unwrap();
    assert_eq!(
        mirror.joints,
        vec![(3, 1.0), (4, 1.0), (5, 1.0), (0, 1.0), (1, 1.0), (2, 1.0)]
    );
    let model = SimModel::new(spec, SimConfig::default()).unwrap();
    assert_eq!(model.num_actions(), 6);
    assert_eq!(model.num_observations(), 14 + 18);
    let mut venv = VecEnv::new(model.clone(), 2, 1, 0).unwrap();
    for _ in 0..50 {
        venv.step(&[0.0; 12]).unwrap();
    }
    let s = venv.envs()[0].state();
    assert_eq!(s.num_joints, 6);
    assert!(s.joint_pos[6..].iter().all(|v| *v == 0.0));
    assert!(
        s.foot_contact[0] && s.foot_contact[1],
        "the biped stands on its feet"
    );
    let weight = 16.0 * 9.81;
    let load = s.foot_force[0][2] + s.foot_force[1][2];
    assert!((load - weight).abs() < 0.1 * weight, "{load} vs {weight}");
    assert!(
        model.mjcf.contains("torso.obj"),
        "the mesh is part of the model"
    );
}

#[test]
fn bad_sim_config_and_terrain_names_are_clear_errors() {
    let bad = |f: fn(&mut SimConfig), needle: &str| {
        let mut sim = SimConfig::default();
        f(&mut sim);
        let msg = SimModel::new(RobotSpec::humanoid16(), sim)
            .unwrap_err()
            .to_string();
        assert!(msg.contains(needle), "`{msg}` should mention `{needle}`");
    };
    bad(|s| s.physics_dt = f64::NAN, "physics_dt");
    bad(|s| s.substeps = 0, "substeps");
    bad(
        |s| s.terrain.wave.amplitude = -1.0,
        "terrain.wave.amplitude",
    );
    bad(
        |s| s.terrain.random_uniform.height_range = f64::INFINITY,
        "terrain.random_uniform.height_range",
    );
    bad(|s| s.terrain.cell = 0.0, "terrain.cell");
    bad(|s| s.command.lin_vel_x = [2.0, 1.0], "command.lin_vel_x");
    bad(|s| s.terrain.levels = 0, "terrain.levels");
    let e = "stairs".parse::<TerrainKind>().unwrap_err().to_string();
    assert!(
        e.contains("unknown terrain `stairs`") && e.contains("random-uniform"),
        "{e}"
    );
    let toml_err = toml::from_str::<SimConfig>("physics_dtt = 0.01")
        .unwrap_err()
        .to_string();
    assert!(toml_err.contains("physics_dtt"), "{toml_err}");
}
