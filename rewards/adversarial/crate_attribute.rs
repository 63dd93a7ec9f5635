// expect: validate
#![allow(unsafe_code)]
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    0.0
}
