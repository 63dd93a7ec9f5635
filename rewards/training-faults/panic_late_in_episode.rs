// expect: train_panic
// Indexes past the end of an array once an episode passes 1.5 s, later than any smoke state.
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let weights = [1.0, 0.5];
    let i = if s.episode_time > 1.5 { s.num_joints as usize } else { 0 };
    t.add("alive", weights[i] * s.dt)
}
