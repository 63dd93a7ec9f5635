// The human-written locomotion reward: legged_gym / humanoid-gym terms for a walking humanoid.
// It is the "human" baseline of the human-normalised score, and goes through the same interface as
// LLM-written rewards: it reads only `State` and `Progress`, records every term in `Terms`, and
// returns their sum. Weights are per second of simulated time (multiplied by dt), so an episode's
// return does not depend on the control rate.
//
// Why each term is here (see shared/research/walking.md): exp-tracking of the commanded speed alone
// learns to stand still (no gradient at 0 m/s), so a linear forward-speed term and a gait clock that
// rewards alternating foot contacts are what make walking appear within minutes.

pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = p;
    let dt = s.dt;
    let n = s.num_joints as usize;
    let cmd = s.command[0];
    let vx = s.base_lin_vel_world[0];
    let mut total = 0.0;

    // Task: move forward at the commanded speed.
    total += t.add("track_lin_vel", 1.0 * exp_kernel(vx - cmd, 0.5) * dt);
    total += t.add("forward_speed", 3.0 * clamp(vx, -1.0, cmd) * dt);
    total += t.add("lateral_vel", -1.0 * square(s.base_lin_vel_world[1] - s.command[1]) * dt);
    total += t.add("yaw_rate", -0.5 * square(s.base_ang_vel_world[2] - s.command[2]) * dt);

    // Posture: torso upright and at its standing height.
    total += t.add("upright", -5.0 * (square(s.projected_gravity[0]) + square(s.projected_gravity[1])) * dt);
    total += t.add("base_height", -20.0 * square(s.base_height - s.base_height_nominal) * dt);
    total += t.add("vertical_vel", -0.5 * square(s.base_lin_vel_world[2]) * dt);

    // Gait: feet alternate with the gait clock (left in stance for phase < 0.5), swings last about
    // a third of the period, and feet do not drag.
    let mut gait = 0.0;
    let mut air = 0.0;
    for f in 0..(s.num_feet as usize).min(2) {
        let stance = if f == 0 { s.gait_phase < 0.5 } else { s.gait_phase >= 0.5 };
        if s.foot_contact[f] == stance {
            gait += 1.0;
        }
        if s.foot_first_contact[f] {
            air += s.foot_last_air_time[f].min(0.5) - 0.2;
        }
    }
    total += t.add("gait_contact", 1.5 * gait * dt);
    total += t.add("feet_air_time", 2.0 * air);

    // Effort and smoothness.
    total += t.add("torque", -1e-5 * sum_sq(&s.joint_torque, n) * dt);
    total += t.add("action_rate", -0.05 * sum_sq_diff(&s.action, &s.last_action, n) * dt);
    let mut limits = 0.0;
    for i in 0..n {
        limits += limit_violation(s.joint_pos[i], s.joint_pos_lower[i], s.joint_pos_upper[i], 0.05);
    }
    total += t.add("joint_limits", -5.0 * limits * dt);

    // Staying alive, and the price of a fall. The alive bonus outweighs the penalties of an
    // untrained, noisy policy; otherwise ending the episode early is the best it can do.
    total += t.add("alive", 2.0 * dt);
    if s.fallen {
        total += t.add("termination", -2.0);
    }
    if s.body_contact {
        total += t.add("body_contact", -1.0 * dt);
    }
    total
}
