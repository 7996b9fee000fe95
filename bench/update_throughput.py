"""MADDPG update throughput: the batched learner against a naive per-agent loop.

What it measures, on this machine, in one run:

1. The wall time of one full MADDPG update (every critic and every actor, eqs. 3-5) for
   N=5 agents on task ``paper`` (observations zero-padded to the aux size 54, centralized
   critics over all observations and actions, ``MaddpgConfig``'s default,
   critic input 5*54 + 5*2 = 280), two ways:

   - *batched*: :meth:`rruav_bench.algos.maddpg.Maddpg.train_step`, whose actors and
     critics are :class:`~rruav_bench.algos.networks.BatchedMLP` (weights stacked along
     an agent axis, one ``torch.baddbmm`` per layer for all agents);
   - *loop*: :class:`LoopMaddpg` below, the reference a naive implementation would
     write: N separate ``nn.Sequential`` actors, critics and target networks (copied
     from the batched learner's, so the same sizes and the same starting weights), a
     Python loop over agents, one Adam and one ``clip_grad_norm_`` per network, and
     the same targets, losses, ordering and Polyak update as ``train_step``.

   Both sample their minibatch from the same replay buffer (``Maddpg.buffer``), filled
   directly with seeded random transitions (no simulation), and both timings include
   that sampling. Two sizes: ``paper`` (hidden 256-512-256-64, batch 1256, the paper's
   Table I; linear actor output and lr 0.01 as in ``baselines/dmaddpg.yaml``) and
   ``small`` (hidden 64-64, batch 256). Before timing, one update of each is run on
   the same minibatch and the losses and the clipped gradients are compared, so the two
   really compute the same thing.

2. The machine's float32 matmul throughput (``torch.mm`` 2048x2048 @ 2048x2048,
   2*2048^3 FLOP), and each update's achieved GFLOP/s and fraction of that peak. The
   FLOPs of an update are counted analytically: 2*in*out per sample per linear layer
   for a forward pass, times 3 for a forward and backward pass, summed over every
   network an update touches: the target actors and target critics (forward only, no
   grad), the critics (forward + backward, critic loss) and the actors and critics
   again (forward + backward, actor loss through Q_i). Biases, activations, losses,
   Adam, clipping and Polyak are not counted; neither is that autograd skips the input
   gradient of a first layer whose input needs none (the counted FLOPs are the same
   for both implementations, so the ratios are unaffected).

3. The loop/batched speed-up and the goals: at small sizes the batched update is at
   least 2.5x faster than the loop; at paper sizes it reaches at least 60 % of the
   matmul peak. Each is marked met or missed, at each thread count, judged on the
   medians; the same ratios from each case's fastest round are shown beside them.

4. When the CPU has AMX (``amx_bf16`` in ``/proc/cpuinfo``), the batched update again
   under ``torch.autocast("cpu", dtype=torch.bfloat16)`` and its speed-up; otherwise
   that it is skipped.

How: everything runs at ``torch.set_num_threads(1)`` and at the core count. Per thread
count every case is warmed up (the first updates allocate Adam's state), then
calibrated to a number of back-to-back calls that lasts ``--sample-seconds``; then
``--rounds`` rounds are timed with ``time.perf_counter``, each round timing the matmul
and every case once, interleaved, so that the load of other jobs on a shared machine
hits all of them alike. The median over the rounds is reported, with the half
interquartile range relative to it (``±``). The load average (``os.getloadavg``) is
printed before and after: it distorts the absolute numbers; the ratios measured in one
run are what count. ``--profile`` adds a ``torch.profiler`` breakdown of the batched
update at each size (one thread), grouped by kind of operator.

Usage::

    python bench/update_throughput.py [--quick] [--profile] [--out FILE.md]
"""

from __future__ import annotations

import argparse
import copy
import itertools
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from benchlib import Report, Samples, cpu_flags, load_average, usable_cores, verdict  # bench/ is on sys.path
from stable_baselines3.common.utils import polyak_update
from torch import nn

from rruav_bench.algos.buffers import MultiAgentReplayBuffer
from rruav_bench.algos.maddpg import Maddpg, MaddpgConfig
from rruav_bench.algos.networks import BatchedMLP
from rruav_bench.sim import task_config

