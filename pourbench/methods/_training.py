"""Training the paper's small LSTMs: one at a time, or many together in one recurrence.

:func:`train_networks` trains a list of :class:`NetworkTask` with one of three kernels:

* a task's ``kernel="compiled"``: :mod:`._lstm_kernel` (numba, the CPU), one network after
  another; the same bits on every CPU, and faster than ``nn.LSTM`` there (what ``lstm``'s
  ``vel`` and ``stp`` train with on the CPU);
* ``batched=False``: each network is a ``torch.nn.LSTM`` (its fused C++ loop) with
  ``torch.optim.Adam``, one after another (``frc``, and ``lstm`` on CUDA).  On a CPU at
  hidden size 16 and ~1000 trials a step is already compute-bound (``nn.LSTM``'s time
  grows linearly with the hidden size from 16 up, ``benchmarks/bench_training.py``), so
  stacking networks has no overhead to amortise.
* ``batched=True`` (the default on CUDA): the networks of all tasks in one recurrence,
  described below.  On a GPU the per-step work of one small network is far too little to
  fill the device, and stacking K networks issues the same number of kernels for K times
  the work.

**The schedule** (``schedule``): ``"full"`` takes one Adam step per epoch on the full
batch, computed bucket by bucket (trials sorted by length and cut into groups, each
padded only to its own longest trial; the loss is weighted so that loss and gradient
equal the padded full batch's); ``"buckets"`` takes one step per bucket (a minibatch of
trials of similar length), the buckets in an order fixed by the epoch number, so that a
network's schedule never depends on which others are trained beside it; ``"minibatch"``
is ``"buckets"`` with buckets of about a task's ``batch_trials`` trials (default
:data:`~._presets.MINIBATCH_TRIALS`) and gradients clipped to norm 1 (trained one network
at a time).  A task with a
``target_loss`` stops after the first epoch whose mean loss is at most it (and, with a
``confirm_loss``, whose final weights' loss over every trial is at most that: an epoch's
mean is taken while the weights still move).

The three networks of several seeds (``vel``, ``stp``, ``frc`` x seeds) see the same
training trials, so they can share one pass over time: their weights are stacked along a
leading "network" axis and every step is one batched matrix product (``baddbmm``) and a
few element-wise operations for all of them.  At hidden size 16 the per-step work of one
network is far too small for the CPU (or a GPU); what costs is the number of operations
issued, and stacking K networks issues the same number for K times the work.

**Why not ``torch.nn.LSTM`` or ``torch.func.vmap``.**  ``nn.LSTM`` has one weight set
per module, and its fused kernels have no batching rule for ``vmap``; a block-diagonal
LSTM of hidden size 16 K costs K^2 the work.

**Same result alone or together** (``batched=True``).  Every operation acts on each network's slice on its
own (batched products, element-wise functions, reductions over a slice's own axes); the
loss is a sum of per-network losses, so a network's gradient is its own loss's; and
:class:`MaskedAdam` is element-wise with a step count per network.  A network that has
done its epochs leaves the batch (its weights stop changing and its trials stop being
computed).  So a network trained beside others ends with the same weights, bit for bit,
as when trained alone (``tests/test_ensemble.py``).  Each network starts from the
initialisation ``SeqNet`` gives it under its own seed, as when trained by itself.

**The two kernels agree**: same loss, buckets, schedule, Adam and initial weights; the
batched LSTM cell is written out (gates in ``nn.LSTM``'s order i, f, g, o, both of its
biases), so the weights follow the per-network kernel's up to floating-point rounding.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from ._networks import SeqNet, TrainingLog
from ._lstm_kernel import KernelNet, KernelTrainer
from ._stacked import MaskedAdam, stack_networks, stacked_forward, unstack_network
from ._presets import LEARNING_RATES, MINIBATCH_TRIALS


@dataclass
class NetworkTask:
    """One network to train: its inputs, targets, loss and schedule.

    x : (n, T, n_in) standardised inputs; y : (n, T) targets (classes 0/1 for
    ``"classification"``); lengths : (n,) valid steps of each trial for the loss.
    """

    key: str
    x: np.ndarray
    y: np.ndarray
    lengths: np.ndarray
    kind: str
    n_out: int
    epochs: int
    seed: int
    checkpoints: tuple = ()  # epochs after which a copy of the network is kept
    target_loss: float | None = None  # stop once an epoch's mean loss is at most this ...
    confirm_loss: float | None = None  # ... and its final weights' loss over all trials at most this
    init: SeqNet | None = None  # start from these weights instead of SeqNet's under ``seed``
    # this network's own trials per Adam step and learning rate (None: the call's); one network at a time
    batch_trials: int | None = None
    lr: float | None = None
    # "torch" (nn.LSTM and torch's Adam) or "compiled" (._lstm_kernel, on the CPU: the same bits on every CPU)
    kernel: str = "torch"


def length_buckets(lengths: np.ndarray, n_buckets: int) -> list[np.ndarray]:
    """Trial indices sorted by length and cut into ``n_buckets`` groups of similar length."""
    order = np.argsort(lengths, kind="stable")
    return [b for b in np.array_split(order, max(1, min(n_buckets, lengths.size))) if b.size]


def default_buckets(n: int) -> int:
    """One bucket per 100 trials, at most 8 (each bucket costs one pass over its steps)."""
    return int(np.clip(n // 100, 1, 8))


def bucket_order(epoch: int, n_buckets: int) -> np.ndarray:
    """The order of the buckets in ``epoch`` under the ``"buckets"`` schedule."""
    return np.random.default_rng([epoch, 7919]).permutation(n_buckets)


def bucket_loss(out, y, mask, kind: str, scale: float):
    """One network's loss on one bucket: out (nb, Tb, n_out), y and mask (nb, Tb).

    Regression: the sum over trials of each trial's mean squared error over its valid
    steps, divided by ``scale`` (the number of trials it is averaged over); classification:
    the cross-entropy summed over valid steps, divided by ``scale`` (the number of steps).
    The paper sums over steps and trials; a mean has the same minimiser and keeps Adam's
    step independent of the data's size.
    """
    if kind == "regression":
        err = (out[..., 0] - y) ** 2
        return ((err * mask).sum(1) / mask.sum(1).clamp(min=1)).sum() / scale
    logp = torch.log_softmax(out, dim=-1)
    nll = -logp.gather(-1, y[..., None].long())[..., 0]
    return (nll * mask).sum() / scale


def _loss_scale(kind: str, lengths: np.ndarray) -> float:
    return float(lengths.size) if kind == "regression" else float(np.maximum(lengths, 0).sum()) or 1.0


def _bucket_scale(kind: str, lengths: np.ndarray, bucket: np.ndarray, schedule: str) -> float:
    """What a bucket's loss is divided by: the full batch's scale under ``"full"`` (its buckets
    add up to the full batch's loss), else the bucket's own."""
    return _loss_scale(kind, lengths if schedule == "full" else lengths[bucket])


def _epoch_divisor(schedule: str, n_groups: int) -> int:
    """What a step's loss is divided by in the epoch's loss: the number of buckets (the epoch's
    loss is the mean over its steps, one per bucket), or 1 for the full batch."""
    return 1 if schedule == "full" else n_groups


def _check_tasks(tasks):
    n, T = np.shape(tasks[0].x)[:2]
    for t in tasks:
        if np.shape(t.x)[:2] != (n, T) or np.shape(t.y)[:2] != (n, T) or np.shape(t.lengths) != (n,):
            raise ValueError(f"task {t.key!r}: every task must be over the same {n} trials of {T} steps")
        if t.kind not in ("regression", "classification"):
            raise ValueError(f"task {t.key!r}: unknown kind {t.kind!r}")
        if t.kernel not in ("torch", "compiled"):
            raise ValueError(f"task {t.key!r}: unknown kernel {t.kernel!r} (torch or compiled)")
    return n, T


def _steps(schedule: str, epoch: int, n_groups: int) -> list[list[int]]:
    """The buckets of each Adam step of ``epoch``."""
    if schedule == "full":
        return [list(range(n_groups))]
    if schedule in ("buckets", "minibatch"):
        return [[int(g)] for g in bucket_order(epoch, n_groups)]
    raise ValueError(f"unknown schedule {schedule!r} (full, buckets or minibatch)")


def train_networks(tasks: list[NetworkTask], hidden: int = 16, lr: float | None = None, schedule: str = "full",
                   buckets: int | None = None, device: str = "cpu", batched: bool | None = None,
                   progress: bool = True, desc: str = "lstm"):
    """Train every task's network (see the module docstring).

    All tasks must be over the same trials (the same ``n`` and ``T``).  ``lr``: default
    the schedule's (:data:`~._presets.LEARNING_RATES`).  ``buckets``: default
    :func:`default_buckets` (``"minibatch"``: one per task's ``batch_trials``, default
    :data:`~._presets.MINIBATCH_TRIALS`).  A task's own ``lr`` and ``batch_trials`` win over
    the call's defaults.  ``batched``: default True on CUDA, False on the CPU;
    ``"minibatch"``, target losses and a task's own ``lr``/``batch_trials`` always train one
    network at a time.

    Returns, per task, ``(net, log, snapshots)``: the trained :class:`SeqNet` (on the
    CPU), its :class:`TrainingLog` (loss per epoch; ``seconds`` is the training's wall
    time, shared by the networks trained together) and ``{epoch: SeqNet}`` for the task's
    ``checkpoints``.
    """
    if not tasks:
        return []
    n, T = _check_tasks(tasks)
    if lr is None:
        lr = LEARNING_RATES[schedule] if schedule in LEARNING_RATES else 0.01
    if batched is None:
        batched = str(device).startswith("cuda")
    if schedule == "minibatch" or any(t.target_loss is not None or t.lr is not None or t.batch_trials is not None
                                      or t.kernel != "torch" for t in tasks):
        batched = False
    # by the trials' longest length over the tasks (vel's T_i - 1 and stp's T_i order them alike)
    longest = np.stack([np.asarray(t.lengths) for t in tasks]).max(0)

    def groups_of(task):
        if buckets is not None:
            return length_buckets(longest, buckets)
        if schedule == "minibatch":
            return length_buckets(longest, max(1, n // (task.batch_trials or MINIBATCH_TRIALS)))
        return length_buckets(longest, default_buckets(n))

    if batched:
        return _train_batched(tasks, groups_of(tasks[0]), hidden, lr, schedule, device, progress, desc)
    return _train_one_by_one(tasks, groups_of, hidden, lr, schedule, device, progress, desc)


def _init_net(task, hidden):
    torch.manual_seed(task.seed)
    net = SeqNet(np.shape(task.x)[2], task.n_out, hidden)
    if task.init is not None:
        net.load_state_dict(task.init.state_dict())
    return net


def _train_one_by_one(tasks, groups_of, hidden, lr, schedule, device, progress, desc):
    from tqdm.auto import tqdm

    results = []
    for task in tasks:
        t0 = time.perf_counter()
        engine_type = _CompiledEngine if task.kernel == "compiled" else _TorchEngine
        engine = engine_type(_init_net(task, hidden), task, groups_of(task), schedule, device,
                             task.lr if task.lr is not None else lr)
        losses, snaps = [], {}
        bar = tqdm(range(task.epochs), desc=f"{desc} {task.key}", disable=not progress, leave=False, mininterval=0.5)
        for epoch in bar:
            total = engine.epoch(_steps(schedule, epoch, engine.n_groups))
            losses.append(total)
            if epoch + 1 in task.checkpoints:
                snaps[epoch + 1] = engine.snapshot()
            bar.set_postfix(loss=f"{total:.4g}", refresh=False)
            if task.target_loss is not None and total <= task.target_loss:
                if task.confirm_loss is None or engine.loss_over_all() <= task.confirm_loss:
                    break
        results.append((engine.final(), TrainingLog(losses, time.perf_counter() - t0), snaps))
    return results


class _TorchEngine:
    """One network's epochs with ``torch.nn.LSTM`` and ``torch.optim.Adam`` (each bucket
    padded to its own longest trial)."""

    def __init__(self, net, task, groups, schedule, device, lr):
        self.net, self.task, self.schedule, self.hidden = net.to(device), task, schedule, net.lstm.hidden_size
        self.opt = torch.optim.Adam(self.net.parameters(), lr=lr)
        L = self.lengths = np.asarray(task.lengths)
        x = torch.as_tensor(np.asarray(task.x), dtype=torch.float32)
        y = torch.as_tensor(np.asarray(task.y), dtype=torch.float32)
        self.data = []
        for b in groups:
            Tb = min(max(int(L[b].max()), 1), x.shape[1])
            idx = torch.as_tensor(b)
            mask = (torch.arange(Tb)[None, :] < torch.as_tensor(L[b])[:, None]).float()
            self.data.append((x[idx, :Tb].to(device), y[idx, :Tb].to(device), mask.to(device),
                              _bucket_scale(task.kind, L, b, schedule)))
        self.n_groups = len(self.data)

    def epoch(self, steps) -> float:
        total = 0.0
        for step in steps:
            self.opt.zero_grad()
            for g in step:
                xb, yb, mb, scale = self.data[g]
                part = bucket_loss(self.net(xb), yb, mb, self.task.kind, scale)
                part.backward()
                total += float(part.detach()) / _epoch_divisor(self.schedule, self.n_groups)
            if self.schedule == "minibatch":
                torch.nn.utils.clip_grad_norm_(self.net.parameters(), 1.0)
            self.opt.step()
        return total

    @torch.no_grad()
    def loss_over_all(self) -> float:
        """The task's loss of the network as it is, over every trial (the full batch's scale)."""
        scale = _loss_scale(self.task.kind, self.lengths)
        return float(sum(bucket_loss(self.net(xb), yb, mb, self.task.kind, scale) for xb, yb, mb, _ in self.data))

    def snapshot(self):
        return _copy_net(self.net, self.task, self.hidden)

    def final(self):
        return self.net.cpu()


class _CompiledEngine:
    """The same epochs with the compiled kernel (:mod:`._lstm_kernel`): the same buckets make
    the same Adam steps with the same clipping; each trial runs only its own length."""

    def __init__(self, net, task, groups, schedule, device, lr):
        if str(device) != "cpu":
            raise ValueError(f"task {task.key!r}: the compiled kernel runs on the CPU, not on {device!r}")
        self.task, self.schedule, self.groups, self.n_groups = task, schedule, groups, len(groups)
        self.kernel_net = KernelNet.from_seqnet(net)
        self.trainer = KernelTrainer(self.kernel_net, lr, max_norm=1.0 if schedule == "minibatch" else None)
        self.x = np.ascontiguousarray(task.x, np.float32)
        self.y = np.ascontiguousarray(task.y, np.float32)
        self.lengths = np.asarray(task.lengths, np.int64)
        self.classification = task.kind == "classification"
        self.scales = [_bucket_scale(task.kind, self.lengths, b, schedule) for b in groups]

    def epoch(self, steps) -> float:
        total = 0.0
        for step in steps:
            grad = None
            for g in step:
                part, grad = self.trainer.loss_and_gradient(self.x, self.y, self.lengths, self.groups[g],
                                                            self.classification, self.scales[g], grad)
                total += part / _epoch_divisor(self.schedule, self.n_groups)
            self.trainer.step(grad)
        return total

    def loss_over_all(self) -> float:
        return self.kernel_net.loss(self.x, self.y, self.lengths, self.classification,
                                    _loss_scale(self.task.kind, self.lengths))

    def snapshot(self):
        return self.kernel_net.to_seqnet()

    final = snapshot


def _copy_net(net, task, hidden):
    copy = _init_net(task, hidden)
    copy.load_state_dict({k: v.detach().cpu().clone() for k, v in net.state_dict().items()})
    return copy


def _train_batched(tasks, groups, hidden, lr, schedule, device, progress, desc):
    from tqdm.auto import tqdm

    K, n, T = len(tasks), *np.shape(tasks[0].x)[:2]
    n_in = max(np.shape(t.x)[2] for t in tasks)
    n_out = max(t.n_out for t in tasks)
    P = stack_networks([_init_net(t, hidden) for t in tasks], n_in, n_out, device)
    X = torch.zeros(K, n, T, n_in)
    for k, t in enumerate(tasks):
        X[k, :, :, : np.shape(t.x)[2]] = torch.as_tensor(np.asarray(t.x), dtype=torch.float32)
    Y = torch.tensor(np.stack([np.asarray(t.y, dtype=np.float32) for t in tasks]))
    Lk = np.stack([np.asarray(t.lengths) for t in tasks])
    kinds = [t.kind for t in tasks]
    scales = [[_bucket_scale(t.kind, Lk[k], b, schedule) for b in groups] for k, t in enumerate(tasks)]
    epochs = np.array([t.epochs for t in tasks])
    opt = MaskedAdam(P, K, lr=lr)
    losses = [[] for _ in tasks]
    snapshots = [dict() for _ in tasks]
    t0 = time.perf_counter()
    cache_key, cache = None, None
    bar = tqdm(range(int(epochs.max(initial=0))), desc=desc, disable=not progress, leave=False, mininterval=0.5)
    for epoch in bar:
        act = np.flatnonzero(epochs > epoch)
        if cache_key != tuple(act):  # the batch changes only when networks finish
            a = torch.as_tensor(act)
            cache = []
            for b in groups:
                Tb = min(max(int(Lk[:, b].max()), 1), T)
                mask = (torch.arange(Tb)[None, None, :] < torch.as_tensor(Lk[act][:, b])[:, :, None]).float()
                cache.append((X[a][:, b, :Tb].to(device), Y[a][:, b, :Tb].to(device), mask.to(device)))
            cache_key = tuple(act)
        a_dev = torch.as_tensor(act, device=device)
        total = np.zeros(len(act))
        for step in _steps(schedule, epoch, len(cache)):
            leaves = {k: p[a_dev].detach().requires_grad_() for k, p in P.items()}
            for g in step:
                xb, yb, mb = cache[g]
                out = stacked_forward(leaves, xb)
                parts = torch.stack([bucket_loss(out[j], yb[j], mb[j], kinds[i], scales[i][g])
                                     for j, i in enumerate(act)])
                parts.sum().backward()
                total += parts.detach().cpu().numpy() / (len(cache) if schedule == "buckets" else 1)
            opt.step(a_dev, {k: v.grad for k, v in leaves.items()})
        for j, i in enumerate(act):
            losses[i].append(float(total[j]))
            if epoch + 1 in tasks[i].checkpoints:
                snapshots[i][epoch + 1] = unstack_network(P, i, np.shape(tasks[i].x)[2], tasks[i].n_out, hidden)
        bar.set_postfix(loss=f"{float(total.sum()):.4g}", refresh=False)
    seconds = time.perf_counter() - t0
    return [(unstack_network(P, k, np.shape(t.x)[2], t.n_out, hidden), TrainingLog(losses[k], seconds), snapshots[k])
            for k, t in enumerate(tasks)]


def train_network(net: SeqNet, x, y, lengths, kind: str, epochs: int, seed: int, lr: float | None = None,
                  desc: str = "", progress: bool = True, buckets: int | None = None,
                  schedule: str = "full") -> TrainingLog:
    """Train ``net`` in place on ``(x, y)`` (one task of :func:`train_networks`); returns its log.

    x : (n, T, n_in); y : (n, T); lengths : (n,) valid steps of each trial for the loss.
    """
    task = NetworkTask("net", np.asarray(x), np.asarray(y), np.asarray(lengths), kind, net.out.out_features,
                       epochs, seed, init=net)
    trained, log, _ = train_networks([task], net.lstm.hidden_size, lr, schedule, buckets, progress=progress,
                                     desc=desc or "lstm")[0]
    net.load_state_dict(trained.state_dict())
    return log
