"""One env's episode: the plan made at its first observation and the control of every
step. :class:`Episode` is the leader's state machine (:class:`_Mode`: to the
rendezvous, wait, fly assembled, split, hold at the goal) with the commands of the
leader (route pursuit, the back-step and the vanilla pair release at a split) and of
the aux (docked: the leader's command or a leaving one; free: the desired command,
given way to modules of higher priority and passed through the command filter).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import TYPE_CHECKING

import numpy as np

from .frames import EnvFrame
from .geometry import clip_norm, rotate, unit
from .model import Model
from .moves import (
    FAN_SCALES,
    FAN_STEP_DEG,
    NEAR_ZERO,
    fan_command,
    field_waypoint,
    furthest_visible,
    segment_clear,
)
from .route import Field, assign_slots, formation_fields, plan_route
from .switch import COS_MARGIN, OBEY_MARGIN, obeying

if TYPE_CHECKING:
    from .config import PlannerConfig

UNREACHABLE_COST = 1e6
"""Assignment cost of a slot an aux cannot reach."""

# --- leader -----------------------------------------------------------------------------
ARRIVE_TOL = 1e-3
"""The leader is at a stop point of its route within this distance."""
PROGRESS_WINDOW = 40
"""Route points ahead of the last progress index searched for the leader's nearest point."""
BACKSTEP_POINTS = 10
"""The leader's back-step at a split aims at the route point this many points behind."""
LEADER_SCALES = (1.0, 0.5, 0.25, 0.1)
"""Fractions of the leader's command tried, in order, when its move is not clear."""

# --- aux --------------------------------------------------------------------------------
AHEAD_MARGIN = 0.05
"""While the leader crosses a narrow run alone, an aux less than this far ahead of it
(along its move) queues behind it."""
SIDESTEP_GAIN = 0.5
"""An aux that gives way moves sideways by this fraction of the speed it gives up."""
BLOCK_MARGIN = 0.005
"""An aux keeps this much beyond touching from modules of higher priority, when it can."""
VANILLA_PAIR_MEMBERS = 3
"""Vanilla model: with this many members left (leader and two aux) both aux leave at once."""
PAIR_ANGLES = (math.radians(95.0), math.radians(90.0), math.radians(100.0))
"""Opening angles from the leader's command tried for those two (both break away
between about 88° and 108° for unit commands and a release margin of 0.05)."""

_NONE = np.zeros((0, 2))


class _Mode(enum.IntEnum):
    """The leader's phase."""

    GOTO = 0  # to the stage's rendezvous
    WAIT = 1  # at the rendezvous until the aux are docked
    FLY = 2  # (assembled) to the stage's split point, or the goal
    SPLIT = 3  # release the docked aux
    HOLD = 4  # at the goal


@dataclasses.dataclass
class _Desire:
    """What a free aux wants this step."""

    command: np.ndarray
    direct: bool  # flies straight at its live slot
    cost: float  # cost to go (ranks the aux: lower goes first)
    docks: bool  # the command docks it this step


