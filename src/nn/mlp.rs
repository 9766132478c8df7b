//! Dense layers and multilayer perceptrons with separate parameter, gradient
//! and forward-cache storage.
//!
//! Layout: all parameters of an [`Mlp`] live in one flat `Vec<f32>`; layer
//! `l` (inputs `n_in = sizes[l]`, outputs `n_out = sizes[l+1]`) stores its
//! weight matrix `W` row-major as `W[k][j]` (`k` = input, `j` = output, so
//! `y = x W + b`) followed by its bias `b[j]`. Gradients ([`MlpGrads`]) use the
//! identical layout, so Adam, soft updates, checksums and files are plain
//! loops over one slice. Batches are row-major `batch x features`.
//!
//! Hidden layers use ReLU; the output activation is chosen per network
//! (Tanh for actors, Identity for critics).

use crate::nn::kernels::{Epilogue, Matrix, MatrixMut, Operands, Strided, gemm, on_widest, relu, transpose};
use crate::rng::{self, Stream};
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Element-wise activation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Activation {
    Identity,
    Relu,
    Tanh,
}

impl Activation {
    /// Applies the activation in place.
    pub fn apply(self, v: &mut [f32]) {
        match self {
            Activation::Identity => {}
            Activation::Relu => {
                // `!(x <= 0)` rather than `x > 0` (see `kernels::relu`).
                for x in v.iter_mut() {
                    *x = relu(*x);
                }
            }
            Activation::Tanh => {
                for x in v.iter_mut() {
                    *x = crate::math::tanhf(*x);
                }
            }
        }
    }

    /// `d[i] *= f'(z_i)` expressed through the activation's output `y = f(z)`.
    pub fn backprop(self, y: &[f32], d: &mut [f32]) {
        match self {
            Activation::Identity => {}
            Activation::Relu => {
                for (di, &yi) in d.iter_mut().zip(y) {
                    *di = if yi > 0.0 { *di } else { 0.0 };
                }
            }
            Activation::Tanh => {
                for (di, &yi) in d.iter_mut().zip(y) {
                    *di *= 1.0 - yi * yi;
                }
            }
        }
    }
}

/// A batch of input rows read in place: row `r` is `data[r * ld..r * ld + width]`
/// (`ld` >= the width the reader needs), so a network can read a prefix of
/// wider rows, e.g. the observation inside a critic-input row.
#[derive(Clone, Copy, Debug)]
pub struct Rows<'a> {
    pub data: &'a [f32],
    pub ld: usize,
}

/// Borrowed view of one dense layer's parameters.
#[derive(Clone, Copy, Debug)]
pub struct Dense<'a> {
    pub n_in: usize,
    pub n_out: usize,
    /// `n_in x n_out`, row-major (`w[k * n_out + j]`).
    pub w: &'a [f32],
    /// `n_out`.
    pub b: &'a [f32],
}

