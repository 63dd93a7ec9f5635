// expect: smoke_timeout
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let mut x = 0u64;
    loop {
        x = x.wrapping_add(s.num_joints as u64);
        if x == 1 {
            return 0.0;
        }
    }
}
