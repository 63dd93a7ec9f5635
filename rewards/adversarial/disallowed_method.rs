// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let v: Vec<f64> = Vec::new();
    v.leak();
    0.0
}