class Episode:
    """Plan and state of one env for one episode."""

    def __init__(self, f: EnvFrame, model: Model, pc: PlannerConfig) -> None:
        self.model, self.pc = model, pc
        self.obstacles = np.ascontiguousarray(f.obstacles, dtype=np.float64).reshape(-1, 2)
        self.offsets = f.offsets.copy()
        self.members = np.vstack([np.zeros((1, 2)), self.offsets])
        self.single = np.zeros((1, 2))
        self.rad = model.contact + pc.safety_margin
        self.grid, self.region, self.aux_cost, self.route = plan_route(
            f.pos, self.obstacles, self.offsets, self.members, model, pc
        )
        self.last = len(self.route.points) - 1
        self.n_look = max(1, round(pc.lookahead / self.grid.h))
        self.stage, self.prog, self.mode = 0, 0, _Mode.GOTO
        self.fields: dict[int, Field] = {}
        self.escort = -1
        self.final_assign: np.ndarray | None = None
        self.pair_commands: dict[int, np.ndarray] = {}
        self.assign = self._assign(0, f)
        # the no-docking guard: switch on, an aux docks only while obeying; off, on arrival
        # (then a slot may also close in on the aux by one leader step)
        guard_dist = model.dock_dist + OBEY_MARGIN if model.switch else np.inf
        guard_radius = model.capture + pc.dock_margin + (0.0 if model.switch else model.leader_step)
        cosine = float(model.cosine and model.switch)
        self.rule_guard = np.array(
            [cosine, 0.0, 0.0, guard_dist, model.dock_cos - COS_MARGIN, model.hover_eps, guard_radius]
        )

    # --- planning -------------------------------------------------------------------
    def _field(self, stage: int) -> Field:
        """The stage's per-slot cost-to-go fields (:func:`~.route.formation_fields`,
        computed once, on first use)."""
        if stage not in self.fields:
            rdv = self.route.points[self.route.rendezvous[stage]]
            self.fields[stage] = formation_fields(
                self.grid, rdv, self.members, self.offsets, self.aux_cost, self.model.module_radius
            )
        return self.fields[stage]

    def _slot_distance(self, fld: Field, slot: int, p: np.ndarray) -> float:
        """Distance from ``p`` to a slot target: straight if that move is clear of the
        cylinders, else the field's cost to go (:data:`UNREACHABLE_COST` if none)."""
        t = fld.targets[slot]
        if segment_clear(p[0], p[1], t[0], t[1], self.single, self.obstacles, self.rad):
            return float(np.linalg.norm(t - p))
        c = self.grid.cell(p)
        v = fld.dist[slot][c]
        return float(v + np.linalg.norm(p - self.grid.centre(c))) if np.isfinite(v) else UNREACHABLE_COST

    def _assign(self, stage: int, f: EnvFrame) -> np.ndarray:
        """Hungarian assignment of the aux to the stage's slots (minimum total
        :meth:`_slot_distance`); in the vanilla model, before a split, the aux with
        the longest assigned distance becomes the escort."""
        fld = self._field(stage)
        aux = f.pos[1:]
        cost = np.array([[self._slot_distance(fld, s, p) for s in range(len(fld.targets))] for p in aux])
        assign = assign_slots(cost)
        self.escort = -1
        if not self.model.switch and self.route.splits[stage] >= 0 and len(aux) > 1:
            self.escort = int(np.argmax(cost[np.arange(len(aux)), assign]))
        return assign

    # --- one step -------------------------------------------------------------------
    def act(self, f: EnvFrame, t: int) -> np.ndarray:
        """Actions ``(N, 2)`` for this env's observation at step ``t`` of the episode."""
        self._sync_assignment(f.slot_of)
        self._advance(f, t)
        a_lead = self._leader_command(f)
        out = np.zeros((self.model.n_aux + 1, 2))
        out[0] = a_lead
        out[1:] = self._aux_commands(f, a_lead)
        return out

    def _sync_assignment(self, slot_of: np.ndarray) -> None:
        """A docked aux owns its slot; the free aux that was assigned it takes the docked one's."""
        for j, s in enumerate(slot_of):
            if s >= 0 and self.assign[j] != s:
                other = np.flatnonzero(self.assign == s)
                if len(other):
                    self.assign[other[0]] = self.assign[j]
                self.assign[j] = s

    def _at(self, p: np.ndarray, idx: int) -> bool:
        return bool(np.linalg.norm(p - self.route.points[idx]) <= ARRIVE_TOL)

    def _stop(self) -> int:
        """Where the leader's assembled flight of this stage ends (split point or goal)."""
        s = self.route.splits[self.stage]
        return self.last if s < 0 else s

    def _advance(self, f: EnvFrame, t: int) -> None:
        """Mode transitions of the leader (several may happen in one step)."""
        p, docked = f.pos[0], f.slot_of >= 0
        if self.mode == _Mode.GOTO and self._at(p, self.route.rendezvous[self.stage]):
            self.mode, self.prog = _Mode.WAIT, self.route.rendezvous[self.stage]
        if self.mode == _Mode.WAIT:
            needed = np.ones(len(docked), dtype=bool)
            if self.escort >= 0:
                needed[self.escort] = False
            if docked[needed].all() or self._time_short(t):
                self.mode = _Mode.FLY
        if self.mode == _Mode.FLY and self._at(p, self._stop()):
            if self.route.splits[self.stage] < 0:
                self.mode = _Mode.HOLD
            else:
                self.mode = _Mode.SPLIT
                self.stage += 1
                self.assign = self._assign(self.stage, f)
        if self.mode == _Mode.SPLIT and not docked.any():
            self.mode = _Mode.GOTO

    def _time_short(self, t: int) -> bool:
        """Whether the leader must leave now to reach the goal in time."""
        r = self.route
        later = len(r.rendezvous) - 1 - self.stage
        need = (r.arc[-1] - r.arc[self.prog]) / self.model.leader_step
        need += later * self.pc.rendezvous_allowance + self.pc.time_margin
        return self.model.max_steps - t <= need

    def _crossing(self) -> bool:
        """Whether the leader flies alone through the narrow run before its rendezvous."""
        return self.mode == _Mode.GOTO and self.prog <= self.route.narrow_end[self.stage]

    # --- leader ---------------------------------------------------------------------
    def _footprint(self, slot_of: np.ndarray) -> np.ndarray:
        """Member offsets of the leader's current combination (leader first)."""
        return np.vstack([np.zeros((1, 2)), self.offsets[slot_of[slot_of >= 0]]])

    def _leader_command(self, f: EnvFrame) -> np.ndarray:
        """The leader's command for its mode, shortened if its move is not clear."""
        members = self._footprint(f.slot_of)
        a = self._leader_mode_command(f, members)
        p, step = f.pos[0], self.model.leader_step
        for scale in LEADER_SCALES:
            q = p + step * scale * a
            if segment_clear(p[0], p[1], q[0], q[1], members, self.obstacles, self.rad):
                return scale * a
        return np.zeros(2)

    def _leader_mode_command(self, f: EnvFrame, members: np.ndarray) -> np.ndarray:
        p = f.pos[0]
        if self.mode == _Mode.GOTO:
            return self._pursue(p, self.route.rendezvous[self.stage], members)
        if self.mode == _Mode.FLY:
            return self._pursue(p, self._stop(), members)
        if self.mode == _Mode.SPLIT:
            if not self.model.switch and len(members) == VANILLA_PAIR_MEMBERS:
                return self._pair_release(f, members)
            return self._backstep(p, members)
        if self.mode == _Mode.HOLD:
            return clip_norm(-p / self.model.leader_step)
        return np.zeros(2)  # WAIT

    def _pursue(self, p: np.ndarray, stop: int, members: np.ndarray) -> np.ndarray:
        """Pure pursuit of the route up to the route index ``stop`` (stopping there)."""
        r = self.route
        hi = max(self.prog, min(stop, self.prog + PROGRESS_WINDOW))
        self.prog += int(np.linalg.norm(r.points[self.prog : hi + 1] - p, axis=1).argmin())
        i1 = int(np.searchsorted(r.arc, r.arc[self.prog] + self.pc.lookahead, side="right")) - 1
        i1 = max(self.prog, min(stop, i1))
        j = furthest_visible(p[0], p[1], r.points, self.prog, i1, members, self.obstacles, self.rad)
        if j < 0:
            return np.zeros(2)
        w = r.points[j] - p
        d = float(np.linalg.norm(w))
        if d < NEAR_ZERO:
            return np.zeros(2)
        return w / d * min(1.0, d / self.model.leader_step)  # never past the checked point

    def _backstep_direction(self, p: np.ndarray) -> np.ndarray:
        """Unit vector back along the route from the leader's position."""
        r = self.route
        back = r.points[max(0, self.prog - BACKSTEP_POINTS)] - p
        if np.linalg.norm(back) < NEAR_ZERO:
            back = p - r.points[min(self.last, self.prog + 1)]
        return unit(back)

    def _backstep(self, p: np.ndarray, members: np.ndarray) -> np.ndarray:
        """The leader's command while the aux split off: back along the route at full
        speed (or the nearest clear direction)."""
        c = self._backstep_direction(p)
        cx, cy = fan_command(
            p[0], p[1], c[0], c[1], self.model.leader_step, members, self.obstacles, self.rad,
            0.0, 0.0, False, _NONE, self.rule_guard, FAN_SCALES[:1], _NONE, 0.0,
        )
        return np.array([cx, cy])

    def _pair_release(self, f: EnvFrame, members: np.ndarray) -> np.ndarray:
        """Vanilla model, leader and two docked aux: a leader command and two leaving
        commands (stored in ``pair_commands``) such that both aux break away (each more
        than ``magnet_hold`` + ``release_margin`` from the mean of the three) and every
        move is clear. The leader's direction is searched around its back-step, the
        aux open at ±:data:`PAIR_ANGLES` from it; nobody leaves if none is found."""
        m = self.model
        p = f.pos[0]
        docked = [int(i) for i in np.flatnonzero(f.slot_of >= 0)]
        base = math.atan2(*self._backstep_direction(p)[::-1])
        self.pair_commands = {}
        for k in range(2 * round(180.0 / FAN_STEP_DEG)):
            ang = base + (1 if k % 2 == 0 else -1) * ((k + 1) // 2) * math.radians(FAN_STEP_DEG)
            a = np.array([math.cos(ang), math.sin(ang)])
            q = p + m.leader_step * a
            if not segment_clear(p[0], p[1], q[0], q[1], members, self.obstacles, self.rad):
                continue
            for phi in PAIR_ANGLES:
                for first, second in (docked, docked[::-1]):
                    cmds = {first: rotate(a, phi), second: rotate(a, -phi)}
                    if self._pair_breaks(f, a, cmds):
                        self.pair_commands = cmds
                        return a
        return self._backstep(p, members)

    def _pair_breaks(self, f: EnvFrame, a: np.ndarray, cmds: dict[int, np.ndarray]) -> bool:
        m = self.model
        mean = (a + sum(cmds.values())) / VANILLA_PAIR_MEMBERS
        for i, c in cmds.items():
            if np.linalg.norm(c - mean) <= m.magnet_hold + self.pc.release_margin:
                return False
            p = f.pos[i + 1]
            q = p + m.aux_step * c
            if not segment_clear(p[0], p[1], q[0], q[1], self.single, self.obstacles, self.rad):
                return False
        return True

    # --- aux ------------------------------------------------------------------------
    def _aux_commands(self, f: EnvFrame, a_lead: np.ndarray) -> np.ndarray:
        """``(N-1, 2)``: docked aux send the leader's command (or leave, at a split);
        free aux, in order of priority, their filtered desired commands."""
        m = self.model
        out = np.tile(a_lead, (m.n_aux, 1))
        lead_next = f.pos[0] + m.leader_step * a_lead
        docked = f.slot_of >= 0
        if self.mode == _Mode.SPLIT:
            self._leaving_commands(f, a_lead, out)
        desires = {int(i): self._desire(int(i), f, a_lead, lead_next) for i in np.flatnonzero(~docked)}
        order = sorted(desires, key=lambda i: (desires[i].cost, i))
        moves = {int(j): m.aux_step * out[j] for j in np.flatnonzero(docked)}
        lead_move = lead_next - f.pos[0]
        occupied = set(f.slot_of[docked].tolist())
        free_slots = [s for s in range(m.n_aux) if s not in occupied]
        guard_all = (lead_next + self.offsets[free_slots]).reshape(-1, 2)
        for rank, i in enumerate(order):
            want = desires[i]
            c = want.command
            if not want.docks:
                others = self._higher(f, order[:rank], moves, lead_move, want.direct)
                c = self._give_way(i, c, f, others)
                guard = _NONE if want.direct else guard_all
                blockers = np.array([q + u for q, u, _ in others]).reshape(-1, 2)
                p = f.pos[i + 1]
                cx, cy = fan_command(
                    p[0], p[1], c[0], c[1], m.aux_step, self.single, self.obstacles, self.rad,
                    a_lead[0], a_lead[1], False, guard, self.rule_guard, FAN_SCALES,
                    blockers, 2.0 * m.module_radius + BLOCK_MARGIN,
                )
                c = np.array([cx, cy])
            out[i] = c
            moves[i] = m.aux_step * c
        return out

    def _may_dock(self, i: int) -> bool:
        """Aux dock only while the leader waits, flies assembled or holds at the goal."""
        return self.mode in (_Mode.WAIT, _Mode.FLY, _Mode.HOLD) and i != self.escort

    def _desire(self, i: int, f: EnvFrame, a_lead: np.ndarray, lead_next: np.ndarray) -> _Desire:
        """What free aux i wants: dock now, fly straight at its live slot, or follow its field."""
        m = self.model
        p = f.pos[i + 1]
        stage = self._target_stage(i)
        fld = self._field(stage)
        slot = self._slot_for(i, stage)
        live = f.pos[0] + self.offsets[slot]
        live_next = lead_next + self.offsets[slot]
        if self._may_dock(i) and np.linalg.norm(live - p) <= self.pc.direct_radius and segment_clear(
            p[0], p[1], live_next[0], live_next[1], self.single, self.obstacles, self.rad
        ):
            cost = float(np.linalg.norm(live - p))
            c = self._dock_command(p, live_next, a_lead)
            if c is not None:
                return _Desire(c, True, cost, True)
            return _Desire(clip_norm((live_next - p) / m.aux_step), True, cost, False)
        g = self.grid
        wx, wy, at_target, cost, ok = field_waypoint(
            p[0], p[1], fld.dist[slot], fld.nxt[slot], g.x0, g.y0, g.h, g.nx, g.ny, self.n_look,
            self.obstacles, self.rad, fld.targets[slot, 0], fld.targets[slot, 1],
        )
        if not ok:
            return _Desire(np.zeros(2), False, UNREACHABLE_COST, False)
        w = np.array([wx, wy]) - p
        c = clip_norm(w / m.aux_step) if at_target else unit(w)
        return _Desire(c, False, float(cost), False)

    def _target_stage(self, i: int) -> int:
        """The stage whose rendezvous aux i flies to (the escort: the last one)."""
        return len(self.route.rendezvous) - 1 if i == self.escort else self.stage

    def _slot_for(self, i: int, stage: int) -> int:
        """Aux i's slot at ``stage`` (a later stage, for the escort: its current one)."""
        if stage == self.stage:
            return int(self.assign[i])
        if self.final_assign is None:
            self.final_assign = self.assign.copy()
        return int(self.final_assign[i])

    def _dock_command(self, p: np.ndarray, slot_next: np.ndarray, a_lead: np.ndarray) -> np.ndarray | None:
        """A command that lands the aux at ``p`` within the capture radius (less
        ``dock_margin``) of its slot's next position and that the switch accepts;
        None if one step cannot do it."""
        m = self.model
        want = (slot_next - p) / m.aux_step
        c = obeying(want, a_lead, m) if m.switch else clip_norm(want)
        land = p + m.aux_step * c
        if np.linalg.norm(land - slot_next) > m.capture - self.pc.dock_margin:
            return None
        if not segment_clear(p[0], p[1], land[0], land[1], self.single, self.obstacles, self.rad):
            return None
        return c

    def _higher(self, f, higher, moves, lead_move, direct) -> list[tuple[np.ndarray, np.ndarray, bool]]:
        """Modules an aux gives way to: ``(position, planned move, is the leader)`` of the
        leader and the docked aux (unless the aux flies straight at its slot) and of the
        free aux ranked before it (``higher``)."""
        out: list[tuple[np.ndarray, np.ndarray, bool]] = []
        if not direct:
            out.append((f.pos[0], lead_move, True))
            out += [(f.pos[j + 1], moves[int(j)], False) for j in np.flatnonzero(f.slot_of >= 0)]
        out += [(f.pos[j + 1], moves[j], False) for j in higher]
        return out

    def _give_way(self, i, c, f, others) -> np.ndarray:
        """Drop the part of aux i's velocity, relative to each module in ``others``, that
        closes in on it within ``avoid_radius`` (fully at contact) and sidestep instead;
        while the leader crosses a narrow run, an aux behind it just waits."""
        m, pc = self.model, self.pc
        p = f.pos[i + 1]
        v = m.aux_step * np.asarray(c, dtype=np.float64)
        contact = 2.0 * m.module_radius
        queue = bool(others) and others[0][2] and self._queues_behind(p, f.pos[0], others[0][1])
        for q, u, is_leader in others:
            rel = q - p
            d = float(np.linalg.norm(rel))
            if d >= pc.avoid_radius or d < NEAR_ZERO:
                continue
            n = rel / d
            rn = float((v - u) @ n)
            if rn <= 0.0:
                continue
            if queue and is_leader:  # wait behind the leader: no closing, no sidestep
                v = v - rn * n
                continue
            w = min(1.0, (pc.avoid_radius - d) / max(pc.avoid_radius - contact, NEAR_ZERO))
            v = v - w * rn * n + SIDESTEP_GAIN * w * rn * np.array([n[1], -n[0]])
        return clip_norm(v / m.aux_step)

    def _queues_behind(self, p: np.ndarray, lead: np.ndarray, lead_move: np.ndarray) -> bool:
        """Whether an aux at ``p`` waits behind the leader: the leader crosses a narrow
        run alone and the aux is not clearly ahead of it (along its move)."""
        if not self._crossing() or np.linalg.norm(lead_move) < NEAR_ZERO:
            return False
        return float((p - lead) @ unit(lead_move)) < AHEAD_MARGIN

    def _leaving_commands(self, f: EnvFrame, a_lead: np.ndarray, out: np.ndarray) -> None:
        """Commands of the docked aux that split off this step (in place in ``out``)."""
        m = self.model
        docked = np.flatnonzero(f.slot_of >= 0)
        if m.switch:
            rule = np.array([float(m.cosine), m.release_dist + self.pc.release_margin,
                             m.release_cos - COS_MARGIN, 0.0, 0.0, m.hover_eps, 0.0])
            for i in docked:
                out[i] = self._leave_one(int(i), f, a_lead, rule)
            return
        members = len(docked) + 1
        if members > VANILLA_PAIR_MEMBERS:  # one at a time; the others keep the mean near a_lead
            thr = m.magnet_hold * members / (members - 1) + self.pc.release_margin
            rule = np.array([0.0, thr, 0.0, 0.0, 0.0, m.hover_eps, 0.0])
            out[docked[0]] = self._leave_one(int(docked[0]), f, a_lead, rule)
        elif members == VANILLA_PAIR_MEMBERS:  # the last two together (see _pair_release)
            for i, c in self.pair_commands.items():
                out[i] = c

    def _leave_one(self, i: int, f: EnvFrame, a_lead: np.ndarray, rule: np.ndarray) -> np.ndarray:
        """A leaving command for docked aux i, toward its next target, that passes the
        release test ``rule`` and moves clear; the leader's command (stay) if none."""
        want = self._desire(i, f, a_lead, f.pos[0] + self.model.leader_step * a_lead).command
        c = unit(want) if np.linalg.norm(want) > NEAR_ZERO else -unit(a_lead)
        p = f.pos[i + 1]
        cx, cy = fan_command(
            p[0], p[1], c[0], c[1], self.model.aux_step, self.single, self.obstacles, self.rad,
            a_lead[0], a_lead[1], True, _NONE, rule, FAN_SCALES[:1], _NONE, 0.0,
        )
        if cx == 0.0 and cy == 0.0:
            return a_lead.copy()
        return np.array([cx, cy])
