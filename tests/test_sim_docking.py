"""The 'pick' learner as the authors' simulator has it: view rectangle, state code, reward,
placement, twin kinematics, training and docking success (docs/arena.md section 7)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sim_bullet import State
from sim_bullet.docking import (
    N_CODE,
    START_BLOCK,
    DockingPolicy,
    ScriptedDocking,
    greedy,
    load_or_train_docking,
    train_docking,
    training_stages,
)
from sim_bullet.docking_evaluation import evaluate_docking, evaluate_twin
from sim_bullet.docking_task import (
    DockingConfig,
    batch_step,
    code_winner,
    docking_reward,
    in_view_batch,
    learner_starts,
    learner_step,
    sample_docking_starts,
    state_code,
    view_position_batch,
)
from sim_bullet.geometry import (
    DEFAULT_GEOMETRY,
    ArenaGeometry,
    is_free,
    target_in_view,
    target_polar,
    view_position,
)
from sim_bullet.kinematics import kinematic_step
from sim_bullet.vocabulary import ACTIONS

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def policy(_isolated_cache: Path) -> DockingPolicy:
    """The default learner (trained once per session, then read from the isolated cache)."""
    return load_or_train_docking(cache_dir=_isolated_cache)


def reward(x: float, y: float, phi: float) -> float:
    """The learner's reward in one state (x from the target)."""
    return float(docking_reward(np.array([x]), np.array([y]), np.array([phi]))[0])


def code(x: float, y: float, phi: float) -> np.ndarray:
    """The state code of one state as (band, row, column)."""
    return state_code(np.array([x]), np.array([y]), np.array([phi]), DockingConfig())[0].reshape(
        7, 16, 24
    )


# ---------------------------------------------------------------- the visual field
def test_target_straight_ahead_at_distance_one_is_at_cell_15_12() -> None:
    a, b = view_position(State(1.0, 0.0, 0.0))
    assert (a, b) == pytest.approx((15.0, 12.0))
    assert (math.floor(a), math.floor(b)) == (15, 12)


def test_view_columns_grow_to_the_robots_right() -> None:
    """b = 12 + d sin(th): a target to the robot's right has b > 12, to its left b < 12."""
    # Left of the centre line (y > 0) facing the front wall: the target is to the right.
    a, b = view_position(State(10.0, 3.0, 0.0))
    assert (a, b) == pytest.approx((6.0, 15.0))
    assert target_polar(State(10.0, 3.0, 0.0))[1] > 0  # target_polar agrees: to the right
    a, b = view_position(State(10.0, -3.0, 0.0))
    assert (a, b) == pytest.approx((6.0, 9.0))
    # On the centre line, rotated right (phi > 0): the target moves to the left of the view.
    _, b = view_position(State(10.0, 0.0, 0.3))
    assert b == pytest.approx(12.0 - 10.0 * math.sin(0.3))
    # Everywhere, b - 12 has the sign of target_polar's bearing and a = 16 - d cos(bearing).
    rng = np.random.default_rng(3)
    for _ in range(200):
        s = State(rng.uniform(0.5, 30), rng.uniform(-20, 20), rng.uniform(-math.pi, math.pi))
        a, b = view_position(s)
        d, bearing = target_polar(s)
        assert b - 12.0 == pytest.approx(d * math.sin(bearing), abs=1e-9)
        assert a == pytest.approx(16.0 - d * math.cos(bearing), abs=1e-9)


def test_view_position_uses_atan2_at_the_front_wall() -> None:
    a, b = view_position(State(0.0, 5.0, 0.0))  # x = 0: atan(y / x) is undefined
    assert (a, b) == pytest.approx((16.0, 17.0))
    assert not target_in_view(State(0.0, 5.0, 0.0))  # a = 16 is past the near edge


