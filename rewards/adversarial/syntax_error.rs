// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let x = s.base_lin_vel[0] +;
    x
}
