"""One held-out episode of a run's ``trajectories.npz`` as an animated GIF.

A function of the run folder only (``docs/results.md``); matplotlib (Agg canvas) and
Pillow are imported inside :func:`replay_gif`.
"""

from __future__ import annotations

from pathlib import Path

from rruav_bench.io import atomic_path
from rruav_bench.sim.config import SimConfig
from rruav_bench.suite.results import TRAJECTORIES_FILE, read_config, read_trajectories


def frame_steps(length: int, stride: int) -> list[int]:
    """The steps drawn for an episode of ``length`` steps: ``0, stride, ...`` and always ``length``."""
    steps = list(range(0, length + 1, stride))
    if steps[-1] != length:
        steps.append(length)
    return steps


def replay_gif(run_dir: str | Path, out_path: str | Path, episode: int = 0, fps: int = 20,
               stride: int = 2, dpi: int = 100) -> Path:
    """Write episode ``episode`` of ``run_dir/trajectories.npz`` as an animated GIF.

    One frame per :func:`frame_steps` step (every ``stride``-th, plus the last), each
    :func:`rruav_bench.envs.render.draw_scene` with the trails so far, at ``fps`` frames
    per second. Written atomically (a temporary ``.gif`` beside ``out_path``, then
    ``os.replace``).

    Raises:
        ValueError: no such run folder, a missing file, ``episode`` out of range, or
            ``fps`` / ``stride`` below 1.
    """
    import matplotlib.animation as animation
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from rruav_bench.envs.render import draw_scene

    run_dir, out_path = Path(run_dir), Path(out_path)
    if not run_dir.is_dir():
        raise ValueError(f"{run_dir}: no such run folder")
    if fps < 1 or stride < 1:
        raise ValueError(f"replay_gif: fps and stride must be >= 1, got fps={fps}, stride={stride}")
    meta = read_config(run_dir)
    cfg = SimConfig.from_dict(meta["sim_config"])
    traj = read_trajectories(run_dir)
    n_ep = len(traj["length"])
    if not 0 <= episode < n_ep:
        raise ValueError(f"{run_dir / TRAJECTORIES_FILE}: episode {episode} out of range; it holds "
                         f"{n_ep} episode(s)" + (f" (0..{n_ep - 1})" if n_ep else ""))
    length = int(traj["length"][episode])
    pos, slot_of = traj["pos"][episode], traj["slot_of"][episode]
    obstacles, goal = traj["obstacles"][episode], traj["goal"][episode]
    label = f"{meta['method']} on {meta['task']}, layout {int(traj['layout_seed'][episode])}"
    steps = frame_steps(length, stride)

    fig = Figure(figsize=(4.0, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()

    def draw(t: int) -> list:
        draw_scene(ax, pos[t], slot_of[t], obstacles, goal, cfg, trails=pos[: t + 1],
                   title=f"{label}\nt={t}/{length}")
        return []

    anim = animation.FuncAnimation(fig, draw, frames=steps, init_func=lambda: [], blit=False,
                                   repeat=False, cache_frame_data=False)
    with atomic_path(out_path, suffix=".gif") as tmp:  # Pillow picks the format from the suffix
        anim.save(tmp, writer=animation.PillowWriter(fps=fps), dpi=dpi)
    return out_path


__all__ = ["frame_steps", "replay_gif"]