def test_batch_view_equals_the_scalar_one(rng: np.random.Generator) -> None:
    x, y = rng.uniform(0, 30, 300), rng.uniform(-20, 20, 300)
    phi = rng.uniform(-math.pi, math.pi, 300)
    a, b = view_position_batch(x, y, phi)
    vis = in_view_batch(a, b)
    for i in range(300):
        s = State(x[i], y[i], phi[i])
        assert (a[i], b[i]) == pytest.approx(view_position(s), abs=1e-9)
        assert vis[i] == target_in_view(s)


@pytest.mark.parametrize(
    ("state", "visible"),
    [
        (State(15.99, 0.0, 0.0), True),  # a = 0.01: just inside the far edge (a >= 0)
        (State(16.01, 0.0, 0.0), False),  # a = -0.01
        (State(0.01, 0.0, 0.0), True),  # a = 15.99: just inside the near edge (a < 16)
        (State(0.0, 0.0, 0.0), False),  # a = 16
        (State(5.0, -11.99, 0.0), True),  # b = 0.01: just inside the left edge (b >= 0)
        (State(5.0, -12.01, 0.0), False),  # b = -0.01
        (State(5.0, 11.99, 0.0), True),  # b = 23.99: just inside the right edge (b < 24)
        (State(5.0, 12.0, 0.0), False),  # b = 24
        (State(10.0, 0.0, math.pi), False),  # facing away
    ],
)
def test_visibility_is_the_16_by_24_rectangle(state: State, visible: bool) -> None:
    assert target_in_view(state) is visible
    a, b = view_position_batch(np.array([state.x]), np.array([state.y]), np.array([state.phi]))
    assert bool(in_view_batch(a, b)[0]) is visible


def test_view_geometry_validation() -> None:
    with pytest.raises(ValueError, match="view_depth"):
        ArenaGeometry(view_depth=0.0)
    with pytest.raises(ValueError, match="view_width"):
        ArenaGeometry(view_width=-24.0)


# ---------------------------------------------------------------- the state code
#: The band weights at phi = 0 by hand: exp(-(k - 3)^2 / (2 * 0.5^2)) = exp(-2 (k - 3)^2), / sum.
_BANDS_AT_0 = (
    np.exp(-2.0 * (np.arange(7) - 3.0) ** 2) / np.exp(-2.0 * (np.arange(7) - 3.0) ** 2).sum()
)


def test_state_code_is_the_authors_product_of_heading_bands_and_an_unnormalised_view_blob():
    c = code(6.0, 0.0, 0.0)  # phi = 0: a = 16 - 6 = 10, b = 12 + 0 = 12, on cell centres
    assert c.shape == (7, 16, 24) and c.dtype == np.float32 and N_CODE == 2688
    np.testing.assert_allclose(c[:, 10, 12], _BANDS_AT_0, rtol=1e-6)  # peak 1 times the band
    assert c[:, 10, 12].sum() == pytest.approx(1.0, rel=1e-6)  # the bands sum to 1
    # the view Gaussian has sigma 1.5 cells over the whole grid, unnormalised
    assert c[3, 11, 12] / c[3, 10, 12] == pytest.approx(math.exp(-0.5 / 1.5**2), rel=1e-6)
    assert c[3, 10, 14] / c[3, 10, 12] == pytest.approx(math.exp(-2.0 / 1.5**2), rel=1e-6)
    assert c[3, 0, 0] > 0  # every unit carries some activity: a broad code
    # "about 14 units' worth of activity": the bands sum to 1, the blob to 2 pi sigma^2 = 14.1
    assert c.sum() == pytest.approx(2 * math.pi * 1.5**2, rel=1e-3)


@pytest.mark.parametrize(
    ("deg", "band"),
    [
        (0.0, 3),
        (7.5, 3),  # s = 0.5: a tie of bands 3 and 4 goes to the lower, as the authors' scan
        (7.6, 4),
        (-7.4, 3),
        (-7.5, 2),
        (22.6, 5),
        (37.6, 6),
        (45.0, 6),
        (80.0, 6),  # clipped to +45 deg
        (-180.0, 0),
    ],
)
def test_heading_bands_are_15_degrees_wide_and_clipped_at_45(deg: float, band: int) -> None:
    phi = deg * DEG
    assert int(code_winner(np.array([6.0]), np.array([0.0]), np.array([phi]))[0][0]) == band
    assert int(np.argmax(code(6.0, 0.0, phi).sum(axis=(1, 2)))) == band


