"""Hostile input (issue 6.3): malformed configuration files, CLI arguments,
checkpoints and results folders each give one clear error line that names the
field or file, a non-zero exit, no traceback, and leave every file already
under ``results/`` (and the case's own folder) as it was.

One table drives the CLI (:data:`CASES`); a second drives the YAML baselines
through ``load_profile`` / ``load_suite`` (:data:`YAML_CASES`): no CLI option
points the suite at another ``baselines/`` folder, and ``resolve_config`` reads
the method profiles from the repository's own.
"""

from __future__ import annotations

import copy
import hashlib
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from rruav_bench.algos.registry import build, load_profile
from rruav_bench.cli import main
from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runner import load_suite, resolve

OPEN = {m: RunKey("smoke", "open", m, 0) for m in ("planner", "dmaddpg", "iddpg")}
CKPT = "checkpoints/step_3000"  # the dmaddpg smoke run's last checkpoint (n_timesteps 3000)


@dataclass(frozen=True)
class Runs:
    """The module's results tree and a few pieces to build hostile copies from."""

    root: Path  # results/ with finished planner and dmaddpg runs on `open`
    iddpg_checkpoint: Path  # an IDDPG training checkpoint (built, not trained)

    def run(self, method: str) -> Path:
        return OPEN[method].path(self.root)

    def config(self) -> dict[str, Any]:
        """The dmaddpg run's config.json without provenance (a note about another
        git commit would be a second stderr line)."""
        cfg = json.loads((self.run("dmaddpg") / "config.json").read_text())
        cfg.pop("provenance")
        return cfg


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Runs:
    root = tmp_path_factory.mktemp("results")
    for method in ("planner", "dmaddpg"):
        assert main(["train", "--method", method, "--task", "open", "--results", str(root)]) == 0
    assert (OPEN["dmaddpg"].path(root) / CKPT / "complete").is_file()
    ckpt = tmp_path_factory.mktemp("iddpg") / "checkpoint"
    build("iddpg", "open", "smoke")[0].save_checkpoint(ckpt, include_buffer=False)
    return Runs(root, ckpt)