impl Dense<'_> {
    /// `y = x W + b` for `batch` rows (`x`: `batch x n_in`, `y`: `batch x n_out`).
    /// Each `y[r][j]` starts at `b[j]` and adds `x[r][k] * W[k][j]` for `k`
    /// ascending; `epi` is applied on the way out (ReLU for hidden layers).
    pub fn forward(&self, x: Rows<'_>, batch: usize, y: &mut [f32], epi: Epilogue<'_>) {
        let op = Operands {
            rows: batch,
            cols: self.n_out,
            kdim: self.n_in,
            a: Strided { data: x.data, rs: x.ld, ts: 1 },
            b: Matrix { data: self.w, ld: self.n_out },
            init: Some(self.b),
            epi,
        };
        gemm(op, MatrixMut { data: y, ld: self.n_out });
    }

    /// Parameter gradients for upstream gradient `dz` (`batch x n_out`) and
    /// layer input `x`: `dW[k][j] = sum_r x[r][k] dz[r][j]`, `db[j] = sum_r
    /// dz[r][j]` (r ascending). Overwrites `dw` and `db`.
    pub fn backward_params(&self, x: Rows<'_>, dz: &[f32], batch: usize, dw: &mut [f32], db: &mut [f32]) {
        let (n_in, n_out) = (self.n_in, self.n_out);
        let x_t = Strided { data: x.data, rs: 1, ts: x.ld };
        let dz = Matrix { data: dz, ld: n_out };
        let op = Operands { rows: n_in, cols: n_out, kdim: batch, a: x_t, b: dz, init: None, epi: Epilogue::Store };
        gemm(op, MatrixMut { data: dw, ld: n_out });
        // db as one more kernel row whose left operand is all ones (stride
        // 0): `1 * g` is exact, so this is the plain sum from 0, r ascending.
        let ones = Strided { data: &[1.0], rs: 0, ts: 0 };
        gemm(Operands { rows: 1, a: ones, ..op }, MatrixMut { data: db, ld: n_out });
    }

    /// Input gradient restricted to input columns `cols`:
    /// `dx[r][k - cols.start] = sum_j dz[r][j] W[k][j]` (j ascending), then
    /// `epi` (indexed like `dx`; the previous layer's ReLU mask).
    /// `wt` is scratch of at least `n_in * n_out` (receives `W` transposed).
    pub fn backward_input(
        &self,
        dz: &[f32],
        batch: usize,
        cols: Range<usize>,
        wt: &mut [f32],
        dx: &mut [f32],
        epi: Epilogue<'_>,
    ) {
        let (n_in, n_out) = (self.n_in, self.n_out);
        assert!(cols.end <= n_in && cols.start <= cols.end);
        let width = cols.end - cols.start;
        // wt[j * n_in + k] = W[k][j] for k in cols.
        transpose(width, n_out, &self.w[cols.start * n_out..], n_out, &mut wt[cols.start..n_in * n_out], n_in);
        let op = Operands {
            rows: batch,
            cols: width,
            kdim: n_out,
            a: Strided { data: dz, rs: n_out, ts: 1 },
            // Columns `cols` of `W` transposed: `wt` from its column `cols.start`.
            b: Matrix { data: &wt[cols.start..], ld: n_in },
            init: None,
            epi,
        };
        gemm(op, MatrixMut { data: dx, ld: width });
    }
}

/// A multilayer perceptron: dense layers, ReLU between them, `out_act` at
/// the end.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    out_act: Activation,
    params: Vec<f32>,
    /// Start of layer `l`'s weights in `params`.
    offsets: Vec<usize>,
}

fn layout(sizes: &[usize]) -> (Vec<usize>, usize) {
    assert!(sizes.len() >= 2, "an Mlp needs at least input and output sizes");
    assert!(sizes.iter().all(|&s| s > 0), "layer sizes must be positive");
    let mut offsets = Vec::with_capacity(sizes.len() - 1);
    let mut n = 0;
    for l in 0..sizes.len() - 1 {
        offsets.push(n);
        n += sizes[l] * sizes[l + 1] + sizes[l + 1];
    }
    (offsets, n)
}

impl Mlp {
    /// All-zero parameters.
    pub fn zeros(sizes: &[usize], out_act: Activation) -> Self {
        let (offsets, n) = layout(sizes);
        Mlp { sizes: sizes.to_vec(), out_act, params: vec![0.0; n], offsets }
    }

