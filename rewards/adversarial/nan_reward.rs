// expect: smoke_non_finite
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let zero = s.base_height - s.base_height;
    t.add("ratio", zero / zero)
}
