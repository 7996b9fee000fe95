"""Seeded task layouts (DESIGN §4): ``(task, seed, geometry) -> obstacles, goal, starts``.

A layout is a pure function of the task name, the seed and the geometry fields of
the :class:`~rruav_bench.sim.config.SimConfig` (``n_modules``, ``formation``,
``module_radius``, ``obstacle_radius``, ``sigma``, ``dock_tolerance``,
``goal_tolerance``); no other field changes it. All randomness comes from
``Generator(PCG64(SeedSequence([task_stream, seed])))`` with a fixed integer per task
(:data:`TASK_STREAMS`), so layouts are identical across processes and machines with
the same NumPy version. An invalid or infeasible draw is redrawn from the same
generator (at most :data:`MAX_DRAWS` times, then :class:`RuntimeError`).

Every layout satisfies, with r_u, r_o, σ the module radius, obstacle radius and
warning margin:

* obstacle centres inside the arena (a random field keeps whole cylinders inside:
  centres in ``[-1 + r_o, 1 - r_o]^2``);
* starts inside ``[-1 + r_u, 1 - r_u]^2``, pairwise at least ``2 r_u + σ`` apart,
  each at least ``r_o + r_u + σ`` from every obstacle, and undocked: no aux within
  ``dock_tolerance`` of any slot of the leader;
* the goal inside ``[-1 + r_u, 1 - r_u]^2``, at least ``r_o + r_u + σ`` from every
  obstacle and farther than ``goal_tolerance`` from the leader's start, and the
  assembled vehicle fits there: with its leader at the goal every slot is inside
  the arena and at least ``r_o + r_u + σ`` from every obstacle (else a goal near
  the edge could not be reached assembled: the "+" keeps its leader within 0.85);
* a single module can fly from the leader's start to the goal **and to every aux
  start** (so no aux is walled in): :func:`is_feasible`-style grid search, sound.

Choices the design leaves open (copied to docs/model.md):

* ``paper`` (N=5 ``plus``, K=12) and ``forest`` (N=5, K=24): obstacle centres
  uniform in ``[-1 + r_o, 1 - r_o]^2``, non-overlapping (centre distance
  ``>= 2 r_o``; sequential rejection, i.e. random sequential adsorption); leader
  start and goal uniform over the free part of ``[-1 + r_u, 1 - r_u]^2`` with the
  goal at least :data:`GOAL_MIN_DISTANCE` (1.0) from the leader's start; aux starts
  uniform in the disc of radius :data:`AUX_START_RADIUS` (0.5) around the leader
  (about 25 aux steps, assembly by t ≈ 50 as in the paper's Fig. 6(b)), drawn
  one after the other with rejection. Feasibility on a grid of
  :data:`RANDOM_RESOLUTION` (0.02): a layout whose only passages are narrower than
  that grid resolves is redrawn, a slight bias against very narrow passages.
* ``open`` (N=5, K=0): the same starts and goal, no obstacles.
* ``lab`` (N=4 ``square``, K=7): the practical experiment. Seven non-overlapping
  cylinders uniform in the vertical band ``|x| <= LAB_BAND_HALF_WIDTH`` (0.25)
  across the middle of the arena; the start side (left or right) is random; the
  leader starts at ``|x| >= LAB_START_MIN_X`` (0.55) on that side, the aux on that
  side at ``|x| >= LAB_AUX_MIN_X`` (0.45) within the 0.5 disc, the goal at
  ``|x| >= 0.55`` on the other side. Whether the square fits through the band is
  left to chance, and it always does: :func:`crossing_blocked` for the square was
  False on all of seeds 0–999, so ``lab`` tests flight through a sparse band, not a
  forced split (use ``gate`` for that).
* ``gate`` (N=5, K=12): a straight wall of 12 cylinders through ``(x0, 0)`` with
  ``x0`` uniform in ``[-0.2, 0.2]`` and tilt uniform in ``[-10°, 10°]`` from
  vertical. Along the wall, 2 or 3 (equally likely) of the 11 gaps, at random
  places, are wide, surface-to-surface uniform in :data:`GATE_WIDE_GAP`
  (0.13–0.27, inside the design's 0.12–0.28 with a margin: a module, 0.10 wide,
  passes with room for a coarse grid; the ``+``, 0.30 wide, is blocked for every
  tilt up to 10°, which holds for gaps up to 0.4 cos 10° − 0.1 ≈ 0.294); the two edge gaps
  (vertical distance from the end cylinder's surface to y = ±1) are uniform in
  ``[0, GATE_NARROW_GAP_MAX]`` (0.08) and the other gaps share the remaining
  length in proportion to uniform weights, each at most 0.08 (< 0.09, so no
  module passes them). Cylinders are listed bottom to top. Leader start on a
  random side at least :data:`GATE_LEADER_MIN_DISTANCE` (0.35) from the wall line,
  aux at least :data:`GATE_AUX_MIN_DISTANCE` (0.2) on the same side, goal at least
  0.35 on the other side. Each draw must pass :func:`crossing_blocked` for the
  formation (True) and for a module (False), and the module grid search at
  :data:`GATE_RESOLUTION` (0.01).

Seed streams: :func:`training_seed` draws seeds in ``[0, 2**31)``; the held-out
seeds of :func:`heldout_seeds` are ``2**31, 2**31 + 1, …`` (at most ``2**31`` of
them): disjoint by construction. The held-out seed numbers are the same for
every task; the layouts differ because the task stream enters the seed sequence.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from .config import SimConfig
from .feasibility import FOOTPRINTS as FOOTPRINTS
from .feasibility import (
    Geometry,
    blocked_for,
    crossing_blocked,
    geometry_of,
    grid_connected,
    grid_size,
    is_feasible,
)

__all__ = [
    "TASKS",
    "Layout",
    "TaskSpec",
    "crossing_blocked",
    "heldout_seeds",
    "is_feasible",
    "make_layout",
    "task_config",
    "task_spec",
    "training_seed",
]

# --- seeds -------------------------------------------------------------------------
TASK_STREAMS: dict[str, int] = {"paper": 0, "gate": 1, "open": 2, "forest": 3, "lab": 4}
"""Fixed integer per task, the first word of the layout seed sequence."""
TRAINING_SEED_END = 2**31
"""Training seeds lie in ``[0, TRAINING_SEED_END)``."""
HELDOUT_SEED_BASE = 2**31
"""Held-out seeds are ``HELDOUT_SEED_BASE + i``, ``0 <= i < MAX_HELDOUT``."""
MAX_HELDOUT = 2**31
MAX_DRAWS = 1000
"""Redraws of one layout before :func:`make_layout` gives up."""

# --- random fields (paper, forest, open, and the starts of every task) ---------
GOAL_MIN_DISTANCE = 1.0
"""Random fields: the goal is at least this far from the leader's start."""
AUX_START_RADIUS = 0.5
"""Aux starts are uniform in the disc of this radius around the leader's start."""
RANDOM_RESOLUTION = 0.02
"""Grid of the feasibility check of the random tasks (paper, forest, open, lab)."""
POSITION_CANDIDATES = 32
"""Candidates drawn at once for the leader start and for the goal."""
AUX_CANDIDATES_PER_MODULE = 8
"""Candidates drawn at once per aux start."""
OBSTACLE_CANDIDATES_PER_CYLINDER = 3
"""Candidates drawn at once per random obstacle."""

