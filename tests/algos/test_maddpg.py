"""MADDPG (DMADDPG and vanilla MADDPG): it learns, deterministically; save and
load round-trip; bad configurations and foreign checkpoints are refused."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
import torch

from rruav_bench.algos.maddpg import Maddpg, MaddpgConfig
from rruav_bench.sim import heldout_seeds, slot_offsets, task_config
from rruav_bench.suite.evaluation import evaluate

SIM = task_config("open", n_modules=2, formation="line", max_steps=60)
SMALL = MaddpgConfig(hidden=(64, 64), num_envs=16, learning_starts=1000, batch_size=256, gradient_steps=2)
SEEDS = heldout_seeds("open", 20)


class RandomPolicy:
    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def predict(self, obs, deterministic=True):
        return self.rng.uniform(-1, 1, (obs[0].shape[0], 2, 2))


@pytest.fixture(scope="module")
def trained() -> Maddpg:
    return Maddpg(SMALL, SIM, "open", seed=0).learn(12_000)


def test_learns_clearly_above_random_and_deterministically(trained):
    random_return = evaluate(RandomPolicy(), SIM, "open", SEEDS)["return"].mean()
    learned = evaluate(trained, SIM, "open", SEEDS)
    # measured: random -4.90, trained -3.29 (12k transitions, ~10 s)
    assert learned["return"].mean() > random_return + 1.0
    again = evaluate(Maddpg(SMALL, SIM, "open", seed=0).learn(12_000), SIM, "open", SEEDS)
    pd.testing.assert_frame_equal(learned, again)
    # 750 steps of 16 envs; updates from step 63 (1008 transitions) on, 2 per step
    assert len(trained.episodes) == (750 // 60) * 16 and trained.n_updates == (750 - 62) * 2


def test_save_load_predict_identical(trained, tmp_path):
    trained.save(tmp_path / "ckpt")
    assert json.loads((tmp_path / "ckpt" / "model.json").read_text())["task"] == "open"
    loaded = Maddpg.load(tmp_path / "ckpt", task="open", sim_cfg=SIM)
    obs = trained.sim.reset(seed=3)[0]
    np.testing.assert_array_equal(trained.predict(obs), loaded.predict(obs))


def test_load_refuses_foreign_checkpoints(trained, tmp_path):
    trained.save(tmp_path / "ckpt")
    with pytest.raises(ValueError, match="for task 'open', not 'gate'"):
        Maddpg.load(tmp_path / "ckpt", task="gate")
    with pytest.raises(ValueError, match="2 agents, the env has 5"):
        Maddpg.load(tmp_path / "ckpt", sim_cfg=task_config("open"))
    (tmp_path / "ckpt" / "weights.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"weights\.pt: cannot load"):
        Maddpg.load(tmp_path / "ckpt")
    with pytest.raises(ValueError, match="not a MADDPG checkpoint"):
        Maddpg.load(tmp_path / "nothing")


@pytest.mark.parametrize(
    "variant",
    [dict(actor_output="none"), dict(action_l2_docked=0.02),
     dict(actor_smoothing=0.2), dict(n_step=3), dict(action_smoothness=0.02),
     dict(actor_average_tau=0.01),
     dict(demo_episodes=2, demo_bc=1.0, demo_pretrain_updates=3), dict(demo_episodes=2, demo_q_filter=False),
     dict(obs_sort_obstacles=True)],
)
def test_variants_train(variant):
    cfg = MaddpgConfig.from_dict({**SMALL.to_dict(), **variant, "learning_starts": 64})
    m = Maddpg(cfg, task_config("open", max_steps=20), "open", seed=1).learn(320)
    assert m.n_updates > 0
    assert np.isfinite(m.train_step()["train/critic_loss"])


def test_vanilla_maddpg_is_the_same_learner_on_the_switch_off_env():
    m = Maddpg(MaddpgConfig.from_dict({**SMALL.to_dict(), "learning_starts": 64}),
               SIM.replace(leader_switch=False), "open", seed=0).learn(320)
    assert not m.sim.cfg.leader_switch and m.n_updates > 0


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ({"hiden": [64]}, r"MaddpgConfig: unknown key\(s\) 'hiden'"),
        ({"hidden": [64.5]}, r"MaddpgConfig\.hidden: expected a list of integers"),
        ({"hidden": []}, r"MaddpgConfig\.hidden"),
        ({"gamma": 1.5}, r"MaddpgConfig\.gamma: 1\.5 is out of range; allowed: \[0, 1\]"),
        ({"batch_size": 0}, r"MaddpgConfig\.batch_size"),
        ({"lr_actor": "fast"}, r"MaddpgConfig\.lr_actor: expected a number"),
        ({"actor_output": "sigmoid"}, r"MaddpgConfig\.actor_output: 'sigmoid' is not allowed"),
        ({"device": "tpu"}, r"MaddpgConfig\.device"),
        ({"tau": float("nan")}, r"MaddpgConfig\.tau: expected a finite number"),
        ({"n_step": 0}, r"MaddpgConfig\.n_step: 0 is out of range; allowed: \[1, inf\)"),
        ({"actor_average_tau": 2}, r"MaddpgConfig\.actor_average_tau: 2 is out of range; allowed: \[0, 1\]"),
        ({"demo_fraction": 1.0}, r"MaddpgConfig\.demo_fraction: 1\.0 is out of range; allowed: \(0, 1\)"),
        ({"demo_pretrain_updates": 5}, r"MaddpgConfig\.demo_pretrain_updates: 5 .*0 without demo_episodes"),
    ],
)
def test_bad_config(bad, match):
    with pytest.raises(ValueError, match=match):
        MaddpgConfig.from_dict(bad)


def test_a_removed_option_reads_when_off_and_is_refused_when_on(tmp_path):
    """``MaddpgConfig.removed``: a configuration written while ``obs_zoom`` and the
    others existed still reads with them off (and matches this version's), and one
    that used one names the commit to check out."""
    recorded = {**SMALL.to_dict(), "obs_zoom": 0.0, "noise_per_env": "same", "lr_final_fraction": 1.0,
                "critic_input": "observations", "share_aux_params": False, "obs_flags": False}
    assert MaddpgConfig.from_dict(MaddpgConfig.drop_removed(recorded)) == SMALL
    with pytest.raises(ValueError, match=r"unknown key\(s\) 'critic_input', 'lr_final_fraction', 'noise_"):
        MaddpgConfig.from_dict(recorded)  # what drop_removed is for
    with pytest.raises(ValueError, match=r"MaddpgConfig\.obs_zoom: 0\.1 is an option removed after commit "
                                         r"5fcfe2e .*check out 5fcfe2e"):
        MaddpgConfig.drop_removed({**recorded, "obs_zoom": 0.1})
    with pytest.raises(ValueError, match=r"MaddpgConfig\.share_aux_params: True is an option removed after "
                                         r"commit 5118067"):
        MaddpgConfig.drop_removed({**recorded, "share_aux_params": True})
    # a model saved with the removed keys (as every model.json before the removal) loads
    Maddpg(SMALL, SIM, "open", seed=0).save(tmp_path / "old")
    meta = json.loads((tmp_path / "old" / "model.json").read_text())
    meta["maddpg"].update(docked_target="zero", action_l2=0.0, action_l2_aux=0.0, action_l2_leader=0.0)
    (tmp_path / "old" / "model.json").write_text(json.dumps(meta))
    assert Maddpg.load(tmp_path / "old").cfg == SMALL


def test_wall_clock_budget_stops_training():
    cfg = MaddpgConfig.from_dict({**SMALL.to_dict(), "learning_starts": 64})
    m = Maddpg(cfg, SIM, "open", seed=0)
    m.learn(10**12, max_seconds=1.0)
    assert 0 < m.num_timesteps < 10**12


def test_docked_aux_are_read_from_their_observations():
    """What ``action_l2_docked`` penalises: exactly the aux the simulator has docked."""
    import torch

    from rruav_bench.sim import Sim
    from rruav_bench.sim.heuristic import HomingPolicy

    cfg = task_config("open")
    model = Maddpg(MaddpgConfig(hidden=(8,), num_envs=2, buffer_size=100), cfg, "open")
    sim = Sim(cfg, "open", num_envs=8, seed=1)
    policy = HomingPolicy(cfg, 0)
    obs, _ = sim.reset()
    seen_docked = seen_free = 0
    for _ in range(120):
        obs, *_ = sim.step(policy.act(obs))
        got = model.docked(torch.from_numpy(model.pad(obs))[:, 1:]).numpy()
        truth = sim.state.slot_of >= 0
        np.testing.assert_array_equal(got, truth)
        seen_docked += truth.sum()
        seen_free += (~truth).sum()
    assert seen_docked > 100 and seen_free > 100  # both cases were checked


def test_docked_penalty_by_hand():
    """``action_l2_docked``: the squared command of docked aux, nothing for undocked aux."""
    import torch

    from rruav_bench.sim import Sim
    from rruav_bench.sim.observations import observations

    cfg = task_config("open")
    sim = Sim(cfg, "open", num_envs=2, seed=1)
    sim.reset()
    # aux 1 docked on slot 0 in both envs
    sim.state.pos[:, 1] = sim.state.pos[:, 0] + slot_offsets(cfg.formation, cfg.module_radius)[0]
    sim.state.slot_of[:, 0] = 0
    obs = observations(sim.state, cfg)
    model = Maddpg(MaddpgConfig(hidden=(8,), num_envs=2, buffer_size=100), cfg, "open")
    obs_a = torch.from_numpy(model.pad(obs)).transpose(0, 1)  # (N, B, d)
    assert model.docked(obs_a[1:]).tolist() == [[True, True], [False, False], [False, False], [False, False]]
    mu = torch.zeros(5, 2, 2)
    mu[0] = torch.tensor([[1.0, 1.0], [0.5, 0.0]])  # the leader's commands in the two envs
    mu[1] = torch.tensor([[1.0, 0.0], [0.0, 0.0]])  # the docked aux
    mu[2:] = 0.9  # undocked aux: never penalised
    assert model.docked_penalty(mu, obs_a).item() == pytest.approx((1.0 + 0.0) / 2)


@pytest.mark.parametrize("extra", [{"actor_smoothing": 0.2}, {"n_step": 3, "action_smoothness": 0.02},
                                   {"actor_average_tau": 0.01}, {"demo_episodes": 2, "demo_bc": 1.0}])
def test_a_checkpoint_resumes_the_actor_smoothing_stream(tmp_path, extra):
    """``actor_smoothing`` draws from the learner's own torch generator, and n-step
    returns read the buffer's step stamps; the checkpoint carries both: a resumed
    learner ends with the same weights."""
    import torch

    cfg = MaddpgConfig.from_dict({**SMALL.to_dict(), "learning_starts": 64, **extra})
    sim = task_config("open", max_steps=20)
    m = Maddpg(cfg, sim, "open", seed=4).learn(320)
    m.save_checkpoint(tmp_path / "ckpt")
    m.learn(640)
    resumed = Maddpg.load_checkpoint(tmp_path / "ckpt").learn(640)
    assert resumed.n_updates == m.n_updates > 0
    for name in m.network_names():
        for a, b in zip(getattr(m, name).parameters(), getattr(resumed, name).parameters(), strict=True):
            assert torch.equal(a, b), name


def test_each_critic_sees_the_input_of_eq_3():
    """``q_values`` against critic inputs built by hand: critic i sees ``[all
    observations, a_1..a_N]``, in the actor loss with ``μ_i`` in place of ``a_i``.
    Outputs and the gradient to ``μ`` agree."""
    import torch

    cfg = task_config("open", n_modules=4, formation="square")
    model = Maddpg(MaddpgConfig(hidden=(16, 8), num_envs=2, buffer_size=100), cfg, "open")
    n, b, d = 4, 7, model.obs_dim
    gen = torch.Generator().manual_seed(0)
    obs, act = torch.randn(b, n, d, generator=gen), torch.randn(b, n, 2, generator=gen)
    mu = torch.randn(n, b, 2, generator=gen, requires_grad=True)
    for replace in (False, True):
        rows = []
        for i in range(n):
            joint = act.clone()
            if replace:
                joint[:, i] = mu[i]
            rows.append(torch.cat([obs.reshape(b, -1), joint.reshape(b, -1)], dim=-1))
        ref = model.critic(torch.stack(rows))
        out = model.q_values(model.critic, obs, act, mu if replace else None)
        torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-6)
        if replace:
            g_ref, = torch.autograd.grad(ref.sum(), mu)
            g_out, = torch.autograd.grad(out.sum(), mu)
            torch.testing.assert_close(g_out, g_ref, rtol=1e-5, atol=1e-6)


def test_predict_acts_with_the_polyak_average_of_the_actors(tmp_path):
    """``actor_average_tau``: after every update the average moves ``τ`` of the way
    to the online actors (checked against the recursion by hand from the
    initial weights); training explores with the online actors, ``predict`` acts
    with the average, and a saved model predicts the same."""
    tau = 0.05
    cfg = MaddpgConfig.from_dict({**SMALL.to_dict(), "learning_starts": 64, "gradient_steps": 1,
                                  "actor_average_tau": tau})
    sim = task_config("open", max_steps=20)
    m = Maddpg(cfg, sim, "open", seed=2)
    ref = [p.detach().clone() for p in m.actor.parameters()]
    seen = {"updates": 0}

    def follow(model):  # one update per simulator step at most (train_freq 1, gradient_steps 1 here)
        if model.n_updates > seen["updates"]:
            seen["updates"] = model.n_updates
            for r, p in zip(ref, model.actor.parameters(), strict=True):
                r.mul_(1 - tau).add_(tau * p.detach())

    m.learn(640, callback=follow)
    assert m.n_updates == seen["updates"] > 10
    for r, a in zip(ref, m.actor_average.parameters(), strict=True):
        torch.testing.assert_close(a, r, rtol=1e-5, atol=1e-6)
    obs = m.sim.reset(seed=5)[0]
    x = torch.from_numpy(m.pad(obs)).transpose(0, 1)
    with torch.no_grad():
        averaged, online = (net(x).transpose(0, 1).numpy() for net in (m.actor_average, m.actor))
    np.testing.assert_allclose(m.predict(obs), averaged, rtol=1e-6)
    assert np.abs(averaged - online).max() > 1e-3  # the two differ, so predict did choose
    loaded = Maddpg.load(m.save(tmp_path / "ckpt"))
    np.testing.assert_array_equal(loaded.predict(obs), m.predict(obs))
    # off: predict is the online actors, and nothing else is kept
    plain = Maddpg(SMALL, sim, "open", seed=2)
    assert plain.actor_average is None and "actor_average" not in plain.network_names()
    assert plain.acting_actor is plain.actor and m.acting_actor is m.actor_average


DEMO_SIM = task_config("open", max_steps=20)


def test_demonstrations_are_the_planners_episodes():
    from rruav_bench.algos.planner import Planner
    from rruav_bench.sim import Sim

    cfg = MaddpgConfig.from_dict({**SMALL.to_dict(), "num_envs": 4, "demo_episodes": 6, "demo_bc": 1.0})
    m = Maddpg(cfg, DEMO_SIM, "open", seed=2)
    m.collect_demonstrations()
    buf = m.demo_buffer
    assert buf.size == 2 * 20 * 4  # 6 episodes on 4 envs: two rounds of 20 steps
    # the same planner on the same layout stream gives the same first actions
    sim = Sim(DEMO_SIM, task="open", num_envs=4, seed=int(np.random.default_rng([2, 4]).integers(0, 2**31)))
    first = np.clip(Planner(DEMO_SIM, 0).predict(sim.reset()[0]), -1, 1)
    assert buf.actions[:4] == pytest.approx(first.astype(np.float32))
    again = Maddpg(cfg, DEMO_SIM, "open", seed=2)
    again.collect_demonstrations()
    assert np.array_equal(again.demo_buffer.obs[: buf.size], buf.obs[: buf.size])
    assert np.array_equal(again.demo_buffer.rewards[: buf.size], buf.rewards[: buf.size])


def test_the_clone_term_by_hand():
    m = Maddpg(MaddpgConfig.from_dict({**SMALL.to_dict(), "demo_episodes": 1}), SIM, "open", seed=0)
    mu = torch.tensor([[[0.0, 0.0], [1.0, 0.0]], [[0.5, 0.5], [0.0, 0.0]]])  # (N=2, B=2, 2)
    demo = torch.tensor([[[1.0, 0.0], [1.0, 1.0]], [[0.5, 0.0], [0.0, -1.0]]])
    q_demo = torch.tensor([[1.0, 0.0], [2.0, 2.0]])
    q_mu = torch.tensor([[0.0, 1.0], [1.0, 3.0]])
    # squared errors: agent 0 (1, 1), agent 1 (0.25, 1); the filter keeps (yes, no), (yes, no)
    assert float(m.demo_clone_loss(mu, demo, q_demo, q_mu)) == pytest.approx(1 / 2 + 0.25 / 2)
    no_filter = MaddpgConfig.from_dict({**SMALL.to_dict(), "demo_episodes": 1, "demo_q_filter": False})
    unfiltered = Maddpg(no_filter, SIM, "open", seed=0)
    assert float(unfiltered.demo_clone_loss(mu, demo, q_demo, q_mu)) == pytest.approx(1.0 + 0.625)


def test_pretraining_on_demonstrations_clones_the_planner():
    cfg = MaddpgConfig.from_dict({**SMALL.to_dict(), "num_envs": 4, "demo_episodes": 4, "demo_bc": 10.0,
                                  "demo_q_filter": False, "demo_pretrain_updates": 150,
                                  "learning_starts": 64})
    m = Maddpg(cfg, DEMO_SIM, "open", seed=0)
    m.collect_demonstrations()
    buf = m.demo_buffer
    x = torch.from_numpy(buf.obs[: buf.size]).transpose(0, 1)
    target = torch.from_numpy(buf.actions[: buf.size]).transpose(0, 1)
    with torch.no_grad():
        before = float((m.actor(x) - target).pow(2).sum(-1).mean())
    m.demo_buffer = None
    m.learn(4)  # collects again (the same episodes), pre-trains, then one step
    assert m.n_updates == 150
    with torch.no_grad():
        after = float((m.actor(x) - target).pow(2).sum(-1).mean())
    assert after < 0.5 * before


def test_sorted_obstacles_are_each_agents_nearest_first():
    cfg = MaddpgConfig.from_dict({**SMALL.to_dict(), "num_envs": 3, "obs_sort_obstacles": True})
    m = Maddpg(cfg, task_config("gate"), "gate", seed=0)
    plain = Maddpg(dataclasses.replace(cfg, obs_sort_obstacles=False), task_config("gate"), "gate", seed=0)
    raw = m.sim.reset(seed=5)[0]
    x, y = m.pad(raw), plain.pad(raw)
    cols = m.sim.obs_layout.obstacles
    vec, ref = x[:, :, cols].reshape(3, 5, 12, 2), y[:, :, cols].reshape(3, 5, 12, 2)
    dist = np.linalg.norm(vec, axis=-1)
    assert (np.diff(dist, axis=-1) >= 0).all()  # nearest first
    for e in range(3):
        for i in range(5):  # the same vectors, reordered
            assert sorted(map(tuple, vec[e, i])) == sorted(map(tuple, ref[e, i]))
    rest = np.ones(x.shape[-1], dtype=bool)
    rest[cols] = False
    assert np.array_equal(x[..., rest], y[..., rest])


def test_release_exploration_replaces_the_commands_of_docked_aux_near_a_cylinder():
    from rruav_bench.sim import Sim
    from rruav_bench.sim.heuristic import HomingPolicy

    cfg = task_config("gate")
    mcfg = MaddpgConfig(hidden=(8,), num_envs=2, buffer_size=100, release_explore=1.0,
                        release_explore_radius=0.4)
    model = Maddpg(mcfg, cfg, "gate")
    sim = Sim(cfg, "gate", num_envs=16, seed=2)
    policy = HomingPolicy(cfg, sim.spec.n_obstacles)
    obs, _ = sim.reset()
    seen = agree = 0
    for _ in range(60):
        obs, *_ = sim.step(policy.act(obs))
        st = sim.state
        gap = np.linalg.norm(st.pos[:, 1:, None] - st.obstacles[:, None], axis=-1).min(-1)
        # docked as the learner reads it off the observation: the simulator's magnet state
        # but for an aux at rest exactly on a free slot (released against the wall)
        docked = model.docked(torch.from_numpy(model.pad(obs))[:, 1:]).numpy()
        agree += (docked == (st.slot_of >= 0)).mean() / 60
        want = docked & (gap < 0.4)
        actions = np.full((16, 5, 2), 0.25)
        model.explore_release(model.pad(obs), actions)
        changed = (actions[:, 1:] != 0.25).any(-1)
        clear = np.abs(gap - 0.4) > 1e-5  # the observation is float32
        assert clear.mean() > 0.9
        np.testing.assert_array_equal(changed[clear], want[clear])
        assert np.linalg.norm(actions[:, 1:][want], axis=-1) == pytest.approx(1.0)
        assert (actions[:, 0] == 0.25).all()
        seen += want.sum()
    assert seen > 20 and agree > 0.95
    quiet = Maddpg(dataclasses.replace(mcfg, release_explore=0.0), cfg, "gate")
    actions = np.full((16, 5, 2), 0.25)
    quiet.explore_release(quiet.pad(obs), actions)  # probability 0: nothing changes
    assert (actions == 0.25).all()
