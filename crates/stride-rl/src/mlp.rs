//! A multilayer perceptron over a flat parameter slice: ELU hidden layers, linear output.
//!
//! Activations are row-major `[batch × features]`; each layer's weights are stored `[in × out]`
//! row-major followed by the bias, so forward is `Y = X·W + b` and every transpose in backward is a
//! stride change in the GEMM call. Post-activation outputs are kept per layer for backward.

use crate::activation::{elu_backward_inplace, elu_inplace};

/// Layer sizes and the parameter layout of one MLP.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mlp {
    /// Sizes from input to output, e.g. `[62, 256, 128, 16]`.
    pub sizes: Vec<usize>,
}

/// Per-batch buffers for one MLP: layer outputs and the backward scratch.
#[derive(Debug, Default, Clone)]
pub struct MlpWorkspace {
    batch: usize,
    /// outputs[l] = output of layer l (post-activation for hidden layers), `[batch × sizes[l+1]]`.
    outputs: Vec<Vec<f32>>,
    grad_a: Vec<f32>,
    grad_b: Vec<f32>,
}

impl Mlp {
    /// An MLP with these layer sizes (input first).
    pub fn new(sizes: Vec<usize>) -> Mlp {
        assert!(sizes.len() >= 2, "an MLP needs an input and an output size");
        Mlp { sizes }
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// Input size.
    pub fn input(&self) -> usize {
        self.sizes[0]
    }

    /// Output size.
    pub fn output(&self) -> usize {
        *self.sizes.last().unwrap()
    }

    fn layers(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        // (offset, in, out)
        let mut off = 0;
        self.sizes.windows(2).map(move |w| {
            let o = off;
            off += w[0] * w[1] + w[1];
            (o, w[0], w[1])
        })
    }

    /// Orthogonal initialisation (gain √2 for hidden layers, `out_gain` for the last), zero biases.
    pub fn init(&self, params: &mut [f32], out_gain: f32, rng: &mut impl rand::Rng) {
        let n = self.sizes.len() - 1;
        for (l, (off, i, o)) in self.layers().enumerate() {
            let gain = if l + 1 == n {
                out_gain
            } else {
                std::f32::consts::SQRT_2
            };
            orthogonal(&mut params[off..off + i * o], i, o, gain, rng);
            params[off + i * o..off + i * o + o].fill(0.0);
        }
    }

    /// Forward pass for `batch` rows of `x`; returns the output `[batch × output]` (kept in `ws`).
    pub fn forward<'w>(
        &self,
        params: &[f32],
        x: &[f32],
        batch: usize,
        ws: &'w mut MlpWorkspace,
    ) -> &'w [f32] {
        ws.ensure(self, batch);
        let n = self.sizes.len() - 1;
        for (l, (off, i, o)) in self.layers().enumerate() {
            let (done, rest) = ws.outputs.split_at_mut(l);
            let input: &[f32] = if l == 0 {
                &x[..batch * i]
            } else {
                &done[l - 1]
            };
            let y = &mut rest[0];
            let (w, b) = params[off..off + i * o + o].split_at(i * o);
            for row in y.chunks_exact_mut(o) {
                row.copy_from_slice(b);
            }
            gemm(
                batch,
                i,
                o,
                input,
                (i as isize, 1),
                w,
                (o as isize, 1),
                y,
                1.0,
            );
            if l + 1 < n {
                elu_inplace(y);
            }
        }
        &ws.outputs[n - 1]
    }

    /// Backward pass after [`Mlp::forward`] on the same `x`: accumulates dL/dparams into `grads`
    /// given dL/doutput `grad_out` `[batch × output]`. The input gradient is not computed.
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        grad_out: &[f32],
        grads: &mut [f32],
        ws: &mut MlpWorkspace,
    ) {
        let batch = ws.batch;
        let layers: Vec<_> = self.layers().collect();
        let n = layers.len();
        ws.grad_a.clear();
        ws.grad_a
            .extend_from_slice(&grad_out[..batch * self.output()]);
        for l in (0..n).rev() {
            let (off, i, o) = layers[l];
            if l + 1 < n {
                elu_backward_inplace(&ws.outputs[l], &mut ws.grad_a);
            }
            let input: &[f32] = if l == 0 {
                &x[..batch * i]
            } else {
                &ws.outputs[l - 1]
            };
            let (gw, gb) = grads[off..off + i * o + o].split_at_mut(i * o);
            // dW += Xᵀ·dZ
            gemm(
                i,
                batch,
                o,
                input,
                (1, i as isize),
                &ws.grad_a,
                (o as isize, 1),
                gw,
                1.0,
            );
            for row in ws.grad_a.chunks_exact(o) {
                for (g, r) in gb.iter_mut().zip(row) {
                    *g += r;
                }
            }
            if l > 0 {
                // dX = dZ·Wᵀ
                let w = &params[off..off + i * o];
                ws.grad_b.clear();
                ws.grad_b.resize(batch * i, 0.0);
                gemm(
                    batch,
                    o,
                    i,
                    &ws.grad_a,
                    (o as isize, 1),
                    w,
                    (1, o as isize),
                    &mut ws.grad_b,
                    0.0,
                );
                std::mem::swap(&mut ws.grad_a, &mut ws.grad_b);
            }
        }
    }
}

