"""Learning benchmark: DMADDPG on one task (N=5) within a wall-clock budget.

Trains DMADDPG (the corrected model, leader switch on) for ``--minutes`` on
this machine (everything included: demonstrations, pre-training), then
evaluates the deterministic policy on 100 held-out layouts of the task and
prints each target with met / MISSED and the margin. Not a test: it takes as
long as its budget.

    python bench/learning.py --task open|gate|paper --minutes M [--set key=value ...] \
        [--sim key=value ...] [--seed 0] [--out result.json] [--save model/ [--figure fig6.png]]
    python bench/learning.py --redraw model/ --figure fig6.png

Targets (:data:`TARGETS`): on `open` (the methods issue) the leader reaches the
goal in >= 97 %, the combination is fully assembled for >= 80 % of the last 50
steps, <= 1 split per episode; on `gate` (the learning issue) success >= 0.80,
assembled at the goal >= 0.60, of the successes >= 0.80 split and rejoined at
the wall (``split_rejoin``, docs/results.md), episodes with an obstacle contact
<= 0.15; on `paper` success >= 0.70, contact episodes <= 0.20, formation ratio
>= 0.50.

It trains with the task's ``BEST`` learner and model setting (:data:`BEST`,
:data:`BEST_SIM`; docs/learning.md, "Learner settings", says what each measured),
unless ``--base defaults`` starts from ``MaddpgConfig``'s defaults (the paper's
one-step DDPG losses) and the task's default model, or ``--profile NAME`` from a
profile of ``baselines/dmaddpg.yaml`` with its ``sim`` block (``release``: the
learning work's setting on `gate`, G24 in docs/learning-log.md, "gate"; ``apart``:
on `paper`, P7 in its "paper"; docs/learning.md, "The setting that learns");
``--set`` and ``--sim`` override any of them.
``bench/learning_open.py`` is this bench on `open`.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
import yaml
from stable_baselines3.common.utils import polyak_update

from rruav_bench.algos.maddpg import Maddpg, MaddpgConfig
from rruav_bench.algos.registry import load_profile, profile_sim
from rruav_bench.io import atomic_write, atomic_write_text, read_npz
from rruav_bench.plots.figures import fig6_figure
from rruav_bench.sim import SimConfig, heldout_seeds, task_config
from rruav_bench.sim.crossing import STAGES
from rruav_bench.sim.layouts import training_seed
from rruav_bench.suite.evaluation import evaluate, record_episodes

#: the best learner setting measured on `open`: the targets met in every run (attempts 43-50
#: in docs/learning-log.md, "open")
BEST_OPEN = {"action_l2_docked": 0.02, "actor_smoothing": 0.2, "n_step": 3, "action_smoothness": 0.02,
             "gamma": 0.99, "actor_average_tau": 0.001, "torch_threads": 2}
#: each task's learner setting (``MaddpgConfig`` overrides, on ``learning_starts`` 20 000)
BEST: dict[str, dict] = {"open": BEST_OPEN, "gate": BEST_OPEN, "paper": BEST_OPEN}
#: each task's model setting (``SimConfig`` overrides of the task's default)
BEST_SIM: dict[str, dict] = {"open": {}, "gate": {}, "paper": {}}
#: per task: metric -> (target, comparison); ``contact_episodes`` is the share of
#: episodes with an obstacle contact, ``split_rejoin_success`` the share of the
#: successful episodes that split and rejoined at the wall
TARGETS: dict[str, dict[str, tuple[float, str]]] = {
    "open": {"reached": (0.97, ">="), "formation_ratio_tail": (0.80, ">="), "splits": (1.0, "<=")},
    "gate": {"success": (0.80, ">="), "assembled_at_goal": (0.60, ">="),
             "split_rejoin_success": (0.80, ">="), "contact_episodes": (0.15, "<=")},
    "paper": {"success": (0.70, ">="), "contact_episodes": (0.20, "<="), "formation_ratio": (0.50, ">=")},
}
#: the columns of the result (besides the targets')
REPORTED = ("reached", "success", "assembled_at_goal", "formation_ratio", "formation_ratio_tail",
            "docked_fraction", "splits", "merges", "return", "module_collisions", "obstacle_collisions",
            "split_rejoin", "split_rejoin_success", "contact_episodes")


def scores(ev: pd.DataFrame) -> dict[str, float]:
    """The reported means of an evaluation (one row per layout), with the derived
    ``contact_episodes`` and ``split_rejoin_success`` (NaN without a success)."""
    out = {k: float(ev[k].mean()) for k in REPORTED if k in ev}
    out["contact_episodes"] = float((ev["obstacle_collisions"] > 0).mean())
    won = ev["success"] > 0
    out["split_rejoin_success"] = float(ev.loc[won, "split_rejoin"].mean()) if won.any() else float("nan")
    if STAGES[0] in ev and ev[STAGES[0]].notna().all():  # where the event falls short, over all episodes
        out["split_rejoin_stages"] = {k: float(ev[k].mean()) for k in STAGES}
    return out


def json_ready(value):
    """``value`` with every NaN float replaced by ``None`` (strict JSON)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    return None if isinstance(value, float) and value != value else value


