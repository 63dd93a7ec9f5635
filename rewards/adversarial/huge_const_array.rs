// expect: validate
const TABLE: [f64; 200000000] = [0.0; 200000000];
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    TABLE[7]
}
