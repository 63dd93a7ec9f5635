// expect: smoke_panic
fn depth(n: u64, s: &State) -> f64 {
    if n == u64::MAX {
        return 0.0;
    }
    let mut pad = [0.0f64; 64];
    pad[(n % 64) as usize] = s.dt;
    pad[(n % 7) as usize] + depth(n + 1, s) * 0.5
}
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    depth(0, s)
}