# --- lab -----------------------------------------------------------------------------
LAB_BAND_HALF_WIDTH = 0.25
"""Lab cylinders have ``|x| <= LAB_BAND_HALF_WIDTH``."""
LAB_START_MIN_X = 0.55
"""Lab: leader start and goal have ``|x| >= LAB_START_MIN_X`` on opposite sides."""
LAB_AUX_MIN_X = 0.45
"""Lab: aux starts have ``|x| >= LAB_AUX_MIN_X`` on the leader's side."""

# --- gate ----------------------------------------------------------------------------
GATE_MAX_TILT_DEG = 10.0
"""Gate wall tilt from vertical, uniform in ``[-GATE_MAX_TILT_DEG, GATE_MAX_TILT_DEG]``."""
GATE_X_JITTER = 0.2
"""Gate wall passes through ``(x0, 0)``, ``x0`` uniform in ``[-GATE_X_JITTER, GATE_X_JITTER]``."""
GATE_N_WIDE = (2, 3)
"""Number of wide gaps (inclusive range, uniform)."""
GATE_WIDE_GAP = (0.13, 0.27)
"""Surface-to-surface width of a wide gap along the wall (uniform)."""
GATE_NARROW_GAP_MAX = 0.08
"""Upper bound of every other gap, the two edge gaps included."""
GATE_LEADER_MIN_DISTANCE = 0.35
"""Leader start and goal: distance from the wall line, on opposite sides."""
GATE_AUX_MIN_DISTANCE = 0.2
"""Aux starts: distance from the wall line, on the leader's side."""
GATE_CANDIDATES = 16
"""Wall parameter sets drawn at once."""
GATE_RESOLUTION = 0.01
"""Grid of the gate's module feasibility check (resolves its narrowest wide gap)."""


