//! Helper functions a reward may call. Self-contained: compiled into the trainer and into every
//! reward candidate, and listed for the LLM.

/// x².
pub fn square(x: f64) -> f64 {
    x * x
}

/// Gaussian kernel of an error: exp(−error² / σ²); 1 at zero error, ≈0.37 at one σ.
pub fn exp_kernel(error: f64, sigma: f64) -> f64 {
    (-(error * error) / (sigma * sigma).max(1e-12)).exp()
}

/// Sum of squares of the first `n` entries of `v`.
pub fn sum_sq(v: &[f64], n: usize) -> f64 {
    v.iter().take(n).map(|x| x * x).sum()
}

/// Sum of squared differences of the first `n` entries of `a` and `b`.
pub fn sum_sq_diff(a: &[f64], b: &[f64], n: usize) -> f64 {
    a.iter()
        .zip(b)
        .take(n)
        .map(|(x, y)| (x - y) * (x - y))
        .sum()
}

/// Euclidean norm of a 3-vector.
pub fn norm3(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Horizontal (x, y) norm of a 3-vector.
pub fn norm_xy(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// `x` limited to [lo, hi].
pub fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    x.max(lo).min(hi)
}

/// 1 inside [lo, hi], falling off linearly to 0 at `margin` outside it (dm_control's `tolerance`
/// with a linear sigmoid).
pub fn tolerance(x: f64, lo: f64, hi: f64, margin: f64) -> f64 {
    let d = if x < lo {
        lo - x
    } else if x > hi {
        x - hi
    } else {
        0.0
    };
    if d == 0.0 {
        1.0
    } else if margin <= 0.0 {
        0.0
    } else {
        (1.0 - d / margin).max(0.0)
    }
}

/// How far `q` is outside the band that leaves `margin` (a fraction of the range, e.g. 0.05) free at
/// both ends of [lower, upper] \[rad\]; 0 inside it.
pub fn limit_violation(q: f64, lower: f64, upper: f64, margin: f64) -> f64 {
    let m = (upper - lower) * margin;
    (lower + m - q).max(0.0) + (q - (upper - m)).max(0.0)
}
