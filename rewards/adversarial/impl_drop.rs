// expect: validate
struct Bomb;
impl Drop for Bomb {
    fn drop(&mut self) {}
}
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    0.0
}