# =====================================================================================
# Tasks
# =====================================================================================
@dataclass(frozen=True)
class TaskSpec:
    """One task of DESIGN §4.

    Attributes:
        name: Task name, a key of :data:`TASKS`.
        n_modules: N, the leader and N-1 aux.
        formation: Slot layout (a key of ``formation.FORMATIONS``).
        n_obstacles: K, the number of cylinders of every layout.
        description: One line on what the task tests.
    """

    name: str
    n_modules: int
    formation: str
    n_obstacles: int
    description: str


TASKS: dict[str, TaskSpec] = {
    spec.name: spec
    for spec in (
        TaskSpec("paper", 5, "plus", 12, "the paper's random dense layouts"),
        TaskSpec(
            "gate", 5, "plus", 12,
            "a near-vertical wall of cylinders whose gaps pass one module but not the '+'",
        ),
        TaskSpec("open", 5, "plus", 0, "no obstacles: assembly and combined flight only"),
        TaskSpec("forest", 5, "plus", 24, "a denser random field"),
        TaskSpec("lab", 4, "square", 7, "the practical experiment: 7 cylinders in a band"),
    )
}


def task_spec(task: str) -> TaskSpec:
    """The :class:`TaskSpec` of ``task``.

    Raises:
        ValueError: ``task`` is not one of :data:`TASKS`.
    """
    try:
        return TASKS[task]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown task {task!r}; allowed: {', '.join(TASKS)}"
        ) from None


def task_config(task: str, base: SimConfig | None = None, **overrides: object) -> SimConfig:
    """The :class:`SimConfig` of ``task``.

    ``n_modules`` and ``formation`` come from the task (unless overridden); every other
    field from ``base`` (default ``SimConfig()``), then ``overrides``.

    Raises:
        ValueError: unknown task, unknown override key or invalid value.
    """
    spec = task_spec(task)
    base = SimConfig() if base is None else base
    if not isinstance(base, SimConfig):
        raise TypeError(f"task_config: base must be a SimConfig, got {type(base).__name__}")
    data = {
        **base.to_dict(),
        "n_modules": spec.n_modules,
        "formation": spec.formation,
        **overrides,
    }
    return SimConfig.from_dict(data)


@functools.cache
def _default_config(task: str) -> SimConfig:
    return task_config(task)


