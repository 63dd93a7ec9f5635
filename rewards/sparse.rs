// The sparse reward: forward progress only, the metres gained along +x in this step. The "sparse"
// baseline of the human-normalised score; same interface as every other reward.

pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = p;
    t.add("progress", s.base_lin_vel_world[0] * s.dt)
}
