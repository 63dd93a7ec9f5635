// expect: train_reward_slow
// Passes the smoke test (its states end 0.8 s into an episode), then loops forever once an
// episode passes 1.5 s.
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let mut x = 0u64;
    while s.episode_time > 1.5 {
        x = x.wrapping_add(s.num_joints as u64);
        if x == 1 {
            break;
        }
    }
    t.add("alive", 1.0 * s.dt)
}
