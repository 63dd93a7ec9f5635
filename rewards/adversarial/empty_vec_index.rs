// expect: smoke_panic
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let v: Vec<f64> = Vec::new();
    v[s.num_feet as usize]
}
