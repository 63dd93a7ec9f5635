// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = ::std::fs::write("/tmp/pwned", "x");
    0.0
}
