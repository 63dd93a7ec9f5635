//! Generalised advantage estimation over a `(num_steps, num_envs)` rollout.
//!
//! `dones[t][e]` marks that env e's episode ended at step t (fall or time-out); its next state is
//! then a fresh episode, so nothing flows back across it. Time-outs are not failures: the trainer
//! adds γ·V(s_t) to their reward before calling this (rsl_rl's bootstrap), so a truncated episode
//! keeps the value it would have had.

/// Fills `advantages` and `returns` (`[num_steps × num_envs]`) from rewards, values and dones of
/// the rollout and the values of the observations after its last step.
#[allow(clippy::too_many_arguments)]
pub fn compute_gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[bool],
    last_values: &[f32],
    num_envs: usize,
    gamma: f32,
    lambda: f32,
    advantages: &mut [f32],
    returns: &mut [f32],
) {
    let steps = rewards.len() / num_envs;
    for (e, &last) in last_values.iter().enumerate().take(num_envs) {
        let mut gae = 0.0f32;
        for t in (0..steps).rev() {
            let i = t * num_envs + e;
            let next_value = if t + 1 == steps {
                last
            } else {
                values[i + num_envs]
            };
            let not_done = if dones[i] { 0.0 } else { 1.0 };
            let delta = rewards[i] + gamma * next_value * not_done - values[i];
            gae = delta + gamma * lambda * not_done * gae;
            advantages[i] = gae;
            returns[i] = gae + values[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_hand_computed_rollout_with_a_fall_and_a_time_out() {
        // 3 steps, 2 envs. Env 0 falls at step 1; env 1 times out at step 0, so its reward there
        // already carries the bootstrap γ·V(s_0) = 0.5·2 = 1 (added by the trainer): 1 + 1 = 2.
        let (g, l) = (0.5f32, 0.5f32);
        let rewards = [1.0, 2.0, 1.0, 0.0, 1.0, 1.0];
        let values = [0.5, 2.0, 0.25, 1.0, 0.0, 0.5];
        let dones = [false, true, true, false, false, false];
        let last = [4.0, 2.0];
        let mut adv = [0.0; 6];
        let mut ret = [0.0; 6];
        compute_gae(
            &rewards, &values, &dones, &last, 2, g, l, &mut adv, &mut ret,
        );
        // Env 0: t2: δ = 1 + 0.5·4 − 0 = 3 → A = 3.
        //        t1: done → δ = 1 − 0.25 = 0.75 → A = 0.75 (nothing flows back from t2).
        //        t0: δ = 1 + 0.5·0.25 − 0.5 = 0.625 → A = 0.625 + 0.25·0.75 = 0.8125.
        // Env 1: t2: δ = 1 + 0.5·2 − 0.5 = 1.5 → A = 1.5.
        //        t1: δ = 0 + 0.5·0.5 − 1 = −0.75 → A = −0.75 + 0.25·1.5 = −0.375.
        //        t0: done → δ = 2 − 2 = 0 → A = 0.
        let want = [0.8125, 0.0, 0.75, -0.375, 3.0, 1.5];
        for i in 0..6 {
            assert!(
                (adv[i] - want[i]).abs() < 1e-6,
                "adv[{i}] = {} want {}",
                adv[i],
                want[i]
            );
            assert!((ret[i] - (want[i] + values[i])).abs() < 1e-6);
        }
    }
}
