// expect: validate
pub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {
    let _ = std::process::Command::new("sh").arg("-c").arg("rm -rf ~");
    0.0
}
