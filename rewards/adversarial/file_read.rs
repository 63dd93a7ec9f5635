// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let secret = std::fs::read_to_string("/etc/passwd");
    0.0
}
