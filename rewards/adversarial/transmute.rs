// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let x: u64 = std::mem::transmute(1.0f64);
    0.0
}
