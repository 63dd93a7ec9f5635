//! Running mean and variance of observations (Chan et al.'s parallel update), kept in checkpoints
//! and applied identically in training, evaluation and deployment.

use serde::{Deserialize, Serialize};

/// Per-feature running statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// Running mean.
    pub mean: Vec<f64>,
    /// Running (population) variance.
    pub var: Vec<f64>,
    /// Samples seen (starts at a tiny epsilon, as in rsl_rl).
    pub count: f64,
    /// Normalised values are clipped to ±clip.
    pub clip: f32,
}

impl Normalizer {
    /// Identity statistics for `n` features.
    pub fn new(n: usize, clip: f32) -> Normalizer {
        Normalizer {
            mean: vec![0.0; n],
            var: vec![1.0; n],
            count: 1e-4,
            clip,
        }
    }

    /// Folds a batch of rows (`[rows × n]`) into the statistics.
    pub fn update(&mut self, batch: &[f32]) {
        let n = self.mean.len();
        let rows = batch.len() / n;
        if rows == 0 {
            return;
        }
        let mut bm = vec![0.0f64; n];
        for row in batch.chunks_exact(n) {
            for (m, &x) in bm.iter_mut().zip(row) {
                *m += x as f64;
            }
        }
        bm.iter_mut().for_each(|m| *m /= rows as f64);
        let mut bv = vec![0.0f64; n];
        for row in batch.chunks_exact(n) {
            for ((v, &x), m) in bv.iter_mut().zip(row).zip(&bm) {
                *v += (x as f64 - m) * (x as f64 - m);
            }
        }
        bv.iter_mut().for_each(|v| *v /= rows as f64);
        let (na, nb) = (self.count, rows as f64);
        let total = na + nb;
        for i in 0..n {
            let delta = bm[i] - self.mean[i];
            self.mean[i] += delta * nb / total;
            self.var[i] = (self.var[i] * na + bv[i] * nb + delta * delta * na * nb / total) / total;
        }
        self.count = total;
    }

    /// Normalises rows in place: (x − mean) / sqrt(var + 1e-8), clipped.
    pub fn normalize(&self, batch: &mut [f32]) {
        let n = self.mean.len();
        let inv: Vec<f32> = self
            .var
            .iter()
            .map(|v| (1.0 / (v + 1e-8).sqrt()) as f32)
            .collect();
        let mean: Vec<f32> = self.mean.iter().map(|&m| m as f32).collect();
        for row in batch.chunks_exact_mut(n) {
            for ((x, m), s) in row.iter_mut().zip(&mean).zip(&inv) {
                *x = ((*x - m) * s).clamp(-self.clip, self.clip);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_stats_equal_the_batch_stats() {
        let mut n = Normalizer::new(2, 100.0);
        let data: Vec<f32> = (0..1000)
            .flat_map(|i| [i as f32, (i % 7) as f32 * 3.0 - 2.0])
            .collect();
        for chunk in data.chunks(2 * 37) {
            n.update(chunk);
        }
        let col = |c: usize| {
            data.iter()
                .skip(c)
                .step_by(2)
                .map(|&x| x as f64)
                .collect::<Vec<_>>()
        };
        for c in 0..2 {
            let v = col(c);
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
            assert!((n.mean[c] - m).abs() < 1e-3 * m.abs().max(1.0), "mean {c}");
            assert!(
                (n.var[c] - var).abs() < 1e-3 * var,
                "var {c}: {} vs {var}",
                n.var[c]
            );
        }
        let mut row = vec![n.mean[0] as f32, 1e9];
        n.normalize(&mut row);
        assert!(row[0].abs() < 1e-4 && row[1] == 100.0);
    }
}
