// expect: validate
mod evil {
    pub fn f() {}
}
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    0.0
}
