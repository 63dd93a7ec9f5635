// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let big = [0u8; 1 << 31];
    big[3] as f64
}
