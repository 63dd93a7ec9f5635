// expect: smoke_timeout
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let mut x = s.dt;
    while x > 0.0 {
        x = (x * 1.0000001).min(1e300) + s.dt;
    }
    x
}
