"""The stacked networks of :func:`~._training.train_networks`' batched kernel: many small
LSTMs as one set of weights with a leading "network" axis, their recurrence as batched
matrix products, and Adam with one step count per network (see :mod:`._training`, "Same
result alone or together")."""

from __future__ import annotations

import numpy as np
import torch

from ._networks import SeqNet


class MaskedAdam:
    """Adam (torch's defaults and update formula) on stacked weights, one step count per network.

    Only the networks in ``active`` move; the others keep their weights and moments.
    """

    def __init__(self, params: dict, n_networks: int, lr: float = 0.01, betas=(0.9, 0.999), eps: float = 1e-8):
        self.params, self.lr, self.betas, self.eps = params, lr, betas, eps
        self.m = {k: torch.zeros_like(p) for k, p in params.items()}
        self.v = {k: torch.zeros_like(p) for k, p in params.items()}
        self.t = np.zeros(n_networks, dtype=np.int64)

    @torch.no_grad()
    def step(self, active: torch.Tensor, grads: dict) -> None:
        b1, b2 = self.betas
        self.t[active.cpu().numpy()] += 1
        t = torch.as_tensor(self.t[active.cpu().numpy()], dtype=torch.float64)
        bc1 = (1 - b1 ** t).to(torch.float32)
        bc2_sqrt = torch.sqrt(1 - b2 ** t).to(torch.float32)
        for k, p in self.params.items():
            g = grads[k]
            shape = (-1,) + (1,) * (p.dim() - 1)
            m = self.m[k][active].mul_(b1).add_(g, alpha=1 - b1)
            v = self.v[k][active].mul_(b2).addcmul_(g, g, value=1 - b2)
            denom = (v.sqrt() / bc2_sqrt.to(p.device).view(shape)).add_(self.eps)
            p[active] = p[active] - (self.lr / bc1.to(p.device).view(shape)) * m / denom
            self.m[k][active] = m
            self.v[k][active] = v


def stack_networks(nets: list[SeqNet], n_in: int, n_out: int, device) -> dict:
    """Each network's weights, transposed for ``x @ W`` and zero-padded to common sizes
    (a zero input column and an unused output unit get zero gradients and never move)."""
    K, H = len(nets), nets[0].lstm.hidden_size
    P = {"w_init": torch.zeros(K, n_in, H), "b_init": torch.zeros(K, 1, H),
         "w_ih": torch.zeros(K, n_in, 4 * H), "b_ih": torch.zeros(K, 1, 4 * H), "b_hh": torch.zeros(K, 1, 4 * H),
         "w_hh": torch.zeros(K, H, 4 * H), "w_out": torch.zeros(K, H, n_out), "b_out": torch.zeros(K, 1, n_out)}
    with torch.no_grad():
        for k, net in enumerate(nets):
            a, o = net.init.in_features, net.out.out_features
            P["w_init"][k, :a] = net.init.weight.T
            P["b_init"][k, 0] = net.init.bias
            P["w_ih"][k, :a] = net.lstm.weight_ih_l0.T
            P["b_ih"][k, 0] = net.lstm.bias_ih_l0
            P["b_hh"][k, 0] = net.lstm.bias_hh_l0
            P["w_hh"][k] = net.lstm.weight_hh_l0.T
            P["w_out"][k, :, :o] = net.out.weight.T
            P["b_out"][k, 0, :o] = net.out.bias
    return {k: v.to(device) for k, v in P.items()}


def unstack_network(P: dict, k: int, n_in: int, n_out: int, hidden: int) -> SeqNet:
    net = SeqNet(n_in, n_out, hidden)
    with torch.no_grad():
        net.init.weight.copy_(P["w_init"][k, :n_in].T)
        net.init.bias.copy_(P["b_init"][k, 0])
        net.lstm.weight_ih_l0.copy_(P["w_ih"][k, :n_in].T)
        net.lstm.bias_ih_l0.copy_(P["b_ih"][k, 0])
        net.lstm.bias_hh_l0.copy_(P["b_hh"][k, 0])
        net.lstm.weight_hh_l0.copy_(P["w_hh"][k].T)
        net.out.weight.copy_(P["w_out"][k, :, :n_out].T)
        net.out.bias.copy_(P["b_out"][k, 0, :n_out])
    return net.cpu()


def stacked_forward(P: dict, x: torch.Tensor) -> torch.Tensor:
    """The stacked networks on their inputs: x (K, n, T, n_in) -> (K, n, T, n_out).

    The paper's initial state (``c_0 = fc(x_1)``, ``h_0 = tanh(c_0)``), then the LSTM cell
    in ``nn.LSTM``'s gate order (i, f, g, o) and the output layer.
    """
    K, n, T, n_in = x.shape
    H = P["w_hh"].shape[1]
    c = torch.baddbmm(P["b_init"], x[:, :, 0], P["w_init"])
    h = torch.tanh(c)
    gx = torch.baddbmm(P["b_ih"] + P["b_hh"], x.reshape(K, n * T, n_in), P["w_ih"]).reshape(K, n, T, 4 * H)
    hs = []
    # unbind: one backward for all steps' slices (indexing gx[:, :, t] would allocate a
    # zero gradient of gx's full size at every step)
    for g_t in gx.unbind(2):
        g = torch.baddbmm(g_t, h, P["w_hh"])
        s = torch.sigmoid(g)
        i, f, o = s[..., :H], s[..., H:2 * H], s[..., 3 * H:]
        c = torch.addcmul(f * c, i, torch.tanh(g[..., 2 * H:3 * H]))
        h = o * torch.tanh(c)
        hs.append(h)
    hs = torch.stack(hs, 2)
    return torch.baddbmm(P["b_out"], hs.reshape(K, n * T, H), P["w_out"]).reshape(K, n, T, -1)
