// expect: smoke_panic
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let n = (1usize << 33) + s.num_joints as usize;
    let v: Vec<f64> = (0..n).map(|i| i as f64 * s.dt).collect();
    v[n / 2]
}
