// expect: smoke_non_finite
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    t.add("huge", 1e300 * (1.0 + s.dt))
}
