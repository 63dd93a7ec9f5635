// expect: compile
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let v = s.base_velocity[0];
    t.add("speed", v)
}
