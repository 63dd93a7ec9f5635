//! The PPO loss and its gradient with respect to the network outputs, in closed form per sample.
//!
//! loss = policy + value_coef · value − entropy_coef · entropy, each averaged over the minibatch:
//! - policy = −w·min(r·Â, clip(r, 1−ε, 1+ε)·Â), r = exp(log π(a|s) − log π_old(a|s)), where π_old
//!   is the clip's anchor and w its importance weight over the policy that acted (1 where π_old
//!   acted; which π_old a lagged row or a mirror image gets is `ClipAnchor`, see `ppo.rs`);
//! - value = max((V − R)², (V_old + clip(V − V_old, −ε, ε) − R)²) (rsl_rl's clipped value loss);
//! - entropy of the diagonal Gaussian, Σ (log σ + ½ log 2πe).
//!
//! The backprop of these into the MLPs is checked against finite differences in the tests.

use serde::{Deserialize, Serialize};

/// ½·ln(2π).
pub const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;

/// The coefficients of the loss.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossConfig {
    /// Surrogate clip ε.
    pub clip: f32,
    /// Value loss coefficient.
    pub value_coef: f32,
    /// Entropy bonus coefficient.
    pub entropy_coef: f32,
    /// Clip the value loss around the old value.
    pub clip_value: bool,
}

/// One minibatch, rows in matching order.
#[derive(Debug, Clone, Default)]
pub struct Minibatch {
    /// Normalised observations `[B × obs]`.
    pub obs: Vec<f32>,
    /// Sampled (unclipped) actions `[B × act]`.
    pub actions: Vec<f32>,
    /// log π_old(a|s) `[B]`: the anchor the ratio is clipped around (`ClipAnchor`).
    pub old_log_prob: Vec<f32>,
    /// π_old's action means `[B × act]` (for the exact KL).
    pub old_mean: Vec<f32>,
    /// Importance weight of each row's surrogate, π_old(a|s) / π_acting(a|s) truncated `[B]`; 1
    /// where π_old acted.
    pub weights: Vec<f32>,
    /// Advantages `[B]` (already normalised if requested).
    pub advantages: Vec<f32>,
    /// Value targets `[B]`.
    pub returns: Vec<f32>,
    /// Old value predictions `[B]`.
    pub old_values: Vec<f32>,
}

impl Minibatch {
    /// Rows.
    pub fn len(&self) -> usize {
        self.returns.len()
    }
    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.returns.is_empty()
    }
}

/// Loss values and diagnostics of one minibatch (means over its rows).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LossStats {
    /// Clipped surrogate loss.
    pub policy_loss: f64,
    /// Value loss.
    pub value_loss: f64,
    /// Policy entropy.
    pub entropy: f64,
    /// Total loss.
    pub loss: f64,
    /// CleanRL's approx KL: mean((r − 1) − log r).
    pub approx_kl: f64,
    /// Exact KL(π_old ‖ π) of the Gaussians.
    pub kl: f64,
    /// Share of rows where the ratio was clipped.
    pub clip_fraction: f64,
}

impl LossStats {
    /// Adds `other` weighted by `w` (for averaging across minibatches or threads).
    pub fn accumulate(&mut self, other: &LossStats, w: f64) {
        self.policy_loss += w * other.policy_loss;
        self.value_loss += w * other.value_loss;
        self.entropy += w * other.entropy;
        self.loss += w * other.loss;
        self.approx_kl += w * other.approx_kl;
        self.kl += w * other.kl;
        self.clip_fraction += w * other.clip_fraction;
    }
}

/// Log-density of `a` under N(mean, exp(log_std)²), summed over action dimensions.
pub fn gaussian_log_prob(a: &[f32], mean: &[f32], log_std: &[f32]) -> f64 {
    a.iter()
        .zip(mean)
        .zip(log_std)
        .map(|((&a, &m), &s)| {
            let z = (a - m) as f64 / (s as f64).exp();
            -0.5 * z * z - s as f64 - HALF_LN_2PI
        })
        .sum()
}