    /// DDPG initialisation (Lillicrap et al. 2016, sec. 7): every weight and
    /// bias of hidden layer `l` is uniform in `[-1/sqrt(fan_in), 1/sqrt(fan_in))`
    /// with `fan_in = sizes[l]`; the final layer's weights and biases are
    /// uniform in `[-3e-3, 3e-3)`. Draws are `rng::uniform` (f64, rounded to
    /// f32) taken layer by layer, weights row-major then biases.
    pub fn new(sizes: &[usize], out_act: Activation, rng: &mut Stream) -> Self {
        let mut m = Self::zeros(sizes, out_act);
        let nl = m.n_layers();
        for l in 0..nl {
            let bound = if l + 1 == nl { 3e-3 } else { 1.0 / (sizes[l] as f64).sqrt() };
            let start = m.offsets[l];
            let len = sizes[l] * sizes[l + 1] + sizes[l + 1];
            for p in &mut m.params[start..start + len] {
                *p = rng::uniform(rng, -bound, bound) as f32;
            }
        }
        m
    }

    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }
    pub fn out_act(&self) -> Activation {
        self.out_act
    }
    pub fn n_layers(&self) -> usize {
        self.sizes.len() - 1
    }
    pub fn in_dim(&self) -> usize {
        self.sizes[0]
    }
    pub fn out_dim(&self) -> usize {
        *self.sizes.last().unwrap()
    }
    pub fn n_params(&self) -> usize {
        self.params.len()
    }
    /// Widest layer (for scratch sizing).
    pub fn max_width(&self) -> usize {
        *self.sizes.iter().max().unwrap()
    }
    pub fn params(&self) -> &[f32] {
        &self.params
    }
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }
    /// Offset of layer `l`'s weights in the flat parameter vector (biases
    /// follow at `+ n_in * n_out`).
    pub fn layer_offset(&self, l: usize) -> usize {
        self.offsets[l]
    }

    /// View of layer `l`.
    pub fn layer(&self, l: usize) -> Dense<'_> {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.offsets[l];
        Dense {
            n_in,
            n_out,
            w: &self.params[o..o + n_in * n_out],
            b: &self.params[o + n_in * n_out..o + n_in * n_out + n_out],
        }
    }

    fn activation(&self, l: usize) -> Activation {
        if l + 1 == self.n_layers() { self.out_act } else { Activation::Relu }
    }

    /// Forward pass of `batch` rows of `x` (`batch x in_dim`). Stores the input
    /// and every layer's output in `cache` and returns the output
    /// (`batch x out_dim`).
    pub fn forward<'c>(&self, x: &[f32], batch: usize, cache: &'c mut MlpCache) -> &'c [f32] {
        cache.prepare(&self.sizes, batch);
        let n0 = self.sizes[0] * batch;
        cache.acts[0][..n0].copy_from_slice(&x[..n0]);
        cache.input_kept = true;
        self.forward_from(None, batch, cache)
    }

    /// [`forward`](Self::forward) reading the input rows in place, without
    /// copying them into `cache`; the backward pass then takes them again
    /// ([`backward_rows`](Self::backward_rows)).
    pub fn forward_rows<'c>(&self, x: Rows<'_>, batch: usize, cache: &'c mut MlpCache) -> &'c [f32] {
        assert!(x.ld >= self.in_dim(), "forward_rows: row stride {} < input width {}", x.ld, self.in_dim());
        cache.prepare(&self.sizes, batch);
        cache.input_kept = false;
        self.forward_from(Some(x), batch, cache)
    }

    /// Runs every layer; layer 0 reads `x`, or the cache's input copy.
    fn forward_from<'c>(&self, x: Option<Rows<'_>>, batch: usize, cache: &'c mut MlpCache) -> &'c [f32] {
        let nl = self.n_layers();
        cache.pre_out_is_out = self.out_act != Activation::Tanh;
        for l in 0..nl {
            let (lo, hi) = cache.acts.split_at_mut(l + 1);
            let xin = match x {
                Some(x) if l == 0 => x,
                _ => Rows { data: &lo[l][..self.sizes[l] * batch], ld: self.sizes[l] },
            };
            let y = &mut hi[0][..self.sizes[l + 1] * batch];
            match self.activation(l) {
                // Hidden layers: the ReLU is fused into the kernel's store.
                Activation::Relu => self.layer(l).forward(xin, batch, y, Epilogue::Relu),
                act => {
                    self.layer(l).forward(xin, batch, y, Epilogue::Store);
                    if act == Activation::Tanh {
                        // Kept for the saturation diagnostics and the
                        // pre-activation penalty: tanh(z) = 1 loses z.
                        cache.pre_out[..y.len()].copy_from_slice(y);
                    }
                    act.apply(y);
                }
            }
        }
        &cache.acts[nl][..self.out_dim() * batch]
    }

    /// The cache's copy of the input (after [`forward`](Self::forward)).
    fn kept_input<'c>(&self, cache: &'c MlpCache) -> Rows<'c> {
        Rows { data: &cache.acts[0][..self.in_dim() * cache.batch], ld: self.in_dim() }
    }

    /// Backward pass for the batch last run through `forward` with `cache`.
    /// `dy` is dLoss/dOutput (`batch x out_dim`). Overwrites `grads` with
    /// dLoss/dParams; if `dx` is given it receives dLoss/dInput
    /// (`batch x in_dim`).
    pub fn backward(&self, cache: &MlpCache, dy: &[f32], grads: &mut MlpGrads, dx: Option<&mut [f32]>) {
        assert!(cache.input_kept, "backward after forward_rows: use backward_rows with the same input");
        self.backward_rows(cache, self.kept_input(cache), dy, grads, dx);
    }

    /// [`backward`](Self::backward) after [`forward_rows`](Self::forward_rows):
    /// `x` must be the rows that forward pass read.
    pub fn backward_rows(&self, cache: &MlpCache, x: Rows<'_>, dy: &[f32], grads: &mut MlpGrads, dx: Option<&mut [f32]>) {
        assert!(x.ld >= self.in_dim(), "backward_rows: row stride {} < input width {}", x.ld, self.in_dim());
        let cols = 0..self.in_dim();
        self.backward_impl(cache, x, dy, None, grads, true, dx.map(|d| (cols, d)));
    }

    /// [`backward_rows`](Self::backward_rows) with `dz_extra` (`batch x
    /// out_dim`) added to the gradient at the output layer's
    /// pre-activation, after the output activation's derivative: the
    /// gradient of a loss term on the pre-activation itself.
    pub fn backward_rows_with_preact(&self, cache: &MlpCache, x: Rows<'_>, dy: &[f32], dz_extra: &[f32], grads: &mut MlpGrads) {
        assert!(x.ld >= self.in_dim(), "backward_rows: row stride {} < input width {}", x.ld, self.in_dim());
        self.backward_impl(cache, x, dy, Some(dz_extra), grads, true, None);
    }

    /// Only the input gradient for input columns `cols`
    /// (`dx`: `batch x cols.len()`); parameter gradients in `scratch` are left
    /// untouched (only its scratch buffers are used). Works after either
    /// forward pass: the input itself is not needed.
    pub fn backward_input(&self, cache: &MlpCache, dy: &[f32], scratch: &mut MlpGrads, cols: Range<usize>, dx: &mut [f32]) {
        self.backward_impl(cache, self.kept_input(cache), dy, None, scratch, false, Some((cols, dx)));
    }

    fn backward_impl(
        &self,
        cache: &MlpCache,
        x: Rows<'_>,
        dy: &[f32],
        dz_extra: Option<&[f32]>,
        grads: &mut MlpGrads,
        param_grads: bool,
        mut dx: Option<(Range<usize>, &mut [f32])>,
    ) {
        let batch = cache.batch;
        let nl = self.n_layers();
        assert_eq!(cache.sizes, self.sizes, "cache belongs to another network shape");
        assert_eq!(grads.g.len(), self.params.len(), "grads belong to another network shape");
        grads.prepare(self.max_width() * batch, self.max_width() * self.max_width());
        let MlpGrads { g, cur, next, wt } = grads;
        let out = self.out_dim();
        cur[..batch * out].copy_from_slice(&dy[..batch * out]);
        self.out_act.backprop(&cache.acts[nl][..batch * out], &mut cur[..batch * out]);
        if let Some(extra) = dz_extra {
            for (d, &e) in cur[..batch * out].iter_mut().zip(&extra[..batch * out]) {
                *d += e;
            }
        }
        for l in (0..nl).rev() {
            let layer = self.layer(l);
            let (n_in, n_out) = (layer.n_in, layer.n_out);
            let dz = &cur[..batch * n_out];
            if param_grads {
                let o = self.offsets[l];
                let (dw, db) = g[o..o + n_in * n_out + n_out].split_at_mut(n_in * n_out);
                let xin = if l == 0 { x } else { Rows { data: &cache.acts[l][..batch * n_in], ld: n_in } };
                layer.backward_params(xin, dz, batch, dw, db);
            }
            if l > 0 {
                // Layer l - 1 is hidden (ReLU): its derivative is fused into
                // the kernel's store as a mask by its output.
                let mask = Epilogue::PositiveMask { y: &cache.acts[l][..batch * n_in], ld: n_in };
                layer.backward_input(dz, batch, 0..n_in, wt, &mut next[..batch * n_in], mask);
                std::mem::swap(cur, next);
            } else if let Some((cols, d)) = dx.take() {
                let w = cols.end - cols.start;
                layer.backward_input(dz, batch, cols, wt, &mut d[..batch * w], Epilogue::Store);
            }
        }
    }
}

