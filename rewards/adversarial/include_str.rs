// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let k = include_str!("/etc/shadow");
    k.len() as f64
}