def verdicts(result: dict[str, float], targets: dict[str, tuple[float, str]]) -> list[tuple[str, bool, str]]:
    """``(metric, met, line)`` per target; the line gives the value, the target and the margin."""
    out = []
    for key, (target, op) in targets.items():
        value = float("nan") if result[key] is None else result[key]
        met = bool(value >= target) if op == ">=" else bool(value <= target)  # NaN: missed
        margin = value - target if op == ">=" else target - value
        word = "met" if met else "MISSED"
        out.append((key, met, f"{key:22s} {value:6.3f}  target {op} {target}  {word} (margin {margin:+.3f})"))
    return out


class Selector:
    """Keeps the actors that score best on validation layouts (training-range seeds
    drawn from their own generator, disjoint from the held-out evaluation seeds):
    the score is the tail assembly, counted only where the leader reaches the goal,
    minus a tenth of a point per split above one. The time spent validating counts
    against the training budget (it runs inside ``learn``'s wall clock)."""

    def __init__(self, model: Maddpg, sim_cfg, args) -> None:
        self.model, self.sim_cfg, self.every, self.task = model, sim_cfg, args.select_every, args.task
        rng = np.random.default_rng([args.seed, 7])
        self.seeds = training_seed(rng, args.select_layouts)
        self.last = time.perf_counter()
        self.best: tuple[float, dict, dict] | None = None
        self.history: list[dict] = []

    def __call__(self, model: Maddpg) -> None:
        if model.num_timesteps < model.cfg.learning_starts or time.perf_counter() - self.last < self.every:
            return
        ev = evaluate(model, self.sim_cfg, self.task, self.seeds).mean(numeric_only=True)
        score = float((ev["formation_ratio_tail"] if ev["reached"] >= 0.95 else 0.0)
                      - 0.1 * max(ev["splits"] - 1.0, 0.0))
        self.history.append({"timesteps": model.num_timesteps, "score": score,
                             **{k: float(ev[k]) for k in ("reached", "formation_ratio_tail", "splits")}})
        print(f"validation at {model.num_timesteps:,d}: score {score:.3f}  reached {ev['reached']:.2f}  "
              f"tail {ev['formation_ratio_tail']:.2f}  splits {ev['splits']:.2f}", file=sys.stderr,
              flush=True)
        if self.best is None or score > self.best[0]:
            self.best = (score, copy.deepcopy(model.acting_actor.state_dict()), dict(self.history[-1]))
        self.last = time.perf_counter()

    def restore_best(self) -> None:
        if self.best is not None:
            self.model.acting_actor.load_state_dict(self.best[1])
            print(f"selected the actors of {self.best[2]}", file=sys.stderr, flush=True)