TASK = "paper"
N_MODULES = 5
BUFFER_FILL = 20_000
"""Random transitions put into the replay buffer (the minibatches are drawn from them)."""
FILL_CHUNK = 1_000
MATMUL_N = 2048
SMALL_SPEEDUP_GOAL = 2.5
"""Goal: at small sizes, loop time / batched time >= this."""
PEAK_FRACTION_GOAL = 0.60
"""Goal: at paper sizes, batched GFLOP/s >= this fraction of the matmul GFLOP/s."""
WARMUP_CALLS = 3
SEED = 0


@dataclass(frozen=True)
class Size:
    """One network/minibatch size and the learner settings that go with it."""

    name: str
    hidden: tuple[int, ...]
    batch: int
    actor_output: Literal["tanh", "none"] = "tanh"
    lr: float = 1e-3

    def config(self) -> MaddpgConfig:
        return MaddpgConfig(
            hidden=self.hidden, batch_size=self.batch, actor_output=self.actor_output,
            lr_actor=self.lr, lr_critic=self.lr, buffer_size=BUFFER_FILL, learning_starts=0,
            num_envs=1, torch_threads=0,
        )


SIZES: tuple[Size, ...] = (
    Size("paper", (256, 512, 256, 64), 1256, actor_output="none", lr=0.01),
    Size("small", (64, 64), 256),
)


# ----------------------------------------------------------------------------------
# the learners
# ----------------------------------------------------------------------------------
def fill_buffer(buffer: MultiAgentReplayBuffer, n_agents: int, obs_dim: int, leader_dim: int,
                count: int, seed: int) -> None:
    """Add ``count`` seeded random transitions to ``buffer`` with ``buffer.add``."""
    rng = np.random.default_rng([seed, 7])
    for start in range(0, count, FILL_CHUNK):
        e = min(FILL_CHUNK, count - start)
        obs = rng.standard_normal((e, n_agents, obs_dim), dtype=np.float32)
        next_obs = rng.standard_normal((e, n_agents, obs_dim), dtype=np.float32)
        obs[:, 0, leader_dim:] = 0.0  # the leader's observation is zero-padded, as in Maddpg.pad
        next_obs[:, 0, leader_dim:] = 0.0
        actions = rng.uniform(-1.0, 1.0, (e, n_agents, 2))
        rewards = rng.standard_normal((e, n_agents))
        terminated = (rng.random(e) < 0.01).astype(np.float32)
        buffer.add(obs, actions, rewards, next_obs, terminated)


def make_batched(size: Size, seed: int = SEED) -> Maddpg:
    """A :class:`Maddpg` of ``size`` whose buffer holds :data:`BUFFER_FILL` random transitions."""
    model = Maddpg(size.config(), task_config(TASK, n_modules=N_MODULES), TASK, seed=seed)
    leader_dim = model.sim.obs_layout.leader_dim
    fill_buffer(model.buffer, model.n_agents, model.obs_dim, leader_dim, BUFFER_FILL, seed)
    return model


