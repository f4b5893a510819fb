"""buvc.envs: the official API checkers, the same system as ``buvc run``, safety under
any policy (checked on the true discs with shapely, apart from the library's metrics)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("pettingzoo")
gymnasium = pytest.importorskip("gymnasium")
shapely = pytest.importorskip("shapely")

import buvc  # noqa: E402
from buvc.envs import ENV_ID, parallel_env  # noqa: E402
from buvc.envs.observe import size  # noqa: E402
from buvc.envs.policies import centroid_policy  # noqa: E402

COARSE = ["grid.resolution=0.05"]


def test_parallel_api_checker():
    from pettingzoo.test import parallel_api_test

    parallel_api_test(parallel_env("paper-6", overrides=COARSE), num_cycles=300)


def test_gymnasium_checker():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(ENV_ID, scenario="paper-6", overrides=COARSE)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")  # the mass has no bound
        check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (9, size(env.unwrapped.model))
    env.close()


@pytest.mark.parametrize("name", ["paper-2", "paper-6"])
def test_centroid_policy_is_buvc_run(name):
    """Steering toward the centroid with the scenario's controller law through the
    environment ends where ``buvc run`` ends (the full 1000 x 1000 grids)."""
    run = buvc.run(buvc.load(name), seed=0)
    env = gymnasium.make(ENV_ID, scenario=name).unwrapped
    policy = centroid_policy(env.model)
    obs, info = env.reset(seed=0)
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        steps += 1
        if terminated or truncated:
            break
    final = run.summary()["cost"]
    assert terminated and run.converged
    assert abs(info["cost"] - final) <= 0.01 * final
    assert abs(steps - run.iterations) <= 2
    assert np.abs(info["position"] - run.positions[-1]).max() < 1e-3


def free_space(scenario):
    """The free space as one shapely geometry, built here from the scenario's shapes."""
    env = scenario.environment
    free = shapely.Polygon(env.region.exterior, [h for h in env.region.holes])
    for ob in env.obstacles:
        if hasattr(ob, "center"):
            free = free.difference(shapely.Point(ob.center).buffer(ob.radius, 256))
        else:
            free = free.difference(ob.to_shapely())
    return free


def gaps(positions, radii, free):
    """(smallest pair gap, smallest wall clearance) of the true discs, by brute force."""
    i, j = np.triu_indices(len(positions), 1)
    d = np.sqrt(((positions[i] - positions[j]) ** 2).sum(axis=1))
    pair = float((d - radii[i] - radii[j]).min())
    inside = shapely.contains_xy(free, positions[:, 0], positions[:, 1])
    dist = shapely.distance(free.boundary, shapely.points(positions))
    wall = float((np.where(inside, dist, -dist) - radii).min())
    return pair, wall


@pytest.mark.parametrize(
    ("overrides", "steps"),
    [
        (COARSE, 2500),
        # localisation error: robust cells keep the *true* discs apart
        (
            COARSE + ["cells.kind=robust", "localization.model=uniform", "localization.bound=0.1"],
            1000,
        ),
    ],
    ids=["exact", "uniform-error"],
)
def test_random_policy_never_touches(overrides, steps):
    """Thousands of random actions (random starts too): no two true discs touch and no
    disc touches a wall or the obstacle."""
    env = parallel_env("paper-6", overrides=overrides, start="random")
    sc = env.model.scenario
    free = free_space(sc)
    radii = sc.robots.radii
    rng = np.random.default_rng(7)
    env.reset(seed=11)
    worst_pair, worst_wall, clipped, moved = np.inf, np.inf, 0, 0.0
    for _ in range(steps):
        if not env.agents:
            env.reset()
        before = env.state_now.positions
        # biased pushes (toward a random common point) make robots meet
        goal = rng.uniform(0, 5, 2)
        acts = {
            a: np.clip(rng.uniform(-1, 1, 2) + (goal - before[i]), -1, 1)
            for i, a in enumerate(env.agents)
        }
        _, _, _, _, infos = env.step(acts)
        pos = np.array([infos[a]["position"] for a in env.possible_agents])
        pair, wall = gaps(pos, radii, free)
        worst_pair, worst_wall = min(worst_pair, pair), min(worst_wall, wall)
        clipped += sum(infos[a]["clipped"] for a in env.possible_agents)
        moved += float(np.hypot(*(pos - before).T).sum())
    print(f"smallest pair gap {worst_pair:.3g}, wall clearance {worst_wall:.3g}, {clipped} clipped")
    # The cells keep |p_i - p_j| >= r_i + r_j (docs/method.md, "Safety argument"):
    # pushed together, two discs end tangent, at a gap of rounding size (~1e-15), never
    # overlapping; walls stay 1e-3 of the region away (the safe step's margin).
    assert worst_pair > -1e-12 and worst_wall > 0.004
    assert clipped > steps / 10 and moved > steps / 30  # the safe step was really at work


