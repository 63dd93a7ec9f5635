// A 100-line sprint reward in the style an LLM writes: many named terms, helpers, joint constants,
// loops over feet and joints, and progress-dependent weights. Used by `stride bench reward`.
fn swing_phase(s: &State, foot: usize) -> bool {
    if foot == LEFT_FOOT { s.gait_phase >= 0.5 } else { s.gait_phase < 0.5 }
}

fn hip_swing(s: &State) -> f64 {
    let l = s.joint_pos[L_HIP_PITCH] - L_HIP_PITCH_DEFAULT;
    let r = s.joint_pos[R_HIP_PITCH] - R_HIP_PITCH_DEFAULT;
    (l - r).abs().min(1.2)
}

fn arm_leg_opposition(s: &State) -> f64 {
    let legs = s.joint_pos[L_HIP_PITCH] - s.joint_pos[R_HIP_PITCH];
    let arms = s.joint_pos[L_SHOULDER_PITCH] - s.joint_pos[R_SHOULDER_PITCH];
    clamp(-legs * arms, -0.5, 0.5)
}

pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let dt = s.dt;
    let n = s.num_joints as usize;
    let cmd = s.command[0];
    let vx = s.base_lin_vel_world[0];
    let speed_weight = 1.0 + 2.0 * p.fraction;
    let mut total = 0.0;

    // Speed.
    total += t.add("track_speed", 1.5 * exp_kernel(vx - cmd, 0.5) * dt);
    total += t.add("forward", speed_weight * clamp(vx, -1.0, 1.5 * cmd) * dt);
    total += t.add("lateral", -1.0 * square(s.base_lin_vel_world[1]) * dt);
    total += t.add("yaw", -0.5 * square(s.base_ang_vel_world[2]) * dt);

    // Torso.
    let lean = s.base_rpy[1];
    total += t.add("torso_lean", 0.3 * tolerance(lean, 0.05, 0.25, 0.2) * dt);
    total += t.add("roll", -2.0 * square(s.base_rpy[0]) * dt);
    total += t.add("height", -10.0 * square(s.base_height - s.base_height_nominal) * dt);
    total += t.add("bounce", -0.3 * square(s.base_lin_vel_world[2]) * dt);

    // Legs.
    total += t.add("hip_swing", 0.4 * hip_swing(s) * dt);
    let knee_flex = s.joint_pos[L_KNEE].max(s.joint_pos[R_KNEE]);
    total += t.add("knee_flexion", 0.3 * tolerance(knee_flex, 0.6, 1.4, 0.4) * dt);
    let knock = (s.foot_pos[LEFT_FOOT][1] - s.foot_pos[RIGHT_FOOT][1]).abs();
    total += t.add("no_knock_knees", -2.0 * (0.12 - knock).max(0.0) * dt);
    let hip_roll = square(s.joint_pos[L_HIP_ROLL]) + square(s.joint_pos[R_HIP_ROLL]);
    let hip_yaw = square(s.joint_pos[L_HIP_YAW]) + square(s.joint_pos[R_HIP_YAW]);
    total += t.add("hip_roll_yaw", -0.5 * (hip_roll + hip_yaw) * dt);

    // Arms.
    total += t.add("arm_opposition", 0.3 * arm_leg_opposition(s) * dt);
    let elbows = (s.joint_pos[L_ELBOW] - 1.2).abs() + (s.joint_pos[R_ELBOW] - 1.2).abs();
    total += t.add("elbow_bend", -0.1 * elbows * dt);

    // Feet and gait.
    let mut gait = 0.0;
    let mut air = 0.0;
    let mut clearance = 0.0;
    let mut slip = 0.0;
    for f in 0..(s.num_feet as usize).min(2) {
        let swing = swing_phase(s, f);
        if s.foot_contact[f] != swing {
            gait += 1.0;
        }
        if s.foot_first_contact[f] {
            air += s.foot_last_air_time[f].min(0.5) - 0.2;
        }
        if swing {
            clearance += tolerance(s.foot_height[f], 0.05, 0.2, 0.05);
        }
        if s.foot_contact[f] {
            slip += norm_xy(&s.foot_vel[f]);
        }
    }
    total += t.add("gait", 1.2 * gait * dt);
    total += t.add("air_time", 1.5 * air);
    total += t.add("clearance", 0.2 * clearance * dt);
    total += t.add("slip", -0.2 * slip * dt);

    // Effort.
    let power: f64 = (0..n).map(|i| (s.joint_torque[i] * s.joint_vel[i]).abs()).sum();
    total += t.add("power", -2e-4 * power * dt);
    total += t.add("torque", -1e-5 * sum_sq(&s.joint_torque, n) * dt);
    total += t.add("action_rate", -0.05 * sum_sq_diff(&s.action, &s.last_action, n) * dt);
    let mut over_speed = 0.0;
    for i in 0..n {
        over_speed += (s.joint_vel[i].abs() - 0.9 * s.joint_vel_limit[i]).max(0.0);
    }
    total += t.add("joint_speed", -0.1 * over_speed * dt);
    let limits: f64 = (0..n).map(|i| limit_violation(s.joint_pos[i], s.joint_pos_lower[i], s.joint_pos_upper[i], 0.05)).sum();
    total += t.add("joint_limits", -5.0 * limits * dt);

    // Survival.
    total += t.add("alive", 2.0 * dt);
    if s.fallen {
        total += t.add("termination", -2.0);
    }
    if s.body_contact {
        total += t.add("body_contact", -1.0 * dt);
    }
    total
}
