// expect: validate
pub fn reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    s.base_lin_vel[0]
}
