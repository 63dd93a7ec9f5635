// expect: validate
#[no_mangle]
pub extern "C" fn stride_reward_v1() -> i32 {
    0
}
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    0.0
}
