// expect: train_reward_slow
// About a millisecond of work per call: the smoke test's 640 states take well under its limit,
// training would take a thousand times longer than it should.
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let mut x = s.base_height;
    for _ in 0..100000 {
        x = (x * 1.000001 + 0.1).sin();
    }
    t.add("alive", 1.0 * s.dt) + 0.0 * x
}