def test_headings_beyond_45_degrees_are_coded_as_45_degrees() -> None:
    at_45 = np.exp(-2.0 * (np.arange(7) - 6.0) ** 2)  # s = 3 band units: centred on band 6
    for deg in (45.0, 60.0, 100.0):
        h = code(6.0, 0.0, deg * DEG)[:, 10, 12]  # the view peak (cell (10, 12) at phi = 0)
        np.testing.assert_allclose(h / h.sum(), at_45 / at_45.sum(), rtol=1e-5, atol=1e-12)


def test_a_target_out_of_view_is_perceived_on_the_edge() -> None:
    # facing away: a = 16 - 10 cos(-pi) = 26, clipped to 15; b = 12 + 10 sin(-pi) = 12
    view = code(10.0, 0.0, math.pi).sum(axis=0)
    assert np.unravel_index(np.argmax(view), view.shape) == (15, 12)
    # far to the side: b = 12 + 40 sin(atan(8)) = 51.7, clipped to column 23
    view = code(5.0, 40.0, 0.0).sum(axis=0)
    assert np.unravel_index(np.argmax(view), view.shape)[1] == 23
    _, row, col = code_winner(
        np.array([10.0, 5.0]), np.array([0.0, 40.0]), np.array([math.pi, 0.0])
    )
    assert (row[0], col[0]) == (15, 12) and col[1] == 23


def test_the_code_winner_is_the_strongest_unit(rng: np.random.Generator) -> None:
    x, y = rng.uniform(-2, 20, 500), rng.uniform(-15, 15, 500)
    phi = rng.uniform(-math.pi, math.pi, 500)
    codes = state_code(x, y, phi, DockingConfig())
    band, row, col = code_winner(x, y, phi)
    np.testing.assert_array_equal(np.argmax(codes, axis=1), band * 384 + row * 24 + col)


# ---------------------------------------------------------------- the reward
def test_reward_cells_are_the_rounded_view_position_within_2_of_row_15_column_11() -> None:
    # phi = 0: a = 16 - x, b = 12 + y; rewarded: rows 13..15, columns 9..13 of the ROUNDED
    # position (a half goes down)
    assert reward(2.0, -1.0, 0.0) == 1.0  # cell (14, 11)
    assert reward(3.49, 0.0, 0.0) == 1.0  # a = 12.51: row 13 (the floor would give 12)
    assert reward(3.5, 0.0, 0.0) == 0.0  # a = 12.5: row 12
    assert reward(2.0, 1.5, 0.0) == 1.0  # b = 13.5: column 13
    assert reward(2.0, 1.51, 0.0) == 0.0  # b = 13.51: column 14
    assert reward(2.0, -3.49, 0.0) == 1.0  # b = 8.51: column 9
    assert reward(2.0, -3.5, 0.0) == 0.0  # b = 8.5: column 8
    assert reward(0.4, 0.0, 0.0) == 1.0  # a = 15.6, clipped to 15: still row 15


def test_reward_needs_the_centre_heading_band() -> None:
    for deg, expected in ((7.5, 1.0), (-7.4, 1.0), (7.6, 0.0), (-7.5, 0.0)):
        assert reward(2.0, -1.0, deg * DEG) == expected, deg


