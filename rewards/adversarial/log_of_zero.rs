// expect: smoke_non_finite
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    t.add("log_air", s.foot_air_time[0].ln())
}