# --- snapshot: every file under a folder -----------------------------------------------------------
def _digest(path: Path) -> str:
    data = path.read_bytes()
    if path.name == "config.json":  # a resume rewrites it: the same run, this process's provenance
        try:
            cfg = json.loads(data)
        except ValueError:
            pass
        else:
            if isinstance(cfg, dict):
                cfg.pop("provenance", None)
                data = json.dumps(cfg, sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()


def snapshot(*roots: Path) -> dict[str, str]:
    """``path -> sha256`` of every file under ``roots`` (folders included, empty ones too)."""
    out: dict[str, str] = {}
    for root in roots:
        for p in sorted(root.rglob("*")) if root.exists() else ():
            out[str(p)] = "<folder>" if p.is_dir() else _digest(p)
    return out


# --- case setups: each gets (runs, tmp) and writes what the case needs under tmp -------------------
Setup = Callable[[Runs, Path], None]


def config_file(edit: Callable[[dict[str, Any]], Any]) -> Setup:
    """``tmp/config.json``: the dmaddpg run's config.json, edited."""
    def setup(runs: Runs, tmp: Path) -> None:
        cfg = copy.deepcopy(runs.config())
        edit(cfg)
        (tmp / "config.json").write_text(json.dumps(cfg, indent=2))
    return setup


def config_text(edit: Callable[[str], str | bytes]) -> Setup:
    """``tmp/config.json``: the dmaddpg run's config.json as text, edited."""
    def setup(runs: Runs, tmp: Path) -> None:
        text = edit(json.dumps(runs.config(), indent=2))
        path = tmp / "config.json"
        path.write_bytes(text) if isinstance(text, bytes) else path.write_text(text)
    return setup


def write(name: str, text: str) -> Setup:
    def setup(runs: Runs, tmp: Path) -> None:
        (tmp / name).write_text(text)
    return setup


def mkdir(name: str) -> Setup:
    def setup(runs: Runs, tmp: Path) -> None:
        (tmp / name).mkdir()
    return setup


def truncate(path: Path) -> None:
    """Keep the first half of a file's bytes (a write cut short)."""
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def copy_run(method: str, edit: Callable[[Path], None], unfinish: bool = False) -> Setup:
    """``tmp/results``: a copy of a finished run of the module, edited; ``unfinish``:
    without ``run.json`` and ``model/``, so that ``train`` resumes it from its checkpoint."""
    def setup(runs: Runs, tmp: Path) -> None:
        run_dir = OPEN[method].path(tmp / "results")
        shutil.copytree(runs.run(method), run_dir)
        if unfinish:
            (run_dir / "run.json").unlink()
            shutil.rmtree(run_dir / "model")
        edit(run_dir)
    return setup


def corrupt_checkpoint(name: str) -> Setup:
    """The dmaddpg run, unfinished, with one file of its last checkpoint cut in half."""
    return copy_run("dmaddpg", lambda d: truncate(d / CKPT / name), unfinish=True)


def edit_json(name: str, edit: Callable[[dict[str, Any]], Any]) -> Callable[[Path], None]:
    def apply(run_dir: Path) -> None:
        cfg = json.loads((run_dir / name).read_text())
        edit(cfg)
        (run_dir / name).write_text(json.dumps(cfg, indent=2) + "\n")
    return apply


def unfinished_run(key: RunKey, checkpoint: Callable[[Runs], Path], step: str,
                   damage: Callable[[Path], None] = lambda p: None) -> Setup:
    """``tmp/results``: the folder of an interrupted run ``key`` (its config.json as the
    suite resolves it) whose last complete checkpoint is a copy of ``checkpoint(runs)``."""
    def setup(runs: Runs, tmp: Path) -> None:
        run_dir = key.path(tmp / "results")
        run_dir.mkdir(parents=True)
        (run_dir / "config.json").write_text(json.dumps(resolve(key, load_suite("smoke")), indent=2) + "\n")
        ckpt = run_dir / "checkpoints" / step
        shutil.copytree(checkpoint(runs), ckpt)
        (ckpt / "complete").write_text("0\n")
        damage(ckpt)
    return setup


def run_folder(key: RunKey, edit: Callable[[dict[str, Any]], Any]) -> Setup:
    """``tmp/results``: a folder for run ``key`` holding its config.json, edited."""
    def setup(runs: Runs, tmp: Path) -> None:
        cfg = resolve(key, load_suite("smoke"))
        edit(cfg)
        key.path(tmp / "results").mkdir(parents=True)
        (key.path(tmp / "results") / "config.json").write_text(json.dumps(cfg, indent=2) + "\n")
    return setup


def foreign_checkpoint(runs: Runs, tmp: Path) -> None:
    """The dmaddpg run, unfinished, its last checkpoint replaced by an IDDPG one."""
    run_dir = OPEN["dmaddpg"].path(tmp / "results")
    shutil.copytree(runs.run("dmaddpg"), run_dir)
    (run_dir / "run.json").unlink()
    shutil.rmtree(run_dir / "model")
    for f in (run_dir / CKPT).iterdir():
        if f.name not in ("complete", "progress.csv"):
            f.unlink()
    shutil.copytree(runs.iddpg_checkpoint, run_dir / CKPT, dirs_exist_ok=True)


def dmaddpg_checkpoint(runs: Runs) -> Path:
    return runs.run("dmaddpg") / CKPT


def iddpg_checkpoint(runs: Runs) -> Path:
    return runs.iddpg_checkpoint


@dataclass(frozen=True)
class Case:
    """argv (``{R}``: the module's results folder, ``{T}``: the case's own folder),
    the text its error line must hold, and what to write under ``{T}`` first."""

    argv: str
    expect: str
    setup: Setup | None = None


def _set(*items: str) -> str:
    return "rollout --task open --episodes 1 --num-envs 1 --set " + " ".join(items)


FROM = "train --from-config {T}/config.json --results {R}"
RESUME = "train --method dmaddpg --task open --results {T}/results"
IDDPG = "train --method iddpg --task open --results {T}/results"
MC, SC, EV = "method_config", "sim_config", "eval"

CASES = {
    # --- train --from-config: keys ------------------------------------------------------------------
    "cfg-unknown-top-key": Case(FROM, "config.json: unknown key(s) 'notes'",
                                config_file(lambda c: c.update(notes="x"))),
    "cfg-unknown-method_config-key": Case(FROM, "config.json.method_config: unknown key(s) 'lr'",
                                          config_file(lambda c: c[MC].update(lr=0.1))),
    "cfg-unknown-sim_config-key": Case(FROM, "config.json.sim_config: SimConfig: unknown key(s) 'n_modulez'",
                                       config_file(lambda c: c[SC].update(n_modulez=5))),
    "cfg-unknown-eval-key": Case(FROM, "config.json.eval: unknown key(s) 'seeds'",
                                 config_file(lambda c: c[EV].update(seeds=[1]))),
    "cfg-missing-top-key": Case(FROM, "config.json: missing key(s) 'checkpoint_every'",
                                config_file(lambda c: c.pop("checkpoint_every"))),
    "cfg-missing-sim_config-key": Case(FROM, "config.json.sim_config: missing key(s) 'k'",
                                       config_file(lambda c: c[SC].pop("k"))),
    "cfg-missing-method_config-key": Case(FROM, "config.json.method_config: missing key(s) 'batch_size'",
                                          config_file(lambda c: c[MC].pop("batch_size"))),
    "cfg-missing-eval-key": Case(FROM, "config.json.eval: missing key(s) 'num_envs'",
                                 config_file(lambda c: c[EV].pop("num_envs"))),
    # --- wrong types --------------------------------------------------------------------------------
    "cfg-string-for-int": Case(FROM, "config.json.n_timesteps: '3000'; expected an integer",
                               config_file(lambda c: c.update(n_timesteps="3000"))),
    "cfg-list-for-float": Case(FROM, "MaddpgConfig.lr_actor: expected a number, got [0.001]",
                               config_file(lambda c: c[MC].update(lr_actor=[0.001]))),
    "cfg-bool-for-int": Case(FROM, "MaddpgConfig.num_envs: expected an integer, got True",
                             config_file(lambda c: c[MC].update(num_envs=True))),
    "cfg-float-for-int": Case(FROM, "SimConfig.max_steps: expected an integer, got 250.0",
                              config_file(lambda c: c[SC].update(max_steps=250.0))),
    "cfg-sim_config-not-object": Case(FROM, "config.json.sim_config: expected a JSON object, got list",
                                      config_file(lambda c: c.update(sim_config=[]))),
    # --- non-finite numbers -------------------------------------------------------------------------
    "cfg-NaN-literal": Case(FROM, "config.json: NaN is not a number JSON allows",
                            config_text(lambda t: t.replace('"k": 0.9', '"k": NaN'))),
    "cfg-Infinity-literal": Case(FROM, "config.json: Infinity is not a number JSON allows",
                                 config_text(lambda t: t.replace('"sigma": 0.05', '"sigma": Infinity'))),
    "cfg-overflow-to-inf": Case(FROM, "MaddpgConfig.tau: expected a finite number, got inf",
                                config_text(lambda t: t.replace('"tau": 0.01', '"tau": 1e999'))),
    # --- negative and zero sizes --------------------------------------------------------------------
    "cfg-negative-batch_size": Case(FROM, "MaddpgConfig.batch_size: -1 is out of range",
                                    config_file(lambda c: c[MC].update(batch_size=-1))),
    "cfg-negative-buffer_size": Case(FROM, "MaddpgConfig.buffer_size: -5 is out of range",
                                     config_file(lambda c: c[MC].update(buffer_size=-5))),
    "cfg-zero-num_envs": Case(FROM, "MaddpgConfig.num_envs: 0 is out of range",
                              config_file(lambda c: c[MC].update(num_envs=0))),
    "cfg-negative-hidden-size": Case(FROM, "MaddpgConfig.hidden: (32, -4) is out of range",
                                     config_file(lambda c: c[MC].update(hidden=[32, -4]))),
    "cfg-negative-checkpoint_every": Case(FROM, "config.json.checkpoint_every: -1; expected an integer",
                                          config_file(lambda c: c.update(checkpoint_every=-1))),
    "cfg-negative-eval-num_envs": Case(FROM, "config.json.eval: EvalSpec.num_envs: -1 is out of range",
                                       config_file(lambda c: c[EV].update(num_envs=-1))),
    # --- the model: k, N, formation -----------------------------------------------------------------
    "cfg-k-above-1": Case(FROM, "SimConfig.k: 1.5 is out of range; allowed: [-1, 1]",
                          config_file(lambda c: c[SC].update(k=1.5))),
    "cfg-k-below-minus-1": Case(FROM, "SimConfig.k: -1.01 is out of range; allowed: [-1, 1]",
                                config_file(lambda c: c[SC].update(k=-1.01))),
    "cfg-n_modules-1": Case(FROM, "SimConfig.n_modules: 1 is out of range",
                            config_file(lambda c: c[SC].update(n_modules=1))),
    "cfg-formation-slot-count": Case(FROM, "SimConfig.formation: 'square' has 3 slots but n_modules-1 = 4",
                                     config_file(lambda c: c[SC].update(formation="square"))),
    "cfg-n_modules-fits-no-formation": Case(FROM, "n_modules must be one of 5 (plus), 4 (square), 2 (line)",
                                            config_file(lambda c: c[SC].update(n_modules=3))),
    # --- which run: task, method, profile, format ---------------------------------------------------
    "cfg-empty-task": Case(FROM, "config.json.task: unknown task ''",
                           config_file(lambda c: c.update(task=""))),
    "cfg-unknown-method": Case(FROM, "config.json.method: unknown method 'ppo'",
                               config_file(lambda c: c.update(method="ppo"))),
    "cfg-bad-profile-name": Case(FROM, "config.json.profile: '../up'; expected a name",
                                 config_file(lambda c: c.update(profile="../up"))),
    "cfg-other-format": Case(FROM, "config.json.format: 'rruav-bench/run/0'",
                             config_file(lambda c: c.update(format="rruav-bench/run/0"))),
    # --- the file itself ----------------------------------------------------------------------------
    "cfg-json-array": Case(FROM, "config.json: expected a JSON object, got list",
                           write("config.json", "[1, 2]")),
    "cfg-not-json": Case(FROM, "config.json: not valid JSON (line 1",
                         write("config.json", "smoke:\n  k: 1\n")),
    "cfg-empty-file": Case(FROM, "config.json: empty file", write("config.json", "")),
    "cfg-truncated": Case(FROM, "config.json: not valid JSON", config_text(lambda t: t[: len(t) // 2])),
    "cfg-binary": Case(FROM, "config.json: not a text file", config_text(lambda t: b"\x89PNG\r\n\x1a\n\xff")),
    "cfg-duplicate-key": Case(FROM, "config.json: duplicate key 'seed'",
                              config_text(lambda t: t.replace('"seed": 0,', '"seed": 0, "seed": 1,'))),
    "cfg-is-a-folder": Case("train --from-config {T}/run --results {R}", "run: is a folder", mkdir("run")),
    "cfg-no-such-file": Case("train --from-config {T}/nope.json --results {R}", "nope.json: no such file"),
    "cfg-and-method-flag": Case("train --from-config {T}/config.json --method planner --results {R}",
                                "--from-config takes the run from the file; drop --method",
                                config_file(lambda c: None)),
    "cfg-folder-holds-another-config": Case(FROM, "holds a run with a different configuration "
                                            "(checkpoint_every: 2000 there, 1000 now)",
                                            config_file(lambda c: c.update(checkpoint_every=1000))),
    # --- config.json's overrides (an overridden run's folder: <profile>+<overrides>) ----------------
    "cfg-overrides-disagree": Case(FROM, "config.json.overrides.set.lr_actor: 0.5, but the configuration "
                                   "has ",
                                   config_file(lambda c: c.update(
                                       profile="smoke+lr_actor=0.5",
                                       overrides={"base": "smoke", "set": {"lr_actor": 0.5}, "sim": {}}))),
    "cfg-overrides-not-a-mapping": Case(FROM, "config.json.overrides: 3; expected {{\"base\": profile",
                                        config_file(lambda c: c.update(profile="smoke+x=1", overrides=3))),
    "cfg-overridden-profile-without-overrides": Case(
        FROM, "config.json.profile: 'smoke+lr_actor=0.5'; expected a name",
        config_file(lambda c: c.update(profile="smoke+lr_actor=0.5"))),
    # --- train --set / --sim --------------------------------------------------------------------------
    "train-set-unknown-key": Case("train --method dmaddpg --task open --results {R} --set lr=0.1",
                                  "--set: unknown key(s) 'lr' for dmaddpg (MaddpgConfig); allowed: "
                                  "n_timesteps"),
    "train-set-nan": Case("train --method dmaddpg --task open --results {R} --set tau=.nan",
                          "--set: MaddpgConfig.tau: expected a finite number, got nan"),
    "train-sim-unknown-key": Case("train --method planner --task open --results {R} --sim gap=0.2",
                                  "--sim: SimConfig: unknown key(s) 'gap'"),
    "train-sim-fixed-by-method": Case(
        "train --method maddpg --task open --results {R} --sim leader_switch=true",
        "--sim leader_switch: fixed by the method maddpg (leader_switch=False)"),
    # --- rollout --set ------------------------------------------------------------------------------
    "set-nan": Case(_set("k=.nan"), "SimConfig.k: expected a finite number, got nan"),
    "set-inf": Case(_set("sigma=.inf"), "SimConfig.sigma: expected a finite number, got inf"),
    "set-negative-radius": Case(_set("module_radius=-0.1"), "SimConfig.module_radius: -0.1 is out of range"),
    "set-k-2": Case(_set("k=2"), "SimConfig.k: 2 is out of range; allowed: [-1, 1]"),
    "set-n_modules-1": Case(_set("n_modules=1"), "SimConfig.n_modules: 1 is out of range"),
    "set-tail_window-65": Case(_set("tail_window=65"), "SimConfig.tail_window: 65 is out of range"),
    "set-formation-slot-count": Case(_set("formation=line"), "SimConfig.formation: 'line' has 1 slots"),
    "set-int-for-bool": Case(_set("leader_switch=1"), "SimConfig.leader_switch: expected true/false, got 1"),
    "set-unparsable-value": Case(_set("k=["), "--set k: cannot parse value '['"),
    "set-key-twice": Case(_set("k=0.5", "k=0.8"), "--set k: given twice"),
    "set-empty-key": Case(_set("=3"), "--set: expected KEY=VALUE, got '=3'"),
    # --- CLI arguments ------------------------------------------------------------------------------
    "cli-unknown-option": Case("train --method planner --task open --results {R} --bogus",
                               "unrecognized arguments: --bogus"),
    "cli-unknown-subcommand": Case("frobnicate", "argument COMMAND: invalid choice: 'frobnicate'"),
    "cli-unknown-task": Case("train --method planner --task maze --results {R}",
                             "argument --task: invalid choice: 'maze'"),
    "cli-unknown-method": Case("eval --method ppo --task open --results {R}",
                               "argument --method: invalid choice: 'ppo'"),
    "cli-unknown-profile": Case("train --method planner --task open --profile tiny --results {R}",
                                "argument --profile: invalid choice: 'tiny'"),
    "cli-unknown-reproduce-method": Case("reproduce --methods planner ppo --results {R}",
                                         "argument --methods: invalid choice: 'ppo'"),
    "cli-seed-not-int": Case("train --method planner --task open --seed one --results {R}",
                             "argument --seed: invalid int value: 'one'"),
    "cli-episodes-not-int": Case("rollout --task open --episodes 1.5",
                                 "argument --episodes: invalid int value: '1.5'"),
    "cli-train-seed-negative": Case("train --method planner --task open --seed -1 --results {R}",
                                    "--seed: expected an integer in [0, 2147483647], got -1"),
    "cli-eval-seed-negative": Case("eval --method planner --task open --seed -1 --results {R}",
                                   "--seed: expected an integer in [0, 2147483647], got -1"),
    "cli-rollout-seed-negative": Case("rollout --task open --episodes 1 --seed -1",
                                      "--seed: expected an integer in [0, 2147483647], got -1"),
    "cli-train-without-task": Case("train --method planner --results {R}", "--task required"),
    "cli-results-is-a-file": Case("train --method planner --task open --results {T}/file",
                                  "--results {T}/file: not a folder", write("file", "x")),
    "cli-jobs-0": Case("reproduce --jobs 0 --results {R}", "--jobs: expected an integer >= 1, got 0"),
    "cli-jobs-negative-estimate": Case("reproduce --jobs -1 --estimate --results {R}",
                                       "--jobs: expected an integer >= 1, got -1"),
    "cli-eval-episodes-0": Case("eval --method planner --task open --episodes 0 --results {R}",
                                "--episodes: expected an integer >= 1, got 0"),
    "cli-eval-episodes-negative": Case("eval --method planner --task open --episodes -3 --results {R}",
                                       "--episodes: expected an integer >= 1, got -3"),
    "cli-rollout-episodes-negative": Case("rollout --task open --episodes -3", "--episodes and --num-envs"),
    "cli-rollout-num-envs-0": Case("rollout --task open --num-envs 0", "--episodes and --num-envs"),
    "cli-rollout-empty-task": Case("rollout --task= --episodes 1", "unknown task ''"),
    # --- runs that do not exist, models that are missing or damaged ---------------------------------
    "eval-no-such-run": Case("eval --method dmaddpg --task gate --results {R}",
                             "smoke/gate/dmaddpg/seed_0/config.json: missing"),
    "eval-no-model": Case("eval --method dmaddpg --task open --results {T}/results",
                          "seed_0: no kept policy and no trained model",
                          copy_run("dmaddpg", lambda d: [shutil.rmtree(d / n) for n in ("model", "policy")])),
    "eval-truncated-policy": Case("eval --method dmaddpg --task open --results {T}/results",
                                  "policy/actor.pt: cannot load",
                                  copy_run("dmaddpg", lambda d: truncate(d / "policy" / "actor.pt"))),
    "eval-truncated-model": Case("eval --method dmaddpg --task open --results {T}/results",
                                 "model/weights.pt: cannot load",
                                 copy_run("dmaddpg", lambda d: [shutil.rmtree(d / "policy"),
                                                                truncate(d / "model" / "weights.pt")])),
    "eval-rewrite-with-episodes": Case("eval --method planner --task open --results {R} --rewrite "
                                       "--episodes 3", "eval --rewrite: scores the run's own"),
    "replay-no-such-run": Case("replay --method dmaddpg --task lab --results {R} --out {T}/r.gif",
                               "smoke/lab/dmaddpg/seed_0: no such run folder"),
    "replay-episode-99": Case("replay --method planner --task open --episode 99 --results {R} "
                              "--out {T}/r.gif",
                              "trajectories.npz: episode 99 out of range; it holds 1 episode(s)"),
    "replay-truncated-trajectories": Case(
        "replay --method planner --task open --results {T}/results --out {T}/r.gif",
        "trajectories.npz: cannot read", copy_run("planner", lambda d: truncate(d / "trajectories.npz"))),
    "figs-empty-eval-csv": Case("figs --profile smoke --results {T}/results --figs {T}/figs",
                                "planner/seed_0/eval.csv: cannot read",
                                copy_run("planner", lambda d: (d / "eval.csv").write_text(""))),
    # --- resuming from a damaged or foreign checkpoint ----------------------------------------------
    "resume-truncated-training.pt": Case(RESUME, f"{CKPT}: cannot resume from this checkpoint",
                                         corrupt_checkpoint("training.pt")),
    "resume-truncated-env.npz": Case(RESUME, f"{CKPT}: cannot resume from this checkpoint",
                                     corrupt_checkpoint("env.npz")),
    "resume-truncated-weights.pt": Case(RESUME, f"{CKPT}/weights.pt: cannot load",
                                        corrupt_checkpoint("weights.pt")),
    "resume-truncated-checkpoint.json": Case(RESUME, f"{CKPT}/checkpoint.json: not valid JSON",
                                             corrupt_checkpoint("checkpoint.json")),
    "resume-checkpoint-of-an-older-layout": Case(  # MADDPG's before checkpoint.json: model.json
        RESUME, f"{CKPT}: a checkpoint of an older layout (no checkpoint.json): retrain the run, or resume "
        "it with the version that wrote it",
        copy_run("dmaddpg", lambda d: (d / CKPT / "checkpoint.json").rename(d / CKPT / "model.json"),
                 unfinish=True)),
    "resume-truncated-progress.csv": Case(RESUME, f"{CKPT}/progress.csv", corrupt_checkpoint("progress.csv")),
    "resume-truncated-timing.json": Case(RESUME, f"{CKPT}/timing.json: cannot resume from this checkpoint",
                                         corrupt_checkpoint("timing.json")),
    "resume-iddpg-checkpoint-in-dmaddpg-run": Case(
        RESUME, f"{CKPT}: a checkpoint of the 'iddpg' learner, not of 'maddpg'", foreign_checkpoint),
    "resume-dmaddpg-checkpoint-in-iddpg-run": Case(
        IDDPG, "step_3000: a checkpoint of the 'maddpg' learner, not of 'iddpg'",
        unfinished_run(OPEN["iddpg"], dmaddpg_checkpoint, "step_3000")),
    "resume-checkpoint-of-another-task": Case(
        "train --method dmaddpg --task gate --results {T}/results",
        "checkpoint is for task 'open', not 'gate'",
        unfinished_run(RunKey("smoke", "gate", "dmaddpg", 0), dmaddpg_checkpoint, "step_3000")),
    "resume-iddpg-truncated-training.pt": Case(
        IDDPG, "step_0: cannot resume from this checkpoint",
        unfinished_run(OPEN["iddpg"], iddpg_checkpoint, "step_0", lambda c: truncate(c / "training.pt"))),
    "resume-iddpg-truncated-weights.pt": Case(
        IDDPG, "step_0/weights.pt: cannot load",
        unfinished_run(OPEN["iddpg"], iddpg_checkpoint, "step_0", lambda c: truncate(c / "weights.pt"))),
    "resume-iddpg-truncated-checkpoint.json": Case(
        IDDPG, "step_0/checkpoint.json: not valid JSON",
        unfinished_run(OPEN["iddpg"], iddpg_checkpoint, "step_0", lambda c: truncate(c / "checkpoint.json"))),
    "resume-iddpg-checkpoint-of-an-older-layout": Case(  # IDDPG's before checkpoint.json: config.json
        IDDPG, "step_0: a checkpoint of an older layout (no checkpoint.json)",
        unfinished_run(OPEN["iddpg"], iddpg_checkpoint, "step_0",
                       lambda c: (c / "checkpoint.json").rename(c / "config.json"))),
    # --- a results folder holding another configuration ---------------------------------------------
    "folder-other-layout-seeds": Case(
        RESUME, "holds a run with a different configuration (eval.layout_seeds:",
        copy_run("dmaddpg", edit_json("config.json", lambda c: c[EV]["layout_seeds"].reverse()))),
    "folder-config-not-json": Case("train --method planner --task open --results {T}/results",
                                   "planner/seed_0/config.json: not valid JSON; move the folder away",
                                   copy_run("planner", lambda d: truncate(d / "config.json"))),
    "reproduce-folder-other-configuration": Case(
        "reproduce --methods planner --results {T}/results --figs {T}/figs",
        "holds a run with a different configuration (eval.episodes: 7 there, 4 now)",
        run_folder(RunKey("smoke", "gate", "planner", 0), lambda c: c[EV].update(episodes=7))),
    "reproduce-selects-no-run": Case("reproduce --tasks open --results {R}",
                                     "--tasks/--methods/--seeds: no run of profile 'smoke' (tasks: gate; "
                                     "methods:"),
    "reproduce-selects-no-seed": Case("reproduce --seeds 3 --results {R}",
                                      "methods: dmaddpg, maddpg, iddpg, planner; seeds: 0)"),
}


def _call(argv: list[str]) -> tuple[int | str | None, bool]:
    """``(exit status, whether argparse exited)``."""
    try:
        return main(argv), False
    except SystemExit as exit_:
        return exit_.code, True


@pytest.mark.parametrize("case", list(CASES.values()), ids=list(CASES))
def test_hostile_input_is_one_line_and_changes_nothing(case: Case, runs: Runs, tmp_path, capsys):
    if case.setup is not None:
        case.setup(runs, tmp_path)
    fill = {"R": str(runs.root), "T": str(tmp_path)}
    argv = [a.format(**fill) for a in case.argv.split()]
    before = snapshot(runs.root, tmp_path)
    capsys.readouterr()

    status, by_argparse = _call(argv)
    out, err = capsys.readouterr()

    assert status not in (0, None), f"exit status {status!r}\n{err}"
    assert "Traceback" not in out + err, err
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if "error:" in line]
    assert len(errors) == 1, err
    if by_argparse:  # usage lines, then the error line
        assert lines[0].startswith("usage:") and lines[-1] == errors[0], err
    else:
        assert lines == errors, err
    assert errors[0].startswith(f"rruav-bench {argv[0]}: error: ") or by_argparse, errors[0]
    assert case.expect.format(**fill) in errors[0]
    assert snapshot(runs.root, tmp_path) == before


def test_the_table_is_large_enough():
    assert len(CASES) >= 30


# --- YAML baselines (load_profile / load_suite on a folder of their own) -----------------------------
YAML_CASES = {
    "tab-indent": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 3000\n\thidden: [32]\n",
                   "dmaddpg.yaml: line 3: found character '\\t' that cannot start any token"),
    "duplicate-profile": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 10\nsmoke:\n  n_timesteps: 20\n",
                          "dmaddpg.yaml: duplicate key 'smoke' at line 3"),
    "duplicate-nested-key": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 10\n  hidden: [8]\n  hidden: [16]\n",
                             "dmaddpg.yaml: duplicate key 'hidden' at line 4"),
    "unknown-key": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 10\n  batchsize: 64\n",
                    "dmaddpg.yaml[smoke]: unknown key(s) 'batchsize'"),
    "string-for-int": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 10\n  batch_size: sixty\n",
                       "dmaddpg.yaml[smoke]: MaddpgConfig.batch_size: expected an integer, got 'sixty'"),
    "float-for-int": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 10\n  num_envs: 8.0\n",
                      "dmaddpg.yaml[smoke]: MaddpgConfig.num_envs: expected an integer, got 8.0"),
    "yaml-bool-for-int": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 10\n  num_envs: yes\n",
                          "dmaddpg.yaml[smoke]: MaddpgConfig.num_envs: expected an integer, got True"),
    "nan": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 10\n  lr_actor: .nan\n",
            "dmaddpg.yaml[smoke]: MaddpgConfig.lr_actor: expected a finite number, got nan"),
    "inf": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 10\n  tau: .inf\n",
            "dmaddpg.yaml[smoke]: MaddpgConfig.tau: expected a finite number, got inf"),
    "budget-in-scientific-notation": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 3e3\n",
                                      "dmaddpg.yaml[smoke].n_timesteps: expected an integer >= 0, got '3e3'"),
    "negative-hidden": ("dmaddpg.yaml", "smoke:\n  n_timesteps: 10\n  hidden: [32, -1]\n",
                        "dmaddpg.yaml[smoke]: MaddpgConfig.hidden: (32, -1) is out of range"),
    "profile-not-a-mapping": ("dmaddpg.yaml", "smoke: 3\n",
                              "dmaddpg.yaml[smoke]: expected a mapping of hyper-parameters, got int"),
    "file-is-a-folder": ("dmaddpg.yaml", None, "dmaddpg.yaml: is a folder, not a YAML file"),
    "suite-unknown-key": ("suite.yaml", "smoke:\n  tasks: [open]\n  jobs: 3\n",
                          "suite.yaml[smoke]: unknown key(s) 'jobs'"),
    "suite-unknown-task": ("suite.yaml", "smoke:\n  tasks: [maze]\n",
                           "suite.yaml[smoke]: SuiteProfile.tasks: ('maze',) is out of range"),
    "suite-negative-seed": ("suite.yaml", "smoke:\n  seeds: [0, -1]\n",
                            "suite.yaml[smoke]: SuiteProfile.seeds: (0, -1) is out of range"),
    "suite-tab-indent": ("suite.yaml", "smoke:\n\ttasks: [open]\n",
                         "suite.yaml: line 2: found character '\\t'"),
    "suite-duplicate-key": ("suite.yaml", "smoke:\n  seeds: [0]\n  seeds: [1]\n",
                            "suite.yaml: duplicate key 'seeds' at line 3"),
    "suite-method-profile-per-task": (
        "suite.yaml", "smoke:\n  tasks: [gate, paper]\n  method_profiles: [release]\n",
        "suite.yaml[smoke]: SuiteProfile.method_profiles: ('release',) is out of range; "
        "allowed: empty, or one of smoke, quick"),
    "suite-unknown-method-profile": ("suite.yaml", "smoke:\n  tasks: [gate]\n  method_profiles: [fast]\n",
                                     "SuiteProfile.method_profiles: ('fast',) is out of range"),
    "suite-string-for-int": ("suite.yaml", "smoke:\n  eval_episodes: four\n",
                             "suite.yaml[smoke]: SuiteProfile.eval_episodes: expected an integer, "
                             "got 'four'"),
}


@pytest.mark.parametrize(("name", "text", "expect"), list(YAML_CASES.values()), ids=list(YAML_CASES))
def test_bad_baselines_yaml_is_one_line_naming_the_file(tmp_path, name, text, expect):
    if text is None:
        (tmp_path / name).mkdir()
    else:
        (tmp_path / name).write_text(text)
    with pytest.raises(ValueError) as info:
        if name == "suite.yaml":
            load_suite("smoke", baselines=tmp_path)
        else:
            load_profile("dmaddpg", "smoke", baselines=tmp_path)
    message = str(info.value)
    assert "\n" not in message and expect in message, message
