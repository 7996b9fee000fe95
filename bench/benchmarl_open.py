"""BenchMARL's learners on `open`, held against our DMADDPG (issue: the MARL ecosystem, item 4).

Trains BenchMARL's MADDPG, MAPPO and IPPO (their published default configurations,
``get_from_yaml()``) on :class:`~rruav_bench.envs.benchmarl_task.RruavTask` ``OPEN``,
each for ``--minutes`` of wall clock on this machine (the budget of
``bench/learning_open.py``), then evaluates each deterministic policy with our
:func:`~rruav_bench.suite.evaluation.evaluate` on the same held-out layouts and
prints reached, tail assembled and splits per episode against the `open` targets
of ``bench/learning.py`` (``TARGETS["open"]``, with their margins).
Not a test: it takes ``len(algorithms) x minutes``. BenchMARL has no wall-clock
budget of its own: a callback ends its collection loop at the first batch past
the deadline (BenchMARL then prints "Experiment failed and is closing
gracefully": that is the deadline, not a failure). The deadline is checked once per
iteration (6 000 frames and, for MADDPG, 1 000 optimizer steps), so a run
overshoots its budget by up to one iteration: about half a minute on 2 cores.
A policy that emits NaN actions ends its run there; it is recorded as ``diverged``
with no score. The JSON is written after each algorithm, and a rerun with the same
``--out`` and settings skips the algorithms it already holds.

    python bench/benchmarl_open.py [--minutes 20] [--algorithms maddpg mappo ippo] [--seed 0]
        [--episodes 100] [--out result.json] [--logs DIR]

Needs the ``benchmarl`` extra (``pip install -e ".[benchmarl]"``).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from benchmarl.algorithms import IppoConfig, MaddpgConfig, MappoConfig
from benchmarl.experiment import Callback, Experiment, ExperimentConfig
from benchmarl.models import MlpConfig
from learning import TARGETS, verdicts  # bench/ is on sys.path when this file is run
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rruav_bench.envs.benchmarl_task import RruavClass, RruavTask
from rruav_bench.io import atomic_write_text
from rruav_bench.sim import NonFiniteActions, heldout_seeds
from rruav_bench.suite.evaluation import evaluate

ALGORITHMS = {"maddpg": MaddpgConfig, "mappo": MappoConfig, "ippo": IppoConfig}
#: the evaluation's columns (episode means) recorded per algorithm
SCORES = ("reached", "formation_ratio_tail", "splits", "success", "return")


class Deadline(Exception):
    """Raised by :class:`StopAt` to end BenchMARL's collection loop at the wall-clock budget."""


class StopAt(Callback):
    """Ends the experiment at the first collected batch past ``deadline`` (``time.perf_counter``)."""

    def __init__(self, deadline: float) -> None:
        super().__init__()
        self.deadline = deadline

    def on_batch_collected(self, batch) -> None:
        if time.perf_counter() > self.deadline:
            raise Deadline


class BenchmarlPolicy:
    """A trained BenchMARL experiment's policy as our :class:`~rruav_bench.algos.base.Policy`."""

    def __init__(self, experiment: Experiment) -> None:
        self.policy = experiment.policy

    def predict(self, obs: tuple[np.ndarray, np.ndarray], deterministic: bool = True) -> np.ndarray:
        leader, aux = (torch.as_tensor(o, dtype=torch.float32) for o in obs)
        e = leader.shape[0]
        td = TensorDict({"leader": TensorDict({"observation": leader[:, None]}, batch_size=(e, 1)),
                         "aux": TensorDict({"observation": aux}, batch_size=aux.shape[:2])}, batch_size=(e,))
        kind = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
        with torch.no_grad(), set_exploration_type(kind):
            out = self.policy(td)
        actions = torch.cat([out["leader", "action"], out["aux", "action"]], dim=1)
        return actions.numpy().astype(np.float64)