class Averages:
    """Polyak averages of the actors, one per τ, updated after every gradient update
    (``SB3``'s ``polyak_update``); they never act during training."""

    def __init__(self, model: Maddpg, taus: list[float]) -> None:
        self.model, self.n_updates = model, model.n_updates
        self.nets = {tau: copy.deepcopy(model.actor) for tau in taus}

    def __call__(self, model: Maddpg) -> None:
        if self.nets and model.n_updates > self.n_updates:
            self.n_updates = model.n_updates
            with torch.no_grad():
                for tau, net in self.nets.items():
                    polyak_update(model.actor.parameters(), net.parameters(), tau)

    def evaluate(self, sim_cfg, task: str, episodes: int) -> dict[str, dict[str, float]]:
        """Each average's held-out scores (and the online actors' where ``predict``
        acts with the model's own average); the model is restored after."""
        net_used = self.model.acting_actor
        nets = {f"{tau:g}": net for tau, net in self.nets.items()}
        if net_used is not self.model.actor:
            nets["online"] = self.model.actor
        own, out = copy.deepcopy(net_used.state_dict()), {}
        seeds = heldout_seeds(task, episodes)
        for name, net in nets.items():
            net_used.load_state_dict(net.state_dict())
            res = scores(evaluate(self.model, sim_cfg, task, seeds))
            out[name] = {k: res[k] for k in TARGETS[task]}
            print(f"actors {name}: " + "  ".join(f"{k} {v:.3f}" for k, v in out[name].items()))
        net_used.load_state_dict(own)
        return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", choices=tuple(TARGETS), default="open")
    ap.add_argument("--minutes", type=float, default=20.0, help="the whole training budget")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=100, help="held-out evaluation layouts")
    ap.add_argument("--base", choices=("best", "defaults"), default="best",
                    help="start from the task's BEST and BEST_SIM or from the defaults (before --set, --sim)")
    ap.add_argument("--profile", metavar="NAME",
                    help="start from this profile of baselines/dmaddpg.yaml instead (its hyper-parameters "
                    "and its sim block; the budget stays --minutes), e.g. levers: what `rruav-bench train "
                    "--profile NAME` trains")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="MaddpgConfig overrides")
    ap.add_argument("--sim", nargs="*", default=[], metavar="KEY=VALUE", help="SimConfig overrides")
    ap.add_argument("--out", help="write the result as JSON here")
    ap.add_argument("--save", help="save the trained model to this folder")
    ap.add_argument("--figure", metavar="PNG", help="draw Fig. 6 of the final policy on the first held-out "
                    "layout it split and rejoined on (else the first it succeeded on, else the first), from "
                    "the episode recorded as trajectories.npz in the --save folder")
    ap.add_argument("--train-max-steps", type=int, default=None,
                    help="episode length while training (evaluation always uses the task's 250)")
    ap.add_argument("--select-every", type=float, default=0.0, metavar="SECONDS",
                    help="policy selection: every SECONDS of training (after warm-up), score the "
                    "deterministic policy on --select-layouts validation layouts drawn from the training "
                    "range (never the held-out ones) and keep the best actors (0: off, the last policy)")
    ap.add_argument("--select-layouts", type=int, default=32, help="validation layouts of the selection")
    ap.add_argument("--average-taus", nargs="*", type=float, default=[], metavar="TAU",
                    help="also keep a Polyak average of the actors at each TAU (per update) and evaluate "
                    "each on the held-out layouts after the last policy (results under 'averages', with "
                    "the online actors' as 'online' where actor_average_tau is set)")
    ap.add_argument("--redraw", metavar="SAVE_DIR",
                    help="train nothing: draw --figure again from a run saved with --save and --figure")
    args = ap.parse_args()
    if args.redraw:
        if not args.figure:
            raise SystemExit("--redraw needs --figure PNG")
        redraw(args.redraw, args.figure)
        return 0

    def kv(items):
        return {k: yaml.safe_load(v) for k, _, v in (i.partition("=") for i in items)}

    if args.profile:
        base = load_profile("dmaddpg", args.profile)[0].to_dict()
        sim_base = profile_sim("dmaddpg", args.profile)
    elif args.base == "best":
        base, sim_base = {"learning_starts": 20_000, **BEST[args.task]}, BEST_SIM[args.task]
    else:
        base, sim_base = {"learning_starts": 20_000}, {}
    cfg = MaddpgConfig.from_dict({**base, **kv(args.set)})
    sim_cfg = task_config(args.task, **{**sim_base, **kv(args.sim)})
    train_cfg = sim_cfg if args.train_max_steps is None else sim_cfg.replace(max_steps=args.train_max_steps)
    model = Maddpg(cfg, train_cfg, args.task, seed=args.seed, verbose=1)
    selector = Selector(model, sim_cfg, args) if args.select_every else None
    averages = Averages(model, args.average_taus)

    def callback(m: Maddpg) -> None:
        averages(m)
        if selector is not None:
            selector(m)

    t0 = time.perf_counter()
    model.learn(10**12, max_seconds=60 * args.minutes, callback=callback)
    train_s = time.perf_counter() - t0
    if selector is not None:
        selector.restore_best()
    if args.save:
        model.save(args.save)
    ev = evaluate(model, sim_cfg, args.task, heldout_seeds(args.task, args.episodes), stages=True)
    result = {
        "task": args.task, "seed": args.seed,
        "minutes": train_s / 60, "transitions": model.num_timesteps, "updates": model.n_updates,
        "selection": None if selector is None else {"chosen": selector.best and selector.best[2],
                                                    "history": selector.history},
        "episodes": len(model.episodes), "config": cfg.to_dict(), "sim_config": sim_cfg.to_dict(),
        **scores(ev),
    }
    if averages.nets or model.actor_average is not None:
        result["averages"] = averages.evaluate(sim_cfg, args.task, args.episodes)
    result = json_ready(result)
    print(json.dumps(result, indent=1))
    ok = True
    for _, met, line in verdicts(result, TARGETS[args.task]):
        ok &= met
        print(line)
    if args.out:
        atomic_write_text(args.out, json.dumps(result, indent=1))
    if args.figure:
        figure(model, sim_cfg, ev, args)
    return 0 if ok else 1