impl MlpWorkspace {
    fn ensure(&mut self, mlp: &Mlp, batch: usize) {
        if self.batch == batch && self.outputs.len() == mlp.sizes.len() - 1 {
            return;
        }
        self.batch = batch;
        self.outputs = mlp.sizes[1..]
            .iter()
            .map(|&o| vec![0.0; batch * o])
            .collect();
    }
}

/// C = A·B + beta·C for row/column strides `(rs, cs)`; C is row-major `[m × n]`.
#[allow(clippy::too_many_arguments)]
fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    (rsa, csa): (isize, isize),
    b: &[f32],
    (rsb, csb): (isize, isize),
    c: &mut [f32],
    beta: f32,
) {
    assert!(c.len() >= m * n);
    assert!(
        a.len() >= m * k && b.len() >= k * n,
        "gemm operand too short"
    );
    // SAFETY: the asserts above bound every index the strides reach: A is m×k and B is k×n with the
    // given strides inside slices of at least m·k and k·n elements, and C is m×n row-major.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// Fills `w` (`rows × cols`, row-major) with a scaled (semi-)orthogonal matrix: Gram–Schmidt on a
/// Gaussian matrix, as `torch.nn.init.orthogonal_` does with QR.
fn orthogonal(w: &mut [f32], rows: usize, cols: usize, gain: f32, rng: &mut impl rand::Rng) {
    let (long, short) = (rows.max(cols), rows.min(cols));
    // `short` orthonormal vectors of length `long`.
    let mut q = vec![0.0f64; short * long];
    for v in 0..short {
        loop {
            for x in q[v * long..(v + 1) * long].iter_mut() {
                *x = gaussian(rng);
            }
            for u in 0..v {
                let dot: f64 = (0..long).map(|k| q[v * long + k] * q[u * long + k]).sum();
                for k in 0..long {
                    q[v * long + k] -= dot * q[u * long + k];
                }
            }
            let norm: f64 = q[v * long..(v + 1) * long]
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt();
            if norm > 1e-6 {
                q[v * long..(v + 1) * long]
                    .iter_mut()
                    .for_each(|x| *x /= norm);
                break;
            }
        }
    }
    for r in 0..rows {
        for c in 0..cols {
            let val = if rows >= cols {
                q[c * long + r]
            } else {
                q[r * long + c]
            };
            w[r * cols + c] = gain * val as f32;
        }
    }
}

/// A standard normal sample (Box–Muller).
pub fn gaussian(rng: &mut impl rand::Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