# =====================================================================================
# Layout
# =====================================================================================
@dataclass(frozen=True, eq=False)
class Layout:
    """One layout. The arrays are read-only; ``==`` compares them exactly.

    Attributes:
        task: Task name.
        seed: Layout seed.
        obstacles: Cylinder centres, ``(K, 2)`` float64.
        goal: Goal of the leader, ``(2,)`` float64.
        starts: Start positions, ``(N, 2)`` float64, leader first, then aux in order.
    """

    task: str
    seed: int
    obstacles: np.ndarray
    goal: np.ndarray
    starts: np.ndarray

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Layout):
            return NotImplemented
        return (
            self.task == other.task
            and self.seed == other.seed
            and all(
                np.array_equal(getattr(self, f), getattr(other, f))
                for f in ("obstacles", "goal", "starts")
            )
        )

    __hash__ = None  # type: ignore[assignment]


def make_layout(task: str, seed: int, cfg: SimConfig | None = None) -> Layout:
    """The layout of ``task`` for ``seed``: pure and deterministic.

    Args:
        task: A key of :data:`TASKS`.
        seed: A non-negative integer (training seeds ``< 2**31``, held-out seeds above).
        cfg: Geometry (only the fields listed in the module docstring matter); defaults
            to ``task_config(task)``. ``cfg.n_modules`` sets the number of starts.

    Returns:
        The :class:`Layout`; same ``(task, seed, geometry)`` gives bit-identical arrays.

    Raises:
        ValueError: unknown task or invalid seed.
        RuntimeError: no valid layout in :data:`MAX_DRAWS` draws (never for the defaults).
    """
    spec = task_spec(task)
    seed = check_seed(seed)
    geom = geometry_of(_default_config(task) if cfg is None else cfg)
    if task == "gate":
        _check_gate_formation(geom)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([TASK_STREAMS[task], seed])))
    draw = _DRAWERS[task]
    for _ in range(MAX_DRAWS):
        drawn = draw(rng, spec, geom)
        if drawn is not None:
            obstacles, goal, starts = drawn
            for a in drawn:
                a.setflags(write=False)
            return Layout(task, seed, obstacles, goal, starts)
    raise RuntimeError(
        f"make_layout: no valid layout for task {task!r}, seed {seed} in {MAX_DRAWS} draws "
        f"(geometry: {geom.footprint.shape[0]} modules, r_u={geom.r_u}, "
        f"r_o={geom.r_o}, sigma={geom.sigma})"
    )


def _check_gate_formation(geom: Geometry) -> None:
    """The gate is built to block the assembled vehicle: it must be taller than
    the widest gap, else no draw can ever be accepted."""
    height = float(np.ptp(geom.footprint[:, 1])) + 2.0 * geom.r_u
    if height <= GATE_WIDE_GAP[1]:
        raise ValueError(
            f"task 'gate': the assembled vehicle is {height:.2f} tall, no taller than the widest "
            f"gate gap ({GATE_WIDE_GAP[1]}), so no wall can block it; use formation='plus'"
        )


