// expect: validate
static mut CALLS: u64 = 0;
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    0.0
}