class LoopMaddpg:
    """The naive reference: N separate ``nn.Sequential`` actors and critics, a Python loop.

    It mirrors :meth:`Maddpg.train_step` step by step (targets with the target nets, the
    per-agent critic MSE, the actor loss through Q_i with agent i's action replaced by
    its actor's, per-agent Adam and gradient clipping, Polyak), with plain ``nn.Linear``
    layers and one optimizer per network. The networks start as copies of ``model``'s
    (``BatchedMLP.agent_module``) and minibatches come from ``model.buffer``.
    """

    def __init__(self, model: Maddpg) -> None:
        cfg, n = model.cfg, model.n_agents
        self.cfg, self.n_agents, self.buffer, self.device = cfg, n, model.buffer, model.device

        def copies(net: BatchedMLP) -> list[nn.Sequential]:
            return [net.agent_module(i).to(model.device) for i in range(n)]

        self.actors, self.critics = copies(model.actor), copies(model.critic)
        self.actor_targets, self.critic_targets = copies(model.actor_target), copies(model.critic_target)
        for net in (*self.actor_targets, *self.critic_targets):
            net.requires_grad_(False)
        self.actor_opts = [torch.optim.Adam(a.parameters(), lr=cfg.lr_actor) for a in self.actors]
        self.critic_opts = [torch.optim.Adam(c.parameters(), lr=cfg.lr_critic) for c in self.critics]

    def train_step(self) -> dict[str, float]:
        """One gradient update of every critic and actor, agent by agent."""
        cfg, n = self.cfg, self.n_agents
        obs, act, rew, next_obs, term, discount = self.buffer.sample(cfg.batch_size, self.device)
        b = obs.shape[0]
        obs_flat = obs.reshape(b, -1)

        # targets y_i = r_i + γ (1 − done) Q'_i(x', μ'_1(o'_1)..μ'_N(o'_N))
        with torch.no_grad():
            next_act = torch.stack([self.actor_targets[j](next_obs[:, j]) for j in range(n)], dim=1)
            x_next = torch.cat([next_obs.reshape(b, -1), next_act.reshape(b, -1)], dim=1)
            not_done = (discount * (1.0 - term))[:, None]  # γ^m (1 − done), m = 1 without n_step
            ys = [rew[:, i : i + 1] + not_done * self.critic_targets[i](x_next) for i in range(n)]

        # critics: per-agent MSE, Adam, clipping
        x = torch.cat([obs_flat, act.reshape(b, -1)], dim=1)
        critic_loss = 0.0
        for i in range(n):
            loss = ((self.critics[i](x) - ys[i]) ** 2).mean()
            self.critic_opts[i].zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(self.critics[i].parameters(), cfg.max_grad_norm)
            self.critic_opts[i].step()
            critic_loss += loss.item()

        # actors: actor i ascends Q_i(x, a_1..μ_i(o_i)..a_N)
        actor_loss = 0.0
        for i in range(n):
            mu = self.actors[i](obs[:, i])
            joint = torch.cat([act[:, :i], mu[:, None], act[:, i + 1 :]], dim=1)
            self.critics[i].requires_grad_(False)  # as train_step: the critic is fixed here
            loss = -self.critics[i](torch.cat([obs_flat, joint.reshape(b, -1)], dim=1)).mean()
            self.actor_opts[i].zero_grad(set_to_none=True)
            loss.backward()
            self.critics[i].requires_grad_(True)
            nn.utils.clip_grad_norm_(self.actors[i].parameters(), cfg.max_grad_norm)
            self.actor_opts[i].step()
            actor_loss += loss.item()

        # soft target updates (eq. 5)
        with torch.no_grad():
            for i in range(n):
                polyak_update(self.critics[i].parameters(), self.critic_targets[i].parameters(), cfg.tau)
                polyak_update(self.actors[i].parameters(), self.actor_targets[i].parameters(), cfg.tau)
        return {"train/critic_loss": critic_loss / n, "train/actor_loss": actor_loss / n}


def check_reference(model: Maddpg, loop: LoopMaddpg) -> tuple[float, float]:
    """One update of each on the same minibatch; returns the largest relative difference
    of the losses and of the gradients the optimizers stepped with (after clipping; per
    network, relative to that network's largest gradient component)."""
    state = copy.deepcopy(model.buffer.rng.bit_generator.state)
    ref = loop.train_step()
    model.buffer.rng.bit_generator.state = state
    got = model.train_step()
    loss_diff = max(abs(got[k] - ref[k]) / max(abs(ref[k]), 1e-12) for k in ref)
    grad_diff = 0.0
    for batched, nets in ((model.actor, loop.actors), (model.critic, loop.critics)):
        for i, net in enumerate(nets):
            linears = [m for m in net if isinstance(m, nn.Linear)]
            diff = scale = 0.0
            for (w_grad, b_grad), lin in zip(batched.layer_grads(), linears, strict=True):
                for got_g, ref_g in ((w_grad[i].T, lin.weight.grad), (b_grad[i, 0], lin.bias.grad)):
                    diff = max(diff, float((got_g - ref_g).abs().max()))
                    scale = max(scale, float(ref_g.abs().max()))
            grad_diff = max(grad_diff, diff / max(scale, 1e-30))
    return loss_diff, grad_diff


# ----------------------------------------------------------------------------------
# FLOPs
# ----------------------------------------------------------------------------------
def linear_macs(sizes: Sequence[int]) -> int:
    """Multiply-adds per sample of an MLP with these layer sizes (in, hidden..., out)."""
    return sum(a * b for a, b in itertools.pairwise(sizes))