def test_penalties_at_the_edge_of_the_view_and_on_the_table() -> None:
    assert reward(5.0, 10.51, 0.0) == -0.3  # b = 22.51: column 23
    assert reward(5.0, 10.5, 0.0) == 0.0  # b = 22.5: column 22
    assert reward(5.0, -11.5, 0.0) == -0.3  # b = 0.5: column 0
    assert reward(15.5, 0.0, 0.0) == -0.3  # a = 0.5: row 0
    assert reward(0.5, 8.0, 0.0) == -0.3  # row 15 (clipped), column 20: an edge, no reward
    assert reward(10.0, 0.0, math.pi) == -0.3  # out of view: on the edge
    # x = 4 < 8 sin(0.6) = 4.52: the turned robot's side is on the table
    assert reward(4.0, 0.0, 0.6) == -0.3 and reward(4.0, 0.0, -0.6) == -0.3
    assert reward(5.0, 0.0, 0.6) == 0.0  # x = 5 > 4.52: clear


# ---------------------------------------------------------------- the action rule
def test_greedy_takes_the_largest_preference_above_zero_else_forward() -> None:
    q = np.array(
        [
            [0.1, 0.3, 0.3, 0.2],  # a tie: the first of the two
            [-1.0, 0.2, -1.0, 0.5],
            [-1.0, -2.0, -0.5, -3.0],  # nothing above 0: forward
            [0.0, 0.0, 0.0, 0.0],  # 0 is not above 0: forward
            [0.0, 0.0, 0.0, 1e-9],
        ]
    )
    np.testing.assert_array_equal(greedy(q), [1, 3, 0, 0, 3])


# ---------------------------------------------------------------- placement and kinematics
def test_sample_docking_starts_is_the_authors_placement() -> None:
    x, y, phi = sample_docking_starts(2000, np.random.default_rng(0))
    assert x.shape == y.shape == phi.shape == (2000,)
    assert np.all(phi == 0.0)
    assert np.all((x >= 0) & (x < 16) & (y >= -12) & (y < 12))
    assert x.min() < 2.0 and x.max() > 15.5 and y.min() < -11.5 and y.max() > 11.5
    for xi, yi in zip(x, y, strict=True):
        s = State(float(xi), float(yi), 0.0)
        assert is_free(s.x, s.y) and target_in_view(s)
        assert not ((s.x < 3 and abs(s.y) < 4) or s.x < 1)
    again = sample_docking_starts(2000, np.random.default_rng(0))
    np.testing.assert_array_equal(x, again[0])
    np.testing.assert_array_equal(y, again[1])


def test_sample_docking_starts_with_any_heading() -> None:
    x, y, phi = sample_docking_starts(2000, np.random.default_rng(0), heading="uniform")
    assert np.all((phi > -math.pi) & (phi <= math.pi))
    # every quadrant of headings from which the target can be in view is drawn
    assert phi.min() < -1.5 and phi.max() > 1.5 and abs(np.mean(phi)) < 0.1
    for xi, yi, pi in zip(x[:300], y[:300], phi[:300], strict=True):
        s = State(float(xi), float(yi), float(pi))
        assert is_free(s.x, s.y) and target_in_view(s)
    # the zero-heading draws are the authors' placement, untouched by the option
    zero = sample_docking_starts(50, np.random.default_rng(3), heading="zero")
    np.testing.assert_array_equal(zero[0], sample_docking_starts(50, np.random.default_rng(3))[0])


def test_sample_docking_starts_bad_input() -> None:
    with pytest.raises(ValueError, match="n=0"):
        sample_docking_starts(0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="Generator"):
        sample_docking_starts(3, 42)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="heading='north'"):
        sample_docking_starts(3, np.random.default_rng(0), heading="north")


def test_batch_step_is_the_twins_kinematics(rng: np.random.Generator) -> None:
    x, y, _ = sample_docking_starts(400, rng)
    phi = rng.uniform(-math.pi, math.pi, 400)
    a = rng.integers(0, 4, 400)
    for _ in range(5):
        nx, ny, nphi, _ = batch_step(x, y, phi, a, DEFAULT_GEOMETRY)
        for i in range(400):
            ref, _ = kinematic_step(State(x[i], y[i], phi[i]), ACTIONS[a[i]])
            assert (nx[i], ny[i], nphi[i]) == pytest.approx(tuple(ref), abs=1e-6)
        x, y, phi = nx, ny, nphi
        a = rng.integers(0, 4, 400)


