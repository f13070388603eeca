"""The paper's 16-unit LSTM (:class:`~._networks.SeqNet`) compiled with numba: forward,
backward, gradient clipping and Adam, with the same bits on every x86-64 CPU.

Why a kernel of our own.  torch's ``nn.LSTM`` is far from the flops bound of this network
(``results/bench_hot_paths.md``: at 16 units a time step's products are too small for a
GEMM), and its bits depend on the CPU: MKL's and oneDNN's kernels round another way under
AVX-512, and the closed loop, which copies the motion it sees, turned that into another
pour on every job (docs/protocol.md).  Here

* each trial runs its own ``L_i`` steps (no padding is computed); its gates are
  ``b_ih + b_hh + sum_k x_k W_ih[k] + sum_k h_k W_hh[k]`` summed in that order, the loop
  over the 64 gates innermost (vectorised, never a reduction: compiled without fast-math,
  no sum is reassociated and no product fused, at any vector width);
* the activations are arithmetic (:mod:`._float32`), not calls into the C library;
* a batch's gradient is each trial's own (float32, summed over its steps from the last)
  added in float64 in the order of the trials, not what a GEMM's blocking makes of it.

tests/test_lstm_kernel.py checks the forward pass and the gradients against torch's
(within 1e-5), clipping and Adam against torch's over ten steps, and the same bits when
numba compiles for a generic x86-64 (SSE2, no FMA) instead of this CPU.  On the cup split
(975 trials, one thread, an AVX2 AMD Zen 3) an epoch of ``vel`` costs 0.33 s against torch's
0.44-0.48 s (``make bench``'s table, ``results/bench_hot_paths.md``: 0.34 s, 6.2x its flops
bound, against 0.44 s, 8.0x, in the same run).

The network is ``SeqNet``'s: gates in ``nn.LSTM``'s order (i, f, g, o) with both of its
biases, the initial state ``c_0 = W_init x_1 + b_init``, ``h_0 = tanh(c_0)``, a linear
output.  Weights are kept in the kernel's layout (:class:`KernelNet`: products as
``x @ W``), one flat float32 vector with a view per parameter, so that clipping and Adam act
on one array.  The losses are :func:`~._training.bucket_loss`'s.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._libm import check_no_svml
from ._float32 import JIT_OPTIONS, sigmoid32, tanh32

#: the parameters in the flat vector's order: name, kernel shape from (n_in, hidden, n_out),
#: and the SeqNet state-dict entry it is (transposed where the kernel multiplies ``x @ W``)
_LAYOUT = (("w_init", lambda a, h, o: (a, h), "init.weight", True),
           ("b_init", lambda a, h, o: (h,), "init.bias", False),
           ("w_ih", lambda a, h, o: (a, 4 * h), "lstm.weight_ih_l0", True),
           ("b_ih", lambda a, h, o: (4 * h,), "lstm.bias_ih_l0", False),
           ("w_hh", lambda a, h, o: (h, 4 * h), "lstm.weight_hh_l0", True),
           ("b_hh", lambda a, h, o: (4 * h,), "lstm.bias_hh_l0", False),
           ("w_out", lambda a, h, o: (h, o), "out.weight", True),
           ("b_out", lambda a, h, o: (o,), "out.bias", False))


class KernelNet:
    """A :class:`~._networks.SeqNet`'s weights in the kernel's layout.

    ``flat`` : (n_params,) float32, every parameter; ``views`` : the eight parameters as
    views of it, in :data:`_LAYOUT`'s order.
    """

    def __init__(self, n_in: int, hidden: int, n_out: int, flat: np.ndarray | None = None):
        self.n_in, self.hidden, self.n_out = n_in, hidden, n_out
        shapes = [shape(n_in, hidden, n_out) for _, shape, _, _ in _LAYOUT]
        sizes = [int(np.prod(s)) for s in shapes]
        self.flat = np.zeros(sum(sizes), np.float32) if flat is None else np.ascontiguousarray(flat, np.float32)
        if self.flat.size != sum(sizes):
            raise ValueError(f"a {n_in}-input, {hidden}-unit, {n_out}-output network has {sum(sizes)} parameters, "
                             f"got {self.flat.size}")
        offsets = np.cumsum([0] + sizes)
        self.views = tuple(self.flat[a:b].reshape(s) for a, b, s in zip(offsets[:-1], offsets[1:], shapes))

    @classmethod
    def from_seqnet(cls, net) -> KernelNet:
        sd = {k: v.detach().cpu().numpy() for k, v in net.state_dict().items()}
        kn = cls(net.init.in_features, net.lstm.hidden_size, net.out.out_features)
        for view, (_, _, key, transposed) in zip(kn.views, _LAYOUT):
            view[...] = sd[key].T if transposed else sd[key]
        return kn

    def to_seqnet(self):
        """A :class:`~._networks.SeqNet` with these weights."""
        import torch

        from ._networks import SeqNet

        with torch.random.fork_rng(devices=[]):  # a container: torch's global generator is left as it was
            net = SeqNet(self.n_in, self.n_out, self.hidden)
        sd = {key: torch.from_numpy(np.ascontiguousarray(view.T if transposed else view).copy())
              for view, (_, _, key, transposed) in zip(self.views, _LAYOUT)}
        net.load_state_dict(sd)
        return net

    # -- inference ------------------------------------------------------------------------
    def forward(self, x: np.ndarray, lengths: np.ndarray | None = None) -> np.ndarray:
        """Outputs over each trial's first ``lengths[i]`` steps (all ``T`` when ``None``);
        x (n, T, n_in) -> (n, T, n_out), zero past a trial's length."""
        x = _inputs(x, 3, self.n_in)
        n, T, _ = x.shape
        L = np.full(n, T, np.int64) if lengths is None else np.minimum(np.asarray(lengths, np.int64), T)
        out = np.zeros((n, T, self.n_out), np.float32)
        h, c = self.initial_state(x[:, 0])
        _run(x, L, h, c, out, *self.views[2:])
        return out

    def loss(self, x, y, lengths, classification: bool, scale: float) -> float:
        """The training loss over every trial (see the module docstring), forward only."""
        L = np.asarray(lengths, np.int64)
        out = self.forward(x, L)
        return float(_loss_only(out, np.ascontiguousarray(y, np.float32), L, classification, float(scale)))

    def initial_state(self, x1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h_0, c_0)`` of a batch from its first inputs: x1 (n, n_in) -> two (n, hidden)."""
        x1 = _inputs(x1, 2, self.n_in)
        h = np.empty((x1.shape[0], self.hidden), np.float32)
        c = np.empty_like(h)
        _initial_state(x1, h, c, self.views[0], self.views[1])
        return h, c

    def step(self, x_t: np.ndarray, h: np.ndarray, c: np.ndarray) -> np.ndarray:
        """One step of a batch: x_t (n, n_in) -> (n, n_out); ``h`` and ``c`` are updated in place."""
        x_t = _inputs(x_t, 2, self.n_in)
        out = np.empty((x_t.shape[0], self.n_out), np.float32)
        _run(x_t[:, None, :], np.ones(x_t.shape[0], np.int64), h, c, out[:, None, :], *self.views[2:])
        return out


def _inputs(x, ndim, n_in):
    x = np.ascontiguousarray(x, np.float32)
    if x.ndim != ndim or x.shape[-1] != n_in:
        raise ValueError(f"expected inputs of {ndim} dimensions with {n_in} features last, got shape {x.shape}")
    return x


# -- the compiled core ------------------------------------------------------------------------

@numba.njit(**JIT_OPTIONS)
def _init_one(x0, c, h, w_init, b_init):
    H = b_init.size
    for j in range(H):
        c[j] = b_init[j]
    for k in range(x0.size):
        xk = x0[k]
        for j in range(H):
            c[j] += xk * w_init[k, j]
    for j in range(H):
        h[j] = tanh32(c[j])


@numba.njit(**JIT_OPTIONS)
def _cell(x_t, h_prev, c_prev, a, gates, c, tc, h, w_ih, b_ih, w_hh, b_hh):
    """One LSTM step: pre-activations ``a`` (4H), activations ``gates`` (i, f, g, o), the new
    cell ``c``, its ``tanh`` and the new ``h``."""
    H = h.size
    G = 4 * H
    for j in range(G):
        a[j] = b_ih[j] + b_hh[j]
    for k in range(x_t.size):
        xk = x_t[k]
        for j in range(G):
            a[j] += xk * w_ih[k, j]
    for k in range(H):
        hk = h_prev[k]
        for j in range(G):
            a[j] += hk * w_hh[k, j]
    for j in range(H):
        gates[j] = sigmoid32(a[j])
        gates[H + j] = sigmoid32(a[H + j])
        gates[2 * H + j] = tanh32(a[2 * H + j])
        gates[3 * H + j] = sigmoid32(a[3 * H + j])
    for j in range(H):
        c[j] = gates[H + j] * c_prev[j] + gates[j] * gates[2 * H + j]
        tc[j] = tanh32(c[j])
        h[j] = gates[3 * H + j] * tc[j]


@numba.njit(**JIT_OPTIONS)
def _output(h, out, w_out, b_out):
    for o in range(b_out.size):
        out[o] = b_out[o]
    for k in range(h.size):
        hk = h[k]
        for o in range(b_out.size):
            out[o] += hk * w_out[k, o]


@numba.njit(**JIT_OPTIONS)
def _initial_state(x1, h, c, w_init, b_init):
    for i in range(x1.shape[0]):
        _init_one(x1[i], c[i], h[i], w_init, b_init)


@numba.njit(**JIT_OPTIONS)
def _run(x, L, h_state, c_state, out, w_ih, b_ih, w_hh, b_hh, w_out, b_out):
    """Each trial ``i`` from its state ``(h_state[i], c_state[i])`` for ``L[i]`` steps of ``x[i]``,
    its outputs into ``out[i]`` and its last state back into the state arrays (one function
    for whole sequences and for generation's single steps: one compilation, the same bits)."""
    H = b_ih.size // 4
    a = np.empty(4 * H, np.float32)
    gates = np.empty(4 * H, np.float32)
    tc = np.empty(H, np.float32)
    h = np.empty((2, H), np.float32)
    c = np.empty((2, H), np.float32)
    for i in range(x.shape[0]):
        if L[i] <= 0:
            continue
        for j in range(H):  # element by element: see _loss_and_gradients
            h[0, j] = h_state[i, j]
            c[0, j] = c_state[i, j]
        for t in range(L[i]):
            p, q = t % 2, (t + 1) % 2
            _cell(x[i, t], h[p], c[p], a, gates, c[q], tc, h[q], w_ih, b_ih, w_hh, b_hh)
            _output(h[q], out[i, t], w_out, b_out)
        last = L[i] % 2
        for j in range(H):
            h_state[i, j] = h[last, j]
            c_state[i, j] = c[last, j]


@numba.njit(**JIT_OPTIONS)
def _trial_loss(out, y, L, classification, scale, dout):
    """A trial's loss over its ``L`` steps and its gradient ``dout`` w.r.t. the outputs."""
    loss = 0.0
    if classification:
        for t in range(L):
            a0, a1 = out[t, 0], out[t, 1]
            m = max(a0, a1)
            lse = m + math.log(math.exp(a0 - m) + math.exp(a1 - m))
            label = int(y[t])
            loss += lse - out[t, label]
            for k in range(2):
                p = math.exp(out[t, k] - lse)
                dout[t, k] = (p - (np.float32(1.0) if k == label else np.float32(0.0))) / scale
        return loss / scale
    for t in range(L):
        e = out[t, 0] - y[t]
        loss += e * e
        dout[t, 0] = np.float32(2.0) * e / np.float32(L) / scale
    return loss / L / scale


@numba.njit(**JIT_OPTIONS)
def _loss_only(out, y, L, classification, scale):
    dout = np.empty((out.shape[1], out.shape[2]), np.float32)
    total = 0.0
    for i in range(out.shape[0]):
        if L[i] > 0:
            total += _trial_loss(out[i], y[i], min(L[i], out.shape[1]), classification, np.float32(scale), dout)
    return total


@numba.njit(**JIT_OPTIONS)
def _loss_and_gradients(x, y, L, idx, classification, scale, grad, part,
                        w_init, b_init, w_ih, b_ih, w_hh, b_hh, w_out, b_out,
                        g_w_init, g_b_init, g_w_ih, g_b_ih, g_w_hh, g_b_hh, g_w_out, g_b_out):
    """The loss of the trials ``idx`` (divided by ``scale``) and its gradient, added into
    ``grad`` (float64, flat); ``part`` (float32, flat) is one trial's gradient, the ``g_*``
    its views."""
    H = b_init.size
    G = 4 * H
    n_out = b_out.size
    T = x.shape[1]
    gates = np.empty((T, G), np.float32)
    a = np.empty(G, np.float32)
    cs = np.empty((T + 1, H), np.float32)
    hs = np.empty((T + 1, H), np.float32)
    tcs = np.empty((T, H), np.float32)
    out = np.empty((T, n_out), np.float32)
    dout = np.empty((T, n_out), np.float32)
    dh = np.empty(H, np.float32)
    dh_next = np.empty(H, np.float32)
    dc_next = np.empty(H, np.float32)
    da = np.empty(G, np.float32)
    w_hh_rows = np.ascontiguousarray(w_hh.T)  # (4H, H): dh_prev's sum vectorised over its H
    total = 0.0
    for i in idx:
        n_steps = min(L[i], T)
        if n_steps <= 0:
            continue
        xi = x[i]
        _init_one(xi[0], cs[0], hs[0], w_init, b_init)
        for t in range(n_steps):
            _cell(xi[t], hs[t], cs[t], a, gates[t], cs[t + 1], tcs[t], hs[t + 1], w_ih, b_ih, w_hh, b_hh)
            _output(hs[t + 1], out[t], w_out, b_out)
        total += _trial_loss(out, y[i], n_steps, classification, np.float32(scale), dout)
        part[:] = 0.0
        dh_next[:] = 0.0
        dc_next[:] = 0.0
        for t in range(n_steps - 1, -1, -1):
            for k in range(H):
                dh[k] = dh_next[k]
            for o in range(n_out):
                d = dout[t, o]
                g_b_out[o] += d
                for k in range(H):
                    g_w_out[k, o] += hs[t + 1, k] * d
                    dh[k] += w_out[k, o] * d
            for j in range(H):
                gi, gf, gg, go = gates[t, j], gates[t, H + j], gates[t, 2 * H + j], gates[t, 3 * H + j]
                tc = tcs[t, j]
                dc = dc_next[j] + dh[j] * go * (np.float32(1.0) - tc * tc)
                da[j] = dc * gg * gi * (np.float32(1.0) - gi)
                da[H + j] = dc * cs[t, j] * gf * (np.float32(1.0) - gf)
                da[2 * H + j] = dc * gi * (np.float32(1.0) - gg * gg)
                da[3 * H + j] = dh[j] * tc * go * (np.float32(1.0) - go)
                dc_next[j] = dc * gf
            for j in range(G):
                g_b_ih[j] += da[j]
            for k in range(xi.shape[1]):
                xk = xi[t, k]
                for j in range(G):
                    g_w_ih[k, j] += xk * da[j]
            for k in range(H):
                hk = hs[t, k]
                for j in range(G):
                    g_w_hh[k, j] += hk * da[j]
            for k in range(H):
                dh_next[k] = 0.0
            for j in range(G):
                dj = da[j]
                for k in range(H):
                    dh_next[k] += w_hh_rows[j, k] * dj
        # the initial state: c_0 = W_init x_1 + b_init, h_0 = tanh(c_0)
        for j in range(H):
            dc0 = dc_next[j] + dh_next[j] * (np.float32(1.0) - hs[0, j] * hs[0, j])
            g_b_init[j] += dc0
            for k in range(xi.shape[1]):
                g_w_init[k, j] += xi[0, k] * dc0
        # element by element, not ``g_b_hh[:] = g_b_ih`` and ``grad += part``: numba compiles
        # a whole-array assignment's shape-mismatch error (its message's string formatting),
        # 2 of this function's 6 s of compilation
        for j in range(G):
            g_b_hh[j] = g_b_ih[j]  # both biases enter every gate alike
        for k in range(grad.size):
            grad[k] += part[k]
    return total


@numba.njit(**JIT_OPTIONS)
def _clip_and_adam(theta, grad, m, v, step, lr, beta1, beta2, eps, max_norm):
    """Clip ``grad`` (float64) to ``max_norm`` (``torch.nn.utils.clip_grad_norm_``'s rule; no
    clip when ``max_norm`` <= 0), then one Adam step on ``theta`` (torch's update, float32)."""
    g32 = np.empty(grad.size, np.float32)
    for k in range(grad.size):
        g32[k] = grad[k]
    if max_norm > 0:
        sq = 0.0
        for k in range(g32.size):
            sq += np.float64(g32[k]) * np.float64(g32[k])
        coef = min(max_norm / (math.sqrt(sq) + 1e-6), 1.0)
        c32 = np.float32(coef)
        for k in range(g32.size):
            g32[k] = g32[k] * c32
    bc1 = 1.0 - beta1 ** step
    bc2_sqrt = np.float32(math.sqrt(1.0 - beta2 ** step))
    step_size = np.float32(lr / bc1)
    w1 = np.float32(1.0 - beta1)
    b2 = np.float32(beta2)
    w2 = np.float32(1.0 - beta2)
    e = np.float32(eps)
    for k in range(theta.size):
        g = g32[k]
        m[k] = m[k] + w1 * (g - m[k])
        v[k] = v[k] * b2 + w2 * g * g
        theta[k] = theta[k] - step_size * (m[k] / (math.sqrt(v[k]) / bc2_sqrt + e))


class KernelTrainer:
    """Adam (torch's defaults) on one :class:`KernelNet`, one step per call of :meth:`step`.

    ``max_norm``: gradients clipped to this norm first (``None``: not clipped).
    """

    def __init__(self, net: KernelNet, lr: float, max_norm: float | None = None, betas=(0.9, 0.999),
                 eps: float = 1e-8):
        check_no_svml()
        self.net, self.lr, self.max_norm, self.betas, self.eps = net, float(lr), max_norm, betas, float(eps)
        self.m = np.zeros_like(net.flat)
        self.v = np.zeros_like(net.flat)
        self.n_steps = 0
        self._part = KernelNet(net.n_in, net.hidden, net.n_out)

    def loss_and_gradient(self, x, y, lengths, idx, classification: bool, scale: float, grad=None):
        """The loss of trials ``idx`` at the current weights; its gradient is added into
        ``grad`` (float64, flat; a new one when ``None``).  x (n, T, n_in) float32, y (n, T)
        float32, lengths (n,) int64.  Returns ``(loss, grad)``."""
        grad = np.zeros(self.net.flat.size, np.float64) if grad is None else grad
        loss = _loss_and_gradients(x, y, lengths, np.asarray(idx, np.int64), classification, float(scale), grad,
                                   self._part.flat, *self.net.views, *self._part.views)
        return loss, grad

    def step(self, grad) -> None:
        self.n_steps += 1
        b1, b2 = self.betas
        _clip_and_adam(self.net.flat, grad, self.m, self.v, self.n_steps, self.lr, b1, b2, self.eps,
                       -1.0 if self.max_norm is None else float(self.max_norm))
