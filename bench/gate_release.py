"""Where a saved `gate` policy releases the combination: one row per held-out episode.

Records the deterministic policy of a saved DMADDPG or MADDPG folder (``--save`` of
``bench/learning.py``, or a run's ``model/``) on the held-out `gate` layouts and gives,
per episode, the stages of ``split_rejoin`` (docs/results.md), the last release before
the leader crosses (``t_r``), the leader's distance from the wall line there, whether a
module was already across at ``t_r − 1`` (what fails condition 3 when the leader is
near), and the surface-to-surface gap the leader crosses through. Then the episodes
whole before the wall, by gap width: how many release at it.

    python bench/gate_release.py MODEL_DIR [--episodes 100] [--out release.csv]
    python bench/gate_release.py --trajectories trajectories.npz [--out release.csv]

Not a test: 100 episodes take about three minutes on two cores.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from rruav_bench.io import atomic_write_text
from rruav_bench.sim import SimConfig, heldout_seeds
from rruav_bench.sim.crossing import crossing_times, split_rejoin_stages, wall_distances

#: the gap-width bins of the summary (surface to surface, arena units)
GAP_BINS = (0.0, 0.16, 0.20, 0.24, 0.30)


def release_table(tr: dict[str, np.ndarray], r_o: float) -> pd.DataFrame:
    """Per recorded episode (``record_episodes`` arrays): stages, the last release
    before the crossing and the gap crossed."""
    rows = []
    for i in range(len(tr["length"])):
        length = int(tr["length"][i])
        pos, slot, obstacles = tr["pos"][i, : length + 1], tr["slot_of"][i, : length + 1], tr["obstacles"][i]
        dist, whole = wall_distances(pos, obstacles), (slot >= 0).all(axis=1)
        t_c, t_r = crossing_times(dist, whole)
        t_c = length if t_c is None else t_c
        t_r = -1 if t_r is None else t_r
        nearest = np.argsort(np.linalg.norm(obstacles - pos[t_c, 0], axis=1))[:2]
        rows.append({
            "episode": i, "layout_seed": int(tr["layout_seed"][i]), "t_cross": t_c, "t_release": t_r,
            "leader_wall_at_release": float(dist[t_r, 0]) if t_r >= 0 else np.nan,
            "module_across_before_release": bool((dist[t_r - 1] <= 0.0).any()) if t_r > 0 else False,
            "gap": float(np.linalg.norm(obstacles[nearest[0]] - obstacles[nearest[1]]) - 2.0 * r_o),
            **split_rejoin_stages(dist, whole),  # recorded_stages of the same steps, not measured again
        })
    return pd.DataFrame(rows)


def summary(df: pd.DataFrame) -> str:
    """The episodes whole before the wall, by gap width: how many release at it."""
    whole = df[df["assembled_before_wall"]]
    late = whole[~whole["released_at_wall"]]
    by_gap = pd.crosstab(pd.cut(whole["gap"], GAP_BINS), whole["released_at_wall"])
    lines = [f"{len(df)} episodes, {len(whole)} whole before the wall, "
             f"{len(late)} of them not released at it",
             f"  of those, a module across the line at the step before the release: "
             f"{int(late['module_across_before_release'].sum())}",
             f"  leader's distance from the wall at the release: released at it "
             f"{whole.loc[whole['released_at_wall'], 'leader_wall_at_release'].median():.3f} (median), "
             f"not {late['leader_wall_at_release'].median():.3f}",
             "whole before the wall, by surface gap (columns: released at it)", by_gap.to_string()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", nargs="?", type=Path, help="a saved model folder (model.json, weights.pt)")
    ap.add_argument("--trajectories", type=Path, help="a trajectories.npz instead of a model")
    ap.add_argument("--episodes", type=int, default=100, help="held-out layouts to record (default 100)")
    ap.add_argument("--out", type=Path, help="write the per-episode table here (CSV)")
    args = ap.parse_args(argv)
    if (args.model is None) == (args.trajectories is None):
        ap.error("give a model folder or --trajectories, not both")
    if args.trajectories is not None:
        tr = dict(np.load(args.trajectories))
        r_o = SimConfig().obstacle_radius
    else:
        from rruav_bench.algos.maddpg import Maddpg
        from rruav_bench.suite.evaluation import record_episodes

        saved = json.loads((args.model / "model.json").read_text())
        cfg = SimConfig.from_dict(saved["sim"])
        tr = record_episodes(Maddpg.load(args.model), cfg, "gate", heldout_seeds("gate", args.episodes))
        r_o = cfg.obstacle_radius
    df = release_table(tr, r_o)
    if args.out is not None:
        atomic_write_text(args.out, df.to_csv(index=False))
    print(summary(df))


if __name__ == "__main__":
    main()