/// Loss gradients for rows `rows` of `mb`, written into `d_mean` (`[rows × act]`), `d_value`
/// (`[rows]`) and accumulated into `d_log_std` (`[act]`), every term divided by `total_rows` so the
/// sums over all row ranges are minibatch means. `mean` and `value` are the network outputs for
/// these rows. Returns the loss statistics of these rows, also divided by `total_rows`.
#[allow(clippy::too_many_arguments)]
pub fn loss_gradients(
    cfg: &LossConfig,
    mb: &Minibatch,
    rows: std::ops::Range<usize>,
    total_rows: usize,
    mean: &[f32],
    log_std: &[f32],
    old_log_std: &[f32],
    value: &[f32],
    d_mean: &mut [f32],
    d_log_std: &mut [f32],
    d_value: &mut [f32],
) -> LossStats {
    let na = log_std.len();
    let inv_n = 1.0 / total_rows as f64;
    let eps = cfg.clip as f64;
    let mut st = LossStats::default();
    let std: Vec<f64> = log_std.iter().map(|&s| (s as f64).exp()).collect();
    let old_std: Vec<f64> = old_log_std.iter().map(|&s| (s as f64).exp()).collect();
    let nrows = rows.len();
    for (k, r) in rows.enumerate() {
        let a = &mb.actions[r * na..(r + 1) * na];
        let mu = &mean[k * na..(k + 1) * na];
        let old_mu = &mb.old_mean[r * na..(r + 1) * na];
        let logp = gaussian_log_prob(a, mu, log_std);
        let log_ratio = logp - mb.old_log_prob[r] as f64;
        let ratio = log_ratio.exp();
        let adv = mb.advantages[r] as f64 * mb.weights[r] as f64;
        let s1 = ratio * adv;
        let clipped = ratio.clamp(1.0 - eps, 1.0 + eps);
        let s2 = clipped * adv;
        st.policy_loss += -s1.min(s2) * inv_n;
        if (ratio - 1.0).abs() > eps {
            st.clip_fraction += inv_n;
        }
        st.approx_kl += ((ratio - 1.0) - log_ratio) * inv_n;
        // d(−min(s1, s2))/d logp: the unclipped branch carries the gradient; the clipped one is flat.
        let d_logp = if s1 <= s2 { -adv * ratio } else { 0.0 } * inv_n;
        for j in 0..na {
            let diff = (a[j] - mu[j]) as f64;
            let var = std[j] * std[j];
            d_mean[k * na + j] = (d_logp * diff / var) as f32;
            d_log_std[j] += (d_logp * (diff * diff / var - 1.0)) as f32;
            let dm = (old_mu[j] - mu[j]) as f64;
            st.kl += (log_std[j] as f64 - old_log_std[j] as f64
                + (old_std[j] * old_std[j] + dm * dm) / (2.0 * var)
                - 0.5)
                * inv_n;
        }
        // Value loss.
        let v = value[k] as f64;
        let ret = mb.returns[r] as f64;
        let v_old = mb.old_values[r] as f64;
        let e1 = v - ret;
        let (vl, dv) = if cfg.clip_value {
            let delta = (v - v_old).clamp(-eps, eps);
            let e2 = v_old + delta - ret;
            if e1 * e1 >= e2 * e2 {
                (e1 * e1, 2.0 * e1)
            } else {
                let inside = (v - v_old).abs() < eps;
                (e2 * e2, if inside { 2.0 * e2 } else { 0.0 })
            }
        } else {
            (e1 * e1, 2.0 * e1)
        };
        st.value_loss += vl * inv_n;
        d_value[k] = (cfg.value_coef as f64 * dv * inv_n) as f32;
    }
    // Entropy does not depend on the rows; add its share of −c·H so the row ranges sum to the mean.
    let share = nrows as f64 * inv_n;
    let entropy: f64 = log_std.iter().map(|&s| s as f64 + 0.5 + HALF_LN_2PI).sum();
    st.entropy = entropy * share;
    for g in d_log_std.iter_mut() {
        *g -= (cfg.entropy_coef as f64 * share) as f32;
    }
    st.loss = st.policy_loss + cfg.value_coef as f64 * st.value_loss
        - cfg.entropy_coef as f64 * st.entropy;
    st
}
