// expect: validate
pub fn compute_reward(s: &State) -> f64 {
    s.base_lin_vel[0]
}
