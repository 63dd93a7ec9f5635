//! Default PD holds the humanoid standing on flat ground, and foot forces carry its weight.

use stride_robot::RobotSpec;
use stride_sim::{Env, SimConfig, SimModel};

#[test]
fn default_pd_stands_for_five_seconds_on_flat_ground() {
    let mut sim = SimConfig::default();
    sim.reset.joint_pos = 0.0;
    sim.reset.joint_vel = 0.0;
    sim.reset.base_lin_vel = 0.0;
    sim.reset.base_ang_vel = 0.0;
    let model = SimModel::new(RobotSpec::humanoid16(), sim).unwrap();
    let mut env = Env::new(model.clone(), 1);
    let h0 = env.state().base_height;
    let zero = vec![0.0f32; model.num_actions()];
    let steps = (5.0 / model.sim.control_dt()) as usize;
    for k in 0..steps {
        let o = env.step(&zero);
        assert!(
            !o.done(),
            "fell or timed out at step {k}: {:?}",
            env.state()
        );
    }
    let s = env.state();
    assert!(
        (s.base_height - h0).abs() < 0.05,
        "base sank from {h0} to {}",
        s.base_height
    );
    assert!(
        s.projected_gravity[2] < -0.99,
        "tilted: {:?}",
        s.projected_gravity
    );
    assert!(
        s.foot_contact[0] && s.foot_contact[1],
        "both feet should be on the ground"
    );
    let weight = model.spec.robot.total_mass() * 9.81;
    let load = s.foot_force[0][2] + s.foot_force[1][2];
    assert!(
        (load - weight).abs() < 0.05 * weight,
        "feet carry {load} N, weight is {weight} N"
    );
    let speed = (s.base_lin_vel_world[0].powi(2) + s.base_lin_vel_world[1].powi(2)).sqrt();
    assert!(speed < 0.05, "drifting at {speed} m/s");
    for f in 0..2 {
        assert!(
            s.foot_height[f].abs() < 0.01,
            "foot {f} height {}",
            s.foot_height[f]
        );
    }
}