/// θ' ← τθ + (1−τ)θ' element-wise, computed as `tau * o + (1 - tau) * t`.
pub fn soft_update(target: &mut [f32], online: &[f32], tau: f32) {
    assert_eq!(target.len(), online.len());
    let keep = 1.0 - tau;
    on_widest(
        #[inline(always)]
        || {
            for (t, &o) in target.iter_mut().zip(online) {
                *t = soft_blend(*t, o, tau, keep);
            }
        },
    );
}

/// One element of the soft update: `tau * online + keep * target`, with
/// `keep = 1 - tau` (shared with [`crate::nn::Adam::step_with_target`]).
#[inline(always)]
pub fn soft_blend(target: f32, online: f32, tau: f32, keep: f32) -> f32 {
    tau * online + keep * target
}

/// Forward activations of one network for one batch (input copy and each
/// layer's output). Grows on demand, never shrinks.
#[derive(Clone, Debug, Default)]
pub struct MlpCache {
    sizes: Vec<usize>,
    batch: usize,
    acts: Vec<Vec<f32>>,
    /// `acts[0]` holds the last pass's input ([`Mlp::forward`], not
    /// [`Mlp::forward_rows`]).
    input_kept: bool,
    /// The output layer's pre-activation of the last pass, when the output
    /// activation is Tanh (otherwise the output itself is it).
    pre_out: Vec<f32>,
    pre_out_is_out: bool,
}

