//! ELU with a branch-free polynomial `exp` that LLVM vectorises. A libm `exp` call in these loops
//! made the whole PPO update 2–3× slower (shared/research/nn.md §1), which is why this is hand-written.

const LOG2E: f32 = std::f32::consts::LOG2_E;
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;
/// 1.5·2²³: adding it rounds to an integer and leaves that integer in the low mantissa bits.
const ROUND: f32 = 12_582_912.0;

/// exp(x) for x in [−87, 88] (clamped outside), relative error < 2e-7.
#[inline(always)]
pub fn fast_exp(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2E + ROUND;
    let n = shifted - ROUND;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    let k = shifted.to_bits().wrapping_sub(ROUND.to_bits()) as i32;
    p * f32::from_bits(((k + 127) as u32) << 23)
}

/// ELU in place: x for x > 0, exp(x) − 1 otherwise.
pub fn elu_inplace(v: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports AVX2 and FMA, checked just above.
        return unsafe { elu_avx2(v) };
    }
    elu_body(v)
}

/// Multiplies `grad` by ELU'(x) written in terms of the output y: 1 for y > 0, y + 1 otherwise.
pub fn elu_backward_inplace(y: &[f32], grad: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports AVX2 and FMA, checked just above.
        return unsafe { elu_backward_avx2(y, grad) };
    }
    elu_backward_body(y, grad)
}

// The default x86-64 target only has SSE2; these copies let LLVM use 8-wide AVX2 lanes where the
// CPU has them (nn.md §9: 15–25 % of the update), chosen at run time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn elu_avx2(v: &mut [f32]) {
    elu_body(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn elu_backward_avx2(y: &[f32], grad: &mut [f32]) {
    elu_backward_body(y, grad)
}

#[inline(always)]
fn elu_body(v: &mut [f32]) {
    for x in v.iter_mut() {
        let e = fast_exp(x.min(0.0)) - 1.0;
        *x = if *x > 0.0 { *x } else { e };
    }
}

#[inline(always)]
fn elu_backward_body(y: &[f32], grad: &mut [f32]) {
    for (g, &y) in grad.iter_mut().zip(y) {
        *g *= if y > 0.0 { 1.0 } else { y + 1.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_matches_libm() {
        let mut worst = 0.0f64;
        let mut x = -80.0f32;
        while x < 80.0 {
            let rel = ((fast_exp(x) as f64) - (x as f64).exp()).abs() / (x as f64).exp();
            worst = worst.max(rel);
            x += 0.0137;
        }
        assert!(worst < 5e-7, "worst relative error {worst}");
        assert_eq!(fast_exp(-1000.0), fast_exp(-87.0));
    }
}