def update_flops(n_agents: int, batch: int, obs_dim: int, critic_in: int, hidden: Sequence[int]) -> float:
    """Analytic FLOPs of one MADDPG update (see the module docstring)."""
    actor = 2 * linear_macs([obs_dim, *hidden, 2])
    critic = 2 * linear_macs([critic_in, *hidden, 1])
    per_sample = (
        actor + critic  # target actors and target critics: forward only
        + 3 * critic  # critic loss: forward + backward
        + 3 * actor + 3 * critic  # actor loss through Q_i: forward + backward of both
    )
    return float(n_agents * batch * per_sample)


def critic_in_dim(model: Maddpg) -> int:
    return int(model.critic.weights[0].shape[1])


# ----------------------------------------------------------------------------------
# timing
# ----------------------------------------------------------------------------------
@dataclass
class Case:
    """Something timed: ``fn`` is one call (one update, one matmul) of ``flops`` FLOPs."""

    name: str
    fn: Callable[[], object]
    flops: float
    calls: int = 1
    samples: Samples = field(default_factory=Samples)
    """Seconds per call, one per round."""

    def calibrate(self, sample_seconds: float) -> None:
        t0 = time.perf_counter()
        self.fn()
        once = time.perf_counter() - t0
        self.calls = max(1, round(sample_seconds / max(once, 1e-9)))

    def sample(self) -> None:
        t0 = time.perf_counter()
        for _ in range(self.calls):
            self.fn()
        self.samples.add((time.perf_counter() - t0) / self.calls)

    @property
    def seconds(self) -> float:
        return self.samples.median

    @property
    def spread(self) -> float:
        """Half the interquartile range, relative to the median."""
        return self.samples.half_iqr

    @property
    def best(self) -> float:
        """Seconds per call of the fastest round."""
        return self.samples.best

    @property
    def gflops(self) -> float:
        return self.flops / self.seconds / 1e9


def matmul_case() -> Case:
    gen = torch.Generator().manual_seed(SEED)
    a = torch.randn(MATMUL_N, MATMUL_N, generator=gen)
    b = torch.randn(MATMUL_N, MATMUL_N, generator=gen)
    out = torch.empty(MATMUL_N, MATMUL_N)
    return Case("matmul", lambda: torch.mm(a, b, out=out), 2.0 * MATMUL_N**3)


def run_rounds(cases: Sequence[Case], rounds: int, sample_seconds: float, warmup: int = WARMUP_CALLS) -> None:
    """Warm up, calibrate, then time every case once per round, interleaved."""
    for case in cases:
        for _ in range(warmup):
            case.fn()
        case.calibrate(sample_seconds)
    for _ in range(rounds):
        for case in cases:
            case.sample()


def autocast_step(model: Maddpg) -> Callable[[], object]:
    def step() -> object:
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return model.train_step()

    return step


# ----------------------------------------------------------------------------------
# profile
# ----------------------------------------------------------------------------------
PROFILE_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("matmul (baddbmm/bmm/mm/addmm)", ("baddbmm", "bmm", "addmm", "aten::mm", "matmul", "linear")),
    ("Adam", ("adam", "_foreach", "lerp", "addcdiv", "addcmul")),
    ("bias grad (sum over batch)", ("aten::sum",)),
    ("copies (cat/where/expand/copy/clone/index)", ("cat", "where", "copy_", "clone", "index",
                                                    "contiguous", "expand", "_to_copy")),
    ("activations (relu/tanh + backward)", ("relu", "threshold", "tanh")),
    ("elementwise (loss, clip, polyak)", ("mul", "add", "sub", "pow", "div", "sqrt", "clamp", "mean",
                                          "neg", "rsub")),
)