def test_seeding_and_episode_end():
    env = parallel_env("paper-6", overrides=COARSE + ["stop.max_iterations=4"], start="random")
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    c, _ = env.reset()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not all(np.array_equal(a[k], c[k]) for k in a)
    for _ in range(4):
        _, _, term, trunc, _ = env.step({x: np.zeros(2) for x in env.agents})
    assert trunc == dict.fromkeys(env.possible_agents, True) and not any(term.values())
    assert env.agents == []


def test_noise_seed_is_buvc_runs():
    """Seed s draws the localisation errors of ``buvc run --seed s``."""
    over = COARSE + ["localization.model=gaussian", "localization.sigma=0.02"]
    run = buvc.run(buvc.load("paper-2", over + ["stop.max_iterations=1"]), seed=4)
    env = parallel_env("paper-2", overrides=over)
    _, infos = env.reset(seed=4)
    est = np.array([infos[a]["estimate"] - infos[a]["position"] for a in env.possible_agents])
    assert np.allclose(np.hypot(*est.T), run.localization_errors[0])


def test_neighbour_block_against_brute_force():
    env = parallel_env("paper-6", overrides=COARSE, neighbors=3, start="random")
    obs, infos = env.reset(seed=2)
    est = np.array([infos[a]["estimate"] for a in env.possible_agents])
    for i, a in enumerate(env.possible_agents):
        d = [(np.hypot(*(est[j] - est[i])), j) for j in range(9) if j != i]
        near = sorted(x for x in d if x[0] <= 2.0)[:3]
        block = obs[a][8:].reshape(3, 3)
        for slot, row in enumerate(block):
            if slot < len(near):
                assert row[2] == 1.0
                assert np.allclose(row[:2], est[near[slot][1]] - est[i], atol=1e-6)
            else:
                assert (row == 0).all()


def test_bad_options():
    with pytest.raises(ValueError, match="reward"):
        parallel_env("paper-2", overrides=COARSE, reward="fun")
    with pytest.raises(ValueError, match="start"):
        parallel_env("paper-2", overrides=COARSE, start="anywhere")


def test_docs_training_example_runs(capsys):
    """docs/learning.md's training example runs as written, and learns to move."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "learning.md").read_text()
    section = text.split("## Train a policy in seconds", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(code, "docs/learning.md", "exec"), {"__name__": "docs_example"})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "standing still: 0.000" and len(lines) == 5
    assert float(lines[-1].rsplit(" ", 1)[1]) > 5.0


def test_any_action_is_at_most_max_speed():
    """Whatever numbers a policy returns (huge, infinite, NaN), no robot is asked to go
    faster than max_speed, and a finite action keeps its direction."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from buvc.envs.core import desired_steps

    model = parallel_env("paper-2", overrides=COARSE).model
    limit = model.scenario.controller.max_speed * model.scenario.controller.dt
    value = st.floats(allow_nan=True, allow_infinity=True)

    @settings(max_examples=200, deadline=None)
    @given(st.lists(value, min_size=18, max_size=18))
    def check(values):
        a = np.array(values, float).reshape(9, 2)
        steps = desired_steps(model, a)
        assert np.isfinite(steps).all()
        assert (np.hypot(*steps.T) <= limit * (1 + 1e-12)).all()
        ok = np.isfinite(a).all(axis=1) & (np.abs(a).max(axis=1) > 1e-150)
        cross = a[ok, 0] * steps[ok, 1] - a[ok, 1] * steps[ok, 0]
        dot = (a[ok] * steps[ok]).sum(axis=1)
        scale = np.abs(a[ok]).max(axis=1, initial=0.0)
        assert (np.abs(cross) <= 1e-9 * np.maximum(scale, 1.0)).all()
        assert (dot >= 0).all()
        big = ok & (np.abs(a).max(axis=1) >= 1.0)
        assert np.allclose(np.hypot(*steps[big].T), limit)  # long actions: full speed

    check()
