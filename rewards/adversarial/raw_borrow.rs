// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = (p, t);
    let ptr = &raw const s.base_height;
    let _ = ptr;
    0.0
}