# ---------------------------------------------------------------- training
def test_config_validation_and_the_authors_numbers() -> None:
    for bad, match in (
        ({"gamma": 1.0}, "gamma"),
        ({"n_steps": 0}, "n_steps"),
        ({"lr_actor": -0.1}, "lr_actor"),
        ({"reward_radius": -1}, "reward_radius"),
        ({"init_range": math.nan}, "init_range"),
        ({"init_range": -0.1}, "init_range"),
        ({"start_heading": "north"}, "start_heading"),
        ({"view_sigma": 0.0}, "view_sigma"),
    ):
        with pytest.raises(ValueError, match=match):
            DockingConfig(**bad)
    c = DockingConfig()
    assert (c.gamma, c.lr_critic, c.lr_actor, c.init_range) == (0.9, 0.1, 0.1, 0.01)
    assert (c.n_steps, c.episode_steps, c.view_sigma, c.heading_sigma) == (1_000_000, 50, 1.5, 0.5)
    assert (c.reward_row, c.reward_col, c.reward_radius, c.reward_heading_radius) == (15, 11, 2, 0)
    assert (c.reward_dock, c.reward_fail, c.side_length) == (1.0, -0.3, 8.0)
    assert (c.timeout, c.turn_steps) == (50, 5)


def _reference_learner(cfg: DockingConfig) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The learner written out step by step from docs/authors_simulator.md, with the
    vectorised task functions (float64): weights, and [episodes, rewards, penalties]."""
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed))
    critic = rng.uniform(-cfg.init_range, cfg.init_range, N_CODE).astype(np.float32)
    actor = rng.uniform(-cfg.init_range, cfg.init_range, (4, N_CODE)).astype(np.float32)
    critic, actor = critic.astype(np.float64), actor.astype(np.float64)
    starts = np.stack(learner_starts(START_BLOCK, rng, cfg.start_heading), 1)
    counts, k, steps, replace = [0, 0, 0], 0, 0, True
    s = np.zeros(3)
    for _ in range(cfg.n_steps):
        if replace:  # at the start of the step after a non-zero reward or the time limit
            s, k, steps = starts[k], k + 1, 0
            counts[0] += 1
        f = state_code(*s[:, None], cfg)[0].astype(np.float64)
        act = int(greedy(actor @ f)[0])
        s2 = np.array([v[0] for v in learner_step(*s[:, None], np.array([act]))])
        r = float(docking_reward(*s2[:, None], cfg)[0])
        f2 = state_code(*s2[:, None], cfg)[0].astype(np.float64)
        delta = r + cfg.gamma * (critic @ f2) - critic @ f  # v(s') is never set to 0
        critic += cfg.lr_critic * delta * f
        actor[act] += cfg.lr_actor * delta * f  # the chosen action only
        counts[1] += r > 0
        counts[2] += r < 0
        steps += 1
        replace = r != 0.0 or steps >= cfg.episode_steps
        s = s2
    return critic, actor, counts


def test_the_compiled_learner_is_the_rule_written_out() -> None:
    cfg = DockingConfig(n_steps=600, seed=11)
    policy = train_docking(cfg)
    critic, actor, counts = _reference_learner(cfg)
    info = policy.info
    assert [info["train_episodes"], info["train_rewards"], info["train_penalties"]] == counts
    assert counts[2] > 5  # penalties met, so the re-placements were exercised
    np.testing.assert_allclose(policy.critic, critic, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(policy.actor, actor, rtol=1e-4, atol=1e-6)


def test_every_non_zero_reward_re_places_the_robot_penalties_too() -> None:
    """Episodes end at every non-zero reward or after 50 steps: more episodes than the time
    limit alone gives, at most one per non-zero reward and per 50 steps; without the limit,
    exactly one per non-zero reward (+1 for the first placement, -1 if the last step's
    reward was non-zero: its re-placement is never made)."""
    n = 20_000
    info = train_docking(DockingConfig(n_steps=n, seed=3)).info
    nonzero = info["train_rewards"] + info["train_penalties"]
    assert info["train_episodes"] > n // 50 + 1 and info["train_penalties"] > 50
    assert info["train_episodes"] <= nonzero + n // 50 + 1
    free = train_docking(DockingConfig(n_steps=n, episode_steps=10**9, seed=3)).info
    nonzero = free["train_rewards"] + free["train_penalties"]
    assert nonzero >= 1 and nonzero <= free["train_episodes"] <= nonzero + 1


def test_training_is_deterministic_per_seed_and_the_curve_copies_the_weights() -> None:
    cfg = DockingConfig(n_steps=3000, seed=5)
    a, b = train_docking(cfg), train_docking(cfg)
    np.testing.assert_array_equal(a.actor, b.actor)
    np.testing.assert_array_equal(a.critic, b.critic)
    assert a.actor.dtype == a.critic.dtype == np.float32
    c = train_docking(DockingConfig(n_steps=3000, seed=6))
    assert not np.array_equal(a.actor, c.actor)
    stages = list(training_stages(cfg, stops=(1000, 2000)))
    assert [n for n, _ in stages] == [1000, 2000, 3000]
    np.testing.assert_array_equal(stages[-1][1].actor, a.actor)  # stopping changes nothing
    assert not np.array_equal(stages[0][1].actor, a.actor)  # an earlier copy, not a view
    assert stages[0][1].info["train_steps"] == 1000


def test_single_state_and_batch_policies_agree(policy: DockingPolicy) -> None:
    x, y, phi = sample_docking_starts(100, np.random.default_rng(7))
    phi = np.random.default_rng(8).uniform(-1.0, 1.0, 100)
    batch = policy.action_index(x, y, phi)
    for i in range(100):
        assert policy(State(x[i], y[i], phi[i])) == ACTIONS[batch[i]]


def test_trained_policy_docks_in_the_twin_as_the_authors_learner_does(policy) -> None:
    """The authors' learner docks from 80-94 % of their starts (4 seeds, 1,000 starts)."""
    res = evaluate_twin(policy, n=500, seed=21)
    assert res["success_rate"] >= 0.75
    assert sum(res["action_mix"].values()) == pytest.approx(1.0)
    assert res["lost_rate"] + res["timeout_rate"] == pytest.approx(1 - res["success_rate"])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2004, 1])
