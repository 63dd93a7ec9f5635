// expect: smoke_panic
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let i = 40 + s.num_joints as usize;
    s.joint_pos[i]
}
