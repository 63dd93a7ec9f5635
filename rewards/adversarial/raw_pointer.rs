// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let ptr = &s.base_pos as *const [f64; 3];
    0.0
}
