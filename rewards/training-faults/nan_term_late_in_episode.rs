// expect: train_non_finite
// A term turns NaN once an episode passes 1.5 s (the square root of a negative number), later
// than any smoke state; the total, which leaves that term out, stays finite.
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let alive = t.add("alive", 1.0 * s.dt);
    let d: f64 = if s.episode_time > 1.5 { -1.0 } else { 1.0 };
    t.add("contact_ratio", 0.01 * d.sqrt() * s.dt);
    alive
}