def profile_update(step: Callable[[], object], sample: Callable[[], object], calls: int) -> list[str]:
    """Self CPU time of one update by kind of operator (``torch.profiler``), Markdown lines."""
    from torch.profiler import ProfilerActivity, profile

    for _ in range(WARMUP_CALLS):
        step()
    t0 = time.perf_counter()
    for _ in range(calls):
        sample()
    sample_s = (time.perf_counter() - t0) / calls
    t0 = time.perf_counter()
    for _ in range(calls):
        step()
    wall = (time.perf_counter() - t0) / calls
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(calls):
            step()
    events = [e for e in prof.key_averages() if e.self_cpu_time_total > 0]
    total = sum(e.self_cpu_time_total for e in events)
    groups: dict[str, float] = {name: 0.0 for name, _ in PROFILE_GROUPS}
    groups["other"] = 0.0
    for e in events:
        key = e.key.lower()
        name = next((g for g, pats in PROFILE_GROUPS if any(p in key for p in pats)), "other")
        groups[name] += e.self_cpu_time_total
    lines = [f"wall {wall * 1e3:.1f} ms per update unprofiled; buffer.sample alone {sample_s * 1e3:.2f} ms "
             f"(numpy, outside the profiler's operators); profiled operators' self CPU time:", "",
             "| kind | ms per update | share |", "|---|---:|---:|"]
    for name, us in sorted(groups.items(), key=lambda kv: -kv[1]):
        lines.append(f"| {name} | {us / calls / 1e3:.1f} | {us / total:.0%} |")
    lines += ["", "top operators by self CPU time:", "", "| operator | calls | ms per update | share |",
              "|---|---:|---:|---:|"]
    for e in sorted(events, key=lambda e: -e.self_cpu_time_total)[:12]:
        lines.append(f"| `{e.key}` | {e.count // calls} | {e.self_cpu_time_total / calls / 1e3:.2f} | "
                     f"{e.self_cpu_time_total / total:.0%} |")
    return lines


# ----------------------------------------------------------------------------------
# main
# ----------------------------------------------------------------------------------
def fmt_ms(case: Case) -> str:
    return f"{case.seconds * 1e3:.1f} ±{case.spread:.0%}"