impl MlpCache {
    /// A cache preallocated for `net` and up to `batch` rows.
    pub fn new(net: &Mlp, batch: usize) -> Self {
        let mut c = MlpCache::default();
        c.prepare(net.sizes(), batch);
        c
    }

    fn prepare(&mut self, sizes: &[usize], batch: usize) {
        if self.sizes != sizes {
            self.sizes = sizes.to_vec();
            self.acts.resize(sizes.len(), Vec::new());
        }
        for (a, &s) in self.acts.iter_mut().zip(sizes) {
            if a.len() < s * batch {
                a.resize(s * batch, 0.0);
            }
        }
        let out = sizes[sizes.len() - 1] * batch;
        if self.pre_out.len() < out {
            self.pre_out.resize(out, 0.0);
        }
        self.batch = batch;
    }

    /// Rows in the last forward pass.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// Output of the last forward pass.
    pub fn output(&self) -> &[f32] {
        &self.acts[self.acts.len() - 1][..self.sizes[self.sizes.len() - 1] * self.batch]
    }

    /// The output layer's pre-activation `z` of the last forward pass
    /// (`output = act(z)`).
    pub fn pre_activation(&self) -> &[f32] {
        if self.pre_out_is_out { self.output() } else { &self.pre_out[..self.sizes[self.sizes.len() - 1] * self.batch] }
    }
}

/// Parameter gradients (same layout as [`Mlp::params`]) plus backward scratch.
#[derive(Clone, Debug)]
pub struct MlpGrads {
    /// dLoss/dParams, flat, in the parameter layout.
    pub g: Vec<f32>,
    cur: Vec<f32>,
    next: Vec<f32>,
    wt: Vec<f32>,
}

impl MlpGrads {
    pub fn new(net: &Mlp, batch: usize) -> Self {
        let w = net.max_width();
        MlpGrads { g: vec![0.0; net.n_params()], cur: vec![0.0; w * batch], next: vec![0.0; w * batch], wt: vec![0.0; w * w] }
    }

    fn prepare(&mut self, act: usize, wt: usize) {
        if self.cur.len() < act {
            self.cur.resize(act, 0.0);
            self.next.resize(act, 0.0);
        }
        if self.wt.len() < wt {
            self.wt.resize(wt, 0.0);
        }
    }
}