def train(task: RruavClass, algorithm: str, minutes: float, seed: int,
          logs: Path) -> tuple[Experiment, dict[str, float | str]]:
    """BenchMARL's ``algorithm`` (its default configuration) on ``task`` for ``minutes``.
    The counts have ``diverged`` (the error) where its policy emitted a NaN or inf
    action before the deadline: such a run ends there and has no score."""
    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames, cfg.max_n_iters = 10**12, None  # the wall clock ends it
    cfg.evaluation, cfg.render, cfg.loggers, cfg.create_json = False, False, ["csv"], False
    cfg.save_folder, cfg.checkpoint_interval, cfg.checkpoint_at_end = str(logs), 0, False
    algo = ALGORITHMS[algorithm].get_from_yaml()
    exp = Experiment(task=task, algorithm_config=algo,
                     model_config=MlpConfig.get_from_yaml(), critic_model_config=MlpConfig.get_from_yaml(),
                     seed=seed, config=cfg, callbacks=[StopAt(time.perf_counter() + 60 * minutes)])
    t0 = time.perf_counter()
    diverged = {}
    try:
        exp.run()
    except Deadline:  # BenchMARL has closed the experiment (it prints "Experiment failed and is closing")
        pass
    except NonFiniteActions as err:  # a diverged policy: recorded, not a crash of the bench
        diverged = {"diverged": str(err)}
    return exp, {"minutes": (time.perf_counter() - t0) / 60, "frames": int(exp.total_frames),
                 "iterations": int(exp.n_iters_performed), **diverged}


def load_done(out: str | None, header: dict) -> dict[str, dict]:
    """The algorithms an earlier run with the same ``header`` already wrote to ``out``
    (the bench writes after each one, so a crash loses only the one in progress)."""
    if not out or not Path(out).exists():
        return {}
    old = json.loads(Path(out).read_text())
    settings = {k: old.get(k) for k in header}
    if settings != header:
        raise SystemExit(f"{out} holds a run with other settings ({settings}); give another --out")
    return old["results"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=20.0, help="training budget per algorithm")
    ap.add_argument("--algorithms", nargs="+", choices=list(ALGORITHMS), default=list(ALGORITHMS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=100, help="held-out evaluation layouts")
    ap.add_argument("--out", help="write the results as JSON here")
    ap.add_argument("--logs", help="BenchMARL's CSV logs here (default: a temporary folder)")
    args = ap.parse_args(argv)
    logs = Path(args.logs) if args.logs else Path(tempfile.mkdtemp(prefix="benchmarl_open-"))
    logs.mkdir(parents=True, exist_ok=True)  # BenchMARL makes its run folder inside, not the folder
    seeds = heldout_seeds("open", args.episodes)
    task = RruavTask.OPEN.get_from_yaml()
    header = {"task": "open", "seed": args.seed, "episodes": args.episodes, "minutes_each": args.minutes}
    results = load_done(args.out, header)
    for algorithm in args.algorithms:
        if algorithm in results:
            print(f"{algorithm}: already in {args.out}, skipped", flush=True)
            continue
        print(f"{algorithm}: training {args.minutes:g} minutes on open", flush=True)
        exp, r = train(task, algorithm, args.minutes, args.seed, logs)
        print(f"{algorithm}: {r['minutes']:.1f} min, {r['frames']:,} frames, {r['iterations']} iterations",
              flush=True)
        if "diverged" in r:
            print(f"  diverged, no score: {r['diverged']}", flush=True)
        else:
            ev = evaluate(BenchmarlPolicy(exp), task.sim_config, "open", seeds).mean(numeric_only=True)
            r.update({k: float(ev[k]) for k in SCORES})
            for _, _, line in verdicts(r, TARGETS["open"]):
                print(f"  {line}", flush=True)
        results[algorithm] = r
        if args.out:
            atomic_write_text(args.out, json.dumps({**header, "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
