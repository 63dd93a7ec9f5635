// expect: compile
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let n: f64 = s.num_joints;
    n
}