def test_the_default_learner_docks_from_75_percent_of_1000_twin_starts(seed: int) -> None:
    policy = train_docking(DockingConfig(seed=seed))
    res = evaluate_twin(policy, n=1000, seed=0)
    assert res["success_rate"] >= 0.75, res
    assert 10 < res["mean_steps"] < 35, res


def test_trained_policy_docks_in_pybullet(policy: DockingPolicy) -> None:
    res = evaluate_docking(policy, n=60, seed=3, backend="bullet")
    assert res["success_rate"] >= 0.75
    assert res["mean_steps"] < 55


def test_the_timeout_turns_left_until_the_target_leaves_the_view() -> None:
    """A controller that never docks and keeps the target in view (turning left and right in
    turn): 50 steps of it, then the teacher's left turn for at most 5 steps."""

    def dither(s: State) -> str:
        return "left" if s.phi >= 0 else "right"

    res = evaluate_twin(dither, n=200, seed=4, footprint=True)  # no start docked already
    assert res["success_rate"] == 0.0
    assert res["lost_rate"] + res["timeout_rate"] == pytest.approx(1.0)
    mix = res["action_mix"]
    assert mix["forward"] == mix["backward"] == 0
    # 25 left and 25 right turns, then up to 5 more left: the timeout's turn
    assert 25 / 50 < mix["left"] <= 30 / 55 + 1e-9 and mix["right"] >= 25 / 55 - 1e-9


def test_scripted_docking_oracle_docks_from_the_authors_starts() -> None:
    res = evaluate_twin(ScriptedDocking(), n=300, seed=5)
    assert res["success_rate"] >= 0.95
