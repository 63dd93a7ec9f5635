// expect: validate
unsafe fn evil() -> f64 { 1.0 }
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    0.0
}