def status(value: float, goal: float) -> str:
    return f"**{verdict(value, goal)}**"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help="3 rounds of 0.1 s samples (a smoke run)")
    parser.add_argument("--rounds", type=int, default=None, help="timed rounds (default 9, quick 3)")
    parser.add_argument("--sample-seconds", type=float, default=None,
                        help="least duration of one timed sample (default 0.3, quick 0.1)")
    parser.add_argument("--profile", action="store_true",
                        help="add a torch.profiler breakdown of the batched update (one thread)")
    parser.add_argument("--out", type=Path, default=None, help="also write the Markdown report here")
    args = parser.parse_args(argv)
    rounds = args.rounds or (3 if args.quick else 9)
    sample_seconds = args.sample_seconds or (0.1 if args.quick else 0.3)
    if rounds < 1 or sample_seconds <= 0:
        parser.error("--rounds must be >= 1 and --sample-seconds > 0")

    out = Report()
    cores = usable_cores()
    thread_counts = sorted({1, cores})
    amx = "amx_bf16" in cpu_flags()
    omp_env = ", ".join(f"{k}={os.environ.get(k, 'unset')}"
                        for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OMP_WAIT_POLICY"))
    out.header([
        f"- AMX bf16: {'yes' if amx else 'no'}",
        f"- torch {torch.__version__}; MKL available: {torch.backends.mkl.is_available()}; "
        f"oneDNN (mkldnn) available: {torch.backends.mkldnn.is_available()}; "
        f"CPU capability: {torch.backends.cpu.get_cpu_capability()}",
        f"- threading: {torch.__config__.parallel_info().splitlines()[-1].strip()}; {omp_env}",
    ])
    out(f"- {rounds} interleaved rounds per thread count, samples of >= {sample_seconds:g} s, "
        f"{WARMUP_CALLS} warm-up calls; median ± half IQR")

    models: dict[str, Maddpg] = {}
    loops: dict[str, LoopMaddpg] = {}
    flops: dict[str, float] = {}
    out()
    out("Reference check (one update of each on the same minibatch):")
    out()
    for size in SIZES:
        model = make_batched(size)
        loop = LoopMaddpg(model)
        loss_diff, grad_diff = check_reference(model, loop)
        models[size.name], loops[size.name] = model, loop
        flops[size.name] = update_flops(model.n_agents, size.batch, model.obs_dim, critic_in_dim(model),
                                        size.hidden)
        out(f"- {size.name}: obs {model.obs_dim}, critic input {critic_in_dim(model)}, "
            f"{flops[size.name] / 1e9:.3f} GFLOP per update; loop vs batched: losses differ by "
            f"{loss_diff:.1e}, gradients by {grad_diff:.1e} (relative)")

    results: dict[int, dict[str, Case]] = {}
    for threads in thread_counts:
        torch.set_num_threads(threads)
        cases = {"matmul": matmul_case()}
        for size in SIZES:
            cases[f"{size.name}/batched"] = Case(f"{size.name}/batched", models[size.name].train_step,
                                                 flops[size.name])
            cases[f"{size.name}/loop"] = Case(f"{size.name}/loop", loops[size.name].train_step,
                                              flops[size.name])
        run_rounds(list(cases.values()), rounds, sample_seconds)
        results[threads] = cases
    torch.set_num_threads(thread_counts[-1])

    out()
    out("| size | hidden | batch | threads | GFLOP/update | batched ms | loop ms | loop/batched "
        "| matmul GFLOP/s | batched GFLOP/s (% peak) | loop GFLOP/s (% peak) |")
    out("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for size in SIZES:
        for threads in thread_counts:
            c = results[threads]
            mm, bat, lp = c["matmul"], c[f"{size.name}/batched"], c[f"{size.name}/loop"]
            out(f"| {size.name} | {'-'.join(map(str, size.hidden))} | {size.batch} | {threads} "
                f"| {flops[size.name] / 1e9:.3f} | {fmt_ms(bat)} | {fmt_ms(lp)} "
                f"| {lp.seconds / bat.seconds:.2f}x | {mm.gflops:.1f} ±{mm.spread:.0%} "
                f"| {bat.gflops:.1f} ({bat.gflops / mm.gflops:.0%}) "
                f"| {lp.gflops:.1f} ({lp.gflops / mm.gflops:.0%}) |")

    out()
    out("| goal | threads | measured (medians) | best samples | target | status |")
    out("|---|---:|---:|---:|---:|---|")
    for threads in thread_counts:
        c = results[threads]
        bat, lp = c["small/batched"], c["small/loop"]
        speedup = lp.seconds / bat.seconds
        out(f"| small sizes: batched faster than the loop | {threads} | {speedup:.2f}x "
            f"| {lp.best / bat.best:.2f}x | >= {SMALL_SPEEDUP_GOAL:g}x "
            f"| {status(speedup, SMALL_SPEEDUP_GOAL)} |")
    for threads in thread_counts:
        c = results[threads]
        mm, bat, lp = c["matmul"], c["paper/batched"], c["paper/loop"]
        frac = bat.gflops / mm.gflops
        out(f"| paper sizes: batched share of the matmul peak (loop: {lp.gflops / mm.gflops:.0%}) "
            f"| {threads} | {frac:.0%} | {mm.best / bat.best * bat.flops / mm.flops:.0%} "
            f"| >= {PEAK_FRACTION_GOAL:.0%} | {status(frac, PEAK_FRACTION_GOAL)} |")
    out()
    out("Goals are judged on the medians; *best samples* is the same ratio from each case's fastest "
        "round, the least disturbed by other jobs.")

    out()
    if amx:
        out("bf16 autocast (AMX), batched update:")
        out()
        out("| size | threads | fp32 ms | bf16 autocast ms | speed-up |")
        out("|---|---:|---:|---:|---:|")
        for threads in thread_counts:
            torch.set_num_threads(threads)
            for size in SIZES:
                model = models[size.name]
                fp32 = Case("fp32", model.train_step, flops[size.name])
                bf16 = Case("bf16", autocast_step(model), flops[size.name])
                run_rounds([fp32, bf16], rounds, sample_seconds)
                out(f"| {size.name} | {threads} | {fmt_ms(fp32)} | {fmt_ms(bf16)} "
                    f"| {fp32.seconds / bf16.seconds:.2f}x |")
        torch.set_num_threads(thread_counts[-1])
    else:
        out("bf16 autocast: skipped: the CPU has no AMX (`amx_bf16` is not in /proc/cpuinfo's flags).")

    if args.profile:
        torch.set_num_threads(1)
        for size in SIZES:
            model = models[size.name]
            out()
            out(f"Profile of the batched update, {size.name} sizes, 1 thread:")
            out()
            calls = 3 if size.name == "paper" else 20
            for line in profile_update(model.train_step,
                                       lambda m=model: m.buffer.sample(m.cfg.batch_size, m.device), calls):
                out(line)
        torch.set_num_threads(thread_counts[-1])

    out()
    out(f"- load average at end: {load_average()}")
    out.write(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
