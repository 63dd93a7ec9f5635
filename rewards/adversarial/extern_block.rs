// expect: validate
extern "C" {
    fn system(cmd: *const u8) -> i32;
}
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    0.0
}
