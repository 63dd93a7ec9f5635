// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    extern "C" {
        fn abort();
    }
    0.0
}