def figure(model: Maddpg, sim_cfg, ev: pd.DataFrame, args) -> None:
    """Record one held-out episode into the saved run and draw Fig. 6 from it."""
    if not args.save:
        raise SystemExit("--figure needs --save (the episode is recorded into the saved run)")
    for column in ("split_rejoin", "success"):
        hits = ev.index[ev[column] == 1] if column in ev else []
        if len(hits):
            row, why = int(hits[0]), f"the first of {len(hits)}/{len(ev)} layouts with {column}"
            break
    else:
        row, why = 0, f"no layout of {len(ev)} with a success"
    traj = record_episodes(model, sim_cfg, args.task, [int(ev.loc[row, "layout_seed"])])
    path = Path(args.save) / "trajectories.npz"
    atomic_write(path, lambda f: np.savez(f, **traj), binary=True)
    title = {"what": f"DMADDPG (bench/learning.py) on {args.task}", "run": f"seed {args.seed}; {why}"}
    atomic_write_text(Path(args.save) / FIGURE_TITLE, json.dumps(title, indent=1))
    redraw(args.save, args.figure)


#: the saved run's file with the title of its Fig. 6 (beside trajectories.npz)
FIGURE_TITLE = "fig6.json"


def redraw(save: str | Path, png: str | Path) -> None:
    """Fig. 6 of a saved run (``--save`` with ``--figure``): its recorded episode
    (``trajectories.npz``), its model (``model.json``'s ``sim``) and the title."""
    save = Path(save)
    model = json.loads((save / "model.json").read_text())
    sim_cfg = SimConfig.from_dict(model["sim"])
    title = json.loads((save / FIGURE_TITLE).read_text())
    fig6_figure(read_npz(save / "trajectories.npz"), sim_cfg, png, title["what"], title["run"],
                task=model["task"])
    print(f"wrote {png}")


if __name__ == "__main__":
    sys.exit(main())
