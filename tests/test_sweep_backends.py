"""Sweeps on both backends (issue 5): the Ray backend writes what the local pool
writes, and a cell that fails is reported — never dropped — while the others finish."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
import yaml

from rruav_bench.cli import main
from rruav_bench.suite.ablation import expand, load_sweep
from rruav_bench.suite.results import read_failures
from rruav_bench.suite.sweep import RAY_TASK_OPTIONS, sweep_runs

SMOKE = {"seeds": [0], "n_timesteps": 600, "eval_episodes": 2, "checkpoint_every": 600}


def grid_file(tmp_path, method: str, cells: list[dict], name: str = "g") -> str:
    doc = {"name": name, "method": method, "tasks": ["open"], "profiles": {"smoke": SMOKE},
           "groups": {"cells": cells}}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


TWO_CELLS = [{"name": "corrected"}, {"name": "no_pr", "sim": {"w_pr": 0.0}}]
#: a replay buffer no machine can hold: a cell that passes the file's checks and fails at run time
FAILING = [{"name": "fits"}, {"name": "huge", "method": {"buffer_size": 10**13}}]


@pytest.fixture(scope="module")
def ray_instance():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_ray_backend_gives_the_local_backends_eval(ray_instance, tmp_path):
    runs = expand(load_sweep(grid_file(tmp_path, "dmaddpg", TWO_CELLS)), "smoke").runs
    local = sweep_runs(runs, tmp_path / "local", jobs=2, status_every=1e9)
    remote = sweep_runs(runs, tmp_path / "ray", jobs=2, status_every=1e9, backend="ray")
    assert local.ok and remote.ok and len(remote.finished) == 2
    for rc in runs:
        a, b = rc.key.path(tmp_path / "local"), rc.key.path(tmp_path / "ray")
        assert (a / "eval.csv").read_bytes() == (b / "eval.csv").read_bytes()
        assert (a / "progress.csv").read_bytes() == (b / "progress.csv").read_bytes()
    # resubmitting skips the completed runs
    again = sweep_runs(runs, tmp_path / "ray", jobs=2, status_every=1e9, backend="ray")
    assert all(done == {"skipped": True} for done in again.finished.values())


def test_ray_tasks_are_retried_once():
    assert RAY_TASK_OPTIONS["max_retries"] == 1 and RAY_TASK_OPTIONS["retry_exceptions"] is True


def _ray_task_pids() -> list[int]:
    """Ray workers executing our task (Ray titles them ``ray::run_worker``)."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and (proc / "cmdline").read_bytes().startswith(b"ray::run_worker"):
                pids.append(int(proc.name))
        except OSError:
            continue
    return pids


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the Ray worker through /proc")
def test_a_killed_ray_task_is_retried_and_resumes_to_the_same_result(ray_instance, tmp_path):
    doc = {"name": "k", "method": "dmaddpg", "tasks": ["open"],
           "profiles": {"smoke": {**SMOKE, "n_timesteps": 3000, "checkpoint_every": 1000}},
           "groups": {"cells": [{"name": "corrected"}]}}
    (tmp_path / "k.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    runs = expand(load_sweep(tmp_path / "k.yaml"), "smoke").runs
    assert sweep_runs(runs, tmp_path / "local", status_every=1e9).ok
    folder = runs[0].key.path(tmp_path / "ray")
    killed: list[int] = []

    def kill_after_the_first_checkpoint() -> None:
        deadline = time.monotonic() + 120
        while not killed and time.monotonic() < deadline:
            if list(folder.glob("checkpoints/step_*/complete")):
                for pid in _ray_task_pids():
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
            time.sleep(0.005)

    killer = threading.Thread(target=kill_after_the_first_checkpoint)
    killer.start()
    result = sweep_runs(runs, tmp_path / "ray", jobs=2, status_every=1e9, backend="ray")
    killer.join()
    assert killed, "the Ray worker was not found"
    assert result.ok and (folder / "run.json").is_file()
    # the retried task resumed from the checkpoint the killed one left: the same run, exactly
    for name in ("eval.csv", "progress.csv"):
        assert (folder / name).read_bytes() == (runs[0].key.path(tmp_path / "local") / name).read_bytes()


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_a_failing_cell_is_reported_and_the_others_finish(request, tmp_path, capsys, backend):
    if backend == "ray":
        request.getfixturevalue("ray_instance")
    path = grid_file(tmp_path, "dmaddpg", FAILING)
    code = main(["sweep", path, "--profile", "smoke", "--results", str(tmp_path / "r"), "--jobs", "2",
                 "--backend", backend, "--figs", str(tmp_path / "figs")])
    assert code == 1
    err = capsys.readouterr().err
    assert "failed: g-smoke/open/huge/seed_0: MemoryError: Unable to allocate" in err
    assert (tmp_path / "r" / "g-smoke" / "open" / "fits" / "seed_0" / "run.json").is_file()
    failed = read_failures(tmp_path / "r", "g-smoke")
    assert list(failed) == ["g-smoke/open/huge/seed_0"]
    assert "MemoryError" in failed["g-smoke/open/huge/seed_0"]
    summary = (tmp_path / "r" / "g-smoke" / "summary.md").read_text()
    assert "### Failed runs" in summary and "g-smoke/open/huge/seed_0" in summary
    cells = json.loads((tmp_path / "r" / "g-smoke" / "cells.json").read_text())["cells"]
    assert [c["name"] for c in cells] == ["fits", "huge"]


def test_ray_address_without_ray_backend_is_refused(tmp_path, capsys):
    path = grid_file(tmp_path, "dmaddpg", TWO_CELLS)
    assert main(["sweep", path, "--profile", "smoke", "--results", str(tmp_path / "r"),
                 "--ray-address", "localhost:6379"]) == 2
    assert "--ray-address needs --backend ray" in capsys.readouterr().err
