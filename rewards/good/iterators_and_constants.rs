// A reward using closures, iterators, helpers and the robot's joint constants.
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let n = s.num_joints as usize;
    let speed = t.add("speed", 2.0 * clamp(s.base_lin_vel_world[0], -1.0, 2.0) * s.dt);
    let knees = (s.joint_pos[L_KNEE] - L_KNEE_DEFAULT).abs() + (s.joint_pos[R_KNEE] - R_KNEE_DEFAULT).abs();
    let flex = t.add("knee_flexion", 0.1 * knees.min(1.0) * s.dt);
    let effort: f64 = s.joint_torque.iter().take(n).map(|x| x * x).sum();
    let effort = t.add("effort", -1e-5 * effort * s.dt);
    let feet = (0..NUM_FEET).filter(|&f| s.foot_contact[f]).count() as f64;
    let contact = t.add("contact", 0.05 * feet * s.dt);
    let stage = 0.5 + 0.5 * p.fraction;
    let upright = t.add("upright", -stage * sum_sq(&s.projected_gravity, 2) * s.dt);
    let fall = if s.fallen { t.add("fall", -1.0) } else { 0.0 };
    speed + flex + effort + contact + upright + fall + std::f64::consts::PI * 0.0
}