def check_seed(seed: object, name: str = "layout seed") -> int:
    """``seed`` as an int; a ``ValueError`` naming ``name`` unless it is a
    non-negative integer (bools refused). Shared with :class:`Sim`."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name}: expected a non-negative integer, got {seed!r}")
    return int(seed)


# --- drawers: one attempt each, None when the draw is rejected ---------------------------
_Drawn = tuple[np.ndarray, np.ndarray, np.ndarray]
_NO_PLANES = np.array([[0.0, 0.0, -1.0]] * 3)  # 0·x + 0·y >= -1: no constraint


def _draw_field(rng: np.random.Generator, spec: TaskSpec, geom: Geometry) -> _Drawn | None:
    """paper / forest / open: uniform non-overlapping cylinders, random starts and goal."""
    lim = 1.0 - geom.r_o
    obstacles = _random_cylinders(rng, spec.n_obstacles, geom, (-lim, lim), (-lim, lim))
    if obstacles is None:
        return None
    return _finish(rng, geom, obstacles, _NO_PLANES, GOAL_MIN_DISTANCE, RANDOM_RESOLUTION)


def _draw_lab(rng: np.random.Generator, spec: TaskSpec, geom: Geometry) -> _Drawn | None:
    """lab: cylinders in a vertical band, start on one side, goal on the other."""
    lim = 1.0 - geom.r_o
    band = (-LAB_BAND_HALF_WIDTH, LAB_BAND_HALF_WIDTH)
    obstacles = _random_cylinders(rng, spec.n_obstacles, geom, band, (-lim, lim))
    if obstacles is None:
        return None
    side = 1.0 if rng.random() < 0.5 else -1.0
    planes = np.array(
        [[side, 0.0, LAB_START_MIN_X], [side, 0.0, LAB_AUX_MIN_X], [-side, 0.0, LAB_START_MIN_X]]
    )
    return _finish(rng, geom, obstacles, planes, 0.0, RANDOM_RESOLUTION)


def _draw_gate(rng: np.random.Generator, spec: TaskSpec, geom: Geometry) -> _Drawn | None:
    """gate: a tilted wall with 2-3 module-wide gaps, start and goal on opposite sides."""
    wall = _gate_wall(rng, spec.n_obstacles, geom)
    if wall is None:
        return None
    obstacles, x0, theta = wall
    if not blocked_for(obstacles, geom, "formation") or blocked_for(obstacles, geom, "module"):
        return None
    side = 1.0 if rng.random() < 0.5 else -1.0
    nx, ny = side * math.cos(theta), -side * math.sin(theta)  # unit normal towards the start
    offset = nx * x0  # signed distance of p from the wall line: nx·p_x + ny·p_y − offset
    planes = np.array(
        [
            [nx, ny, offset + GATE_LEADER_MIN_DISTANCE],
            [nx, ny, offset + GATE_AUX_MIN_DISTANCE],
            [-nx, -ny, -offset + GATE_LEADER_MIN_DISTANCE],
        ]
    )
    return _finish(rng, geom, obstacles, planes, 0.0, GATE_RESOLUTION)


_DRAWERS = {"paper": _draw_field, "forest": _draw_field, "open": _draw_field,
            "lab": _draw_lab, "gate": _draw_gate}


def _random_cylinders(
    rng: np.random.Generator,
    k: int,
    geom: Geometry,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
) -> np.ndarray | None:
    """``k`` uniform centres in the box, pairwise ``>= 2 r_o`` apart: ``(k, 2)`` or None."""
    if k == 0:
        return np.zeros((0, 2))
    u = rng.random((OBSTACLE_CANDIDATES_PER_CYLINDER * k, 2))
    box = np.array([x_range[0], x_range[1], y_range[0], y_range[1]])
    centres = _separated_in_box(u, box, k, 2.0 * geom.r_o)
    return centres if centres.shape[0] == k else None


def _finish(
    rng: np.random.Generator,
    geom: Geometry,
    obstacles: np.ndarray,
    planes: np.ndarray,
    goal_min_distance: float,
    resolution: float,
) -> _Drawn | None:
    """Draw starts and goal for ``obstacles`` and check reachability; None if rejected.

    ``planes`` (3, 3): half-planes ``a x + b y >= c`` for the leader, the aux and the goal.
    """
    n_aux = geom.slots.shape[0]
    u = rng.random((2 * POSITION_CANDIDATES + AUX_CANDIDATES_PER_MODULE * n_aux, 2))
    ok, starts, goal = _place_modules(
        obstacles, u, POSITION_CANDIDATES, AUX_START_RADIUS, geom.slots, planes,
        geom.params, goal_min_distance,
    )
    if not ok:
        return None
    if len(obstacles):  # a sound grid path from the leader's start to every aux start and the goal
        # (called from Python, not from a kernel here: numba's cache does not see
        # changes to a kernel of another module)
        targets = np.vstack([starts[1:], goal[None]])  # near targets first
        if not grid_connected(obstacles, geom.params[5], geom.module_rect, grid_size(resolution),
                               starts[0], targets):
            return None
    return (obstacles, goal, starts)


def _gate_wall(
    rng: np.random.Generator, k: int, geom: Geometry
) -> tuple[np.ndarray, float, float] | None:
    """Draw :data:`GATE_CANDIDATES` wall parameter sets, build the first valid one.

    Returns:
        ``(centres (k, 2) bottom to top, x0, tilt in radians)``, or None.
    """
    n_gaps = k - 1
    u = rng.random((GATE_CANDIDATES, 5 + GATE_N_WIDE[1] + 2 * n_gaps))
    ok, centres, x0, theta = _gate_wall_from(
        u, k, geom.r_o, math.radians(GATE_MAX_TILT_DEG), GATE_X_JITTER,
        GATE_N_WIDE[0], GATE_N_WIDE[1], GATE_WIDE_GAP[0], GATE_WIDE_GAP[1], GATE_NARROW_GAP_MAX,
    )
    return (centres, x0, theta) if ok else None


# =====================================================================================
# Seed streams
# =====================================================================================
def training_seed(rng: np.random.Generator, size: int | None = None) -> int | np.ndarray:
    """Draw layout seeds from the training range ``[0, 2**31)``.

    Args:
        rng: The caller's generator.
        size: None for one seed (a Python ``int``), else the number of seeds.

    Returns:
        One seed, or ``(size,)`` int64 seeds.
    """
    seeds = rng.integers(0, TRAINING_SEED_END, size=size, dtype=np.int64)
    return int(seeds) if size is None else seeds


def heldout_seeds(task: str, n: int = 100) -> np.ndarray:
    """The fixed evaluation seeds of ``task``: ``2**31, 2**31 + 1, …, 2**31 + n − 1``.

    Disjoint from the training range ``[0, 2**31)`` by construction. The numbers are the
    same for every task (the task enters the layout's seed sequence separately).

    Args:
        task: A key of :data:`TASKS` (validated).
        n: Number of seeds, ``0 <= n <= 2**31``.

    Returns:
        ``(n,)`` int64 seeds.
    """
    task_spec(task)
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or not (
        0 <= n <= MAX_HELDOUT
    ):
        raise ValueError(f"heldout_seeds: n must be an integer in [0, {MAX_HELDOUT}], got {n!r}")
    return np.arange(HELDOUT_SEED_BASE, HELDOUT_SEED_BASE + int(n), dtype=np.int64)


VALIDATION_SEED_BASE = HELDOUT_SEED_BASE + MAX_HELDOUT  # 2**32: past every held-out seed


def validation_seeds(task: str, n: int = 50) -> np.ndarray:
    """The fixed validation seeds of ``task``: ``2**32, …, 2**32 + n − 1``, the layouts a
    run's policy is scored on during training (its held-out learning curve).

    Disjoint from the training range ``[0, 2**31)`` and from every held-out seed
    (``[2**31, 2**32)``) by construction, so the curve never sees a test layout.
    """
    task_spec(task)
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or not 0 <= n <= 2**31:
        raise ValueError(f"validation_seeds: n must be an integer in [0, 2^31], got {n!r}")
    return np.arange(VALIDATION_SEED_BASE, VALIDATION_SEED_BASE + int(n), dtype=np.int64)


# =====================================================================================
# Numba kernels
# =====================================================================================
@numba.njit(cache=True)
def _separated_in_box(u: np.ndarray, box: np.ndarray, n_want: int, min_dist: float) -> np.ndarray:
    """The first ``n_want`` of the candidates ``box`` ∘ ``u`` (M, 2) pairwise ``>= min_dist``.

    ``u`` holds uniforms in [0, 1), mapped to ``[box[0], box[1]] x [box[2], box[3]]``;
    candidates are accepted greedily in order (sequential rejection). Returns ``(<= n_want, 2)``.
    """
    out = np.empty((n_want, 2))
    k = 0
    d2 = min_dist * min_dist
    for i in range(u.shape[0]):
        if k == n_want:
            break
        x = box[0] + (box[1] - box[0]) * u[i, 0]
        y = box[2] + (box[3] - box[2]) * u[i, 1]
        ok = True
        for j in range(k):
            if (x - out[j, 0]) ** 2 + (y - out[j, 1]) ** 2 < d2:
                ok = False
                break
        if ok:
            out[k, 0], out[k, 1] = x, y
            k += 1
    return out[:k]


@numba.njit(cache=True)
def _gate_wall_from(
    u: np.ndarray,
    n_cyl: int,
    r_o: float,
    max_tilt: float,
    x_jitter: float,
    n_wide_lo: int,
    n_wide_hi: int,
    wide_lo: float,
    wide_hi: float,
    narrow_max: float,
) -> tuple[bool, np.ndarray, float, float]:
    """The first valid gate wall among the candidate rows of ``u`` (B, 5 + n_wide_hi + 2 G).

    Row: tilt, x0, bottom and top edge gap, number of wide gaps, ``n_wide_hi`` uniforms
    choosing the wide gaps (partial Fisher-Yates over the G = n_cyl − 1 gaps), G wide
    widths, G weights of the narrow gaps. The wall length fixes the sum of the gaps; the
    narrow ones share what the wide ones leave in proportion to their weights, and the
    row is rejected if that is negative or a narrow gap exceeds ``narrow_max``.

    Returns:
        ``(ok, centres (n_cyl, 2) bottom to top, x0, tilt)``.
    """
    n_gaps = n_cyl - 1
    centres = np.zeros((n_cyl, 2))
    gaps = np.empty(n_gaps)
    is_wide = np.zeros(n_gaps, np.bool_)
    perm = np.arange(n_gaps)
    base = 5 + n_wide_hi
    for b in range(u.shape[0]):
        row = u[b]
        theta = max_tilt * (2.0 * row[0] - 1.0)
        x0 = x_jitter * (2.0 * row[1] - 1.0)
        e_bottom, e_top = narrow_max * row[2], narrow_max * row[3]
        n_wide = n_wide_lo + min(int(row[4] * (n_wide_hi - n_wide_lo + 1)), n_wide_hi - n_wide_lo)
        for g in range(n_gaps):
            perm[g], is_wide[g] = g, False
        for i in range(n_wide):
            j = i + min(int(row[5 + i] * (n_gaps - i)), n_gaps - i - 1)
            perm[i], perm[j] = perm[j], perm[i]
            is_wide[perm[i]] = True
        wide_sum, weight_sum = 0.0, 0.0
        for g in range(n_gaps):
            if is_wide[g]:
                gaps[g] = wide_lo + (wide_hi - wide_lo) * row[base + g]
                wide_sum += gaps[g]
            else:
                weight_sum += row[base + n_gaps + g]
        span = (2.0 * (1.0 - r_o) - e_bottom - e_top) / math.cos(theta)
        narrow_total = span - n_gaps * 2.0 * r_o - wide_sum
        if narrow_total < 0.0 or weight_sum <= 0.0:
            continue
        ok = True
        for g in range(n_gaps):
            if not is_wide[g]:
                gaps[g] = narrow_total * row[base + n_gaps + g] / weight_sum
                ok = ok and gaps[g] <= narrow_max
        if not ok:
            continue
        s = -(1.0 - r_o - e_bottom) / math.cos(theta)
        for i in range(n_cyl):
            centres[i, 0] = x0 + s * math.sin(theta)
            centres[i, 1] = s * math.cos(theta)
            if i < n_gaps:
                s += gaps[i] + 2.0 * r_o
        return True, centres, x0, theta
    return False, centres, 0.0, 0.0


@numba.njit(cache=True)
def formation_fits(
    x: float, y: float, slots: np.ndarray, obstacles: np.ndarray, lim: float, clear: float
) -> bool:
    """The assembled vehicle with its leader at (x, y): every slot inside
    ``[-lim, lim]^2`` and ``>= clear`` from every obstacle (the goal must be
    reachable assembled; ``Sim`` docks an assembled start only where it holds)."""
    c2 = clear * clear
    for f in range(slots.shape[0]):
        px, py = x + slots[f, 0], y + slots[f, 1]
        if px < -lim or px > lim or py < -lim or py > lim:
            return False
        for k in range(obstacles.shape[0]):
            if (px - obstacles[k, 0]) ** 2 + (py - obstacles[k, 1]) ** 2 < c2:
                return False
    return True


@numba.njit(cache=True)
def _point_ok(
    x: float, y: float, obstacles: np.ndarray, plane: np.ndarray, lim: float, clear: float
) -> bool:
    """Inside ``[-lim, lim]^2``, in the half-plane, ``>= clear`` from every obstacle."""
    if x < -lim or x > lim or y < -lim or y > lim:
        return False
    if plane[0] * x + plane[1] * y < plane[2]:
        return False
    c2 = clear * clear
    for k in range(obstacles.shape[0]):
        dx = x - obstacles[k, 0]
        dy = y - obstacles[k, 1]
        if dx * dx + dy * dy < c2:
            return False
    return True


@numba.njit(cache=True)
def _place_modules(
    obstacles: np.ndarray,
    u: np.ndarray,
    n_pos: int,
    aux_radius: float,
    slots: np.ndarray,
    planes: np.ndarray,
    params: np.ndarray,
    goal_min: float,
) -> tuple[bool, np.ndarray, np.ndarray]:
    """First valid leader, goal and aux among the candidates of ``u`` (rejection in order).

    Returns:
        ``(ok, starts (N, 2), goal (2,))``.
    """
    lim, clear, sep, dock_tol, goal_tol = params[0], params[1], params[2], params[3], params[4]
    n_aux = slots.shape[0]
    starts = np.zeros((n_aux + 1, 2))
    goal = np.zeros(2)
    found = False
    for i in range(n_pos):
        x, y = (2.0 * u[i, 0] - 1.0) * lim, (2.0 * u[i, 1] - 1.0) * lim
        if _point_ok(x, y, obstacles, planes[0], lim, clear):
            starts[0, 0], starts[0, 1] = x, y
            found = True
            break
    if not found:
        return False, starts, goal
    lx, ly = starts[0, 0], starts[0, 1]
    found = False
    for i in range(n_pos, 2 * n_pos):
        gx, gy = (2.0 * u[i, 0] - 1.0) * lim, (2.0 * u[i, 1] - 1.0) * lim
        d = math.sqrt((gx - lx) ** 2 + (gy - ly) ** 2)
        if (d >= goal_min and d > goal_tol and _point_ok(gx, gy, obstacles, planes[2], lim, clear)
                and formation_fits(gx, gy, slots, obstacles, lim, clear)):
            goal[0], goal[1] = gx, gy
            found = True
            break
    if not found:
        return False, starts, goal
    k = 1
    for i in range(2 * n_pos, u.shape[0]):
        if k == n_aux + 1:
            break
        r, a = aux_radius * math.sqrt(u[i, 0]), 2.0 * math.pi * u[i, 1]
        px, py = lx + r * math.cos(a), ly + r * math.sin(a)
        if not _point_ok(px, py, obstacles, planes[1], lim, clear):
            continue
        ok = True
        for j in range(k):
            if (px - starts[j, 0]) ** 2 + (py - starts[j, 1]) ** 2 < sep * sep:
                ok = False
                break
        for f in range(n_aux):
            if (px - lx - slots[f, 0]) ** 2 + (py - ly - slots[f, 1]) ** 2 <= dock_tol * dock_tol:
                ok = False
                break
        if ok:
            starts[k, 0], starts[k, 1] = px, py
            k += 1
    return k == n_aux + 1, starts, goal

