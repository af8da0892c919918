"""The 'pick' learner as the authors' simulator has it: view rectangle, state code, reward,
placement, twin kinematics, training and docking success (docs/arena.md section 7)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sim_bullet import State
from sim_bullet.docking import DockingPolicy, ScriptedDocking, load_or_train_docking, train_docking
from sim_bullet.docking_evaluation import evaluate_docking, evaluate_twin
from sim_bullet.docking_task import (
    DockingConfig,
    PlaceCode,
    batch_step,
    docking_reward,
    heading_slice,
    in_view_batch,
    sample_docking_starts,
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
    r, _, _ = docking_reward(np.array([x]), np.array([y]), np.array([phi]))
    return float(r[0])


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
@pytest.mark.parametrize(
    ("deg", "k"),
    [
        (0.0, 3),
        (7.4, 3),
        (-7.4, 3),
        (7.6, 4),
        (-7.6, 2),
        (22.4, 4),
        (22.6, 5),
        (52.4, 6),
        (60.0, 6),
        (179.0, 6),
        (-60.0, 0),
        (-179.0, 0),
    ],
)
def test_heading_slices_are_15_degrees_around_the_centre(deg: float, k: int) -> None:
    assert int(heading_slice(np.array([deg * DEG]))[0]) == k


@pytest.mark.parametrize("view_code", ["blob", "onehot"])
def test_place_code(view_code: str) -> None:
    code = PlaceCode(DockingConfig(view_code=view_code))
    assert code.size == 7 * 16 * 24 == 2688
    x, y, phi = np.array([10.0, 10.0, 10.0]), np.array([0.0, 3.0, 0.0]), np.array([0.0, 0, 3.0])
    idx, w = code(x, y, phi)
    assert w.shape == idx.shape == (3, 9 if view_code == "blob" else 1)
    np.testing.assert_allclose(w[:2].sum(axis=1), 1.0)
    assert w[2].sum() == 0.0  # target out of view: nothing active
    # The strongest unit is the target's cell (a, b) = (6.0, 12.0) -> row 6, column 12 (or
    # 11: a = 6.0 and b = 12.0 lie on cell borders) in the centre heading slice.
    top = idx[0, np.argmax(w[0])]
    assert top // 384 == 3 and (top % 384) // 24 in (5, 6) and top % 24 in (11, 12)
    assert idx[1, np.argmax(w[1])] // 384 == 3


# ---------------------------------------------------------------- the reward
def test_reward_needs_the_centred_target_and_an_aligned_heading() -> None:
    # Target at view cell (13, 11): a = 13.4, b = 11.5.
    assert reward(2.6, -0.5, 0.0) == 1.0
    # The same place, heading 6.9 deg (aligned, still in the block) and 8.0 deg (not).
    for deg, expected in ((6.9, 1.0), (-6.9, 1.0), (8.0, 0.0), (-8.0, 0.0)):
        a, b = view_position(State(2.6, 0.0, deg * DEG))
        assert 13 <= math.floor(a) <= 15 and 9 <= math.floor(b) <= 13  # centred target
        assert reward(2.6, 0.0, deg * DEG) == expected


def test_rewarded_cells_are_rows_13_to_15_and_columns_9_to_13() -> None:
    # phi = 0: a = 16 - x, b = 12 + y.
    assert reward(2.6, 1.9, 0.0) == 1.0  # column 13
    assert reward(2.6, 2.1, 0.0) == 0.0  # column 14
    assert reward(2.6, -2.9, 0.0) == 1.0  # column 9
    assert reward(2.6, -3.1, 0.0) == 0.0  # column 8
    assert reward(2.95, 0.0, 0.0) == 1.0  # row 13
    assert reward(3.05, 0.0, 0.0) == 0.0  # row 12


def test_penalty_at_the_edge_of_the_view_and_out_of_it() -> None:
    assert reward(5.0, 11.5, 0.0) == -0.3  # column 23
    assert reward(5.0, -11.5, 0.0) == -0.3  # column 0
    assert reward(15.5, 0.0, 0.0) == -0.3  # row 0
    assert reward(0.5, 8.0, 0.0) == -0.3  # row 15 (a = 15.5), not rewarded: column 20
    assert reward(10.0, 0.0, math.pi) == -0.3  # out of view
    assert reward(5.0, 10.5, 0.0) == 0.0  # column 22: inside the edge


def test_penalty_when_the_turned_robots_side_is_on_the_table() -> None:
    # x = 4 < 8 sin(0.6) = 4.52; the target sits at cell (12, 9), not at an edge.
    a, b = view_position(State(4.0, 0.0, 0.6))
    assert (math.floor(a), math.floor(b)) == (12, 9)
    assert reward(4.0, 0.0, 0.6) == -0.3
    assert reward(4.0, 0.0, -0.6) == -0.3
    assert reward(5.0, 0.0, 0.6) == 0.0  # x = 5 > 4.52: clear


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
        ({"trace_decay": 1.0}, "trace_decay"),
        ({"view_code": "pixels"}, "view_code"),
        ({"batch": 0}, "batch"),
        ({"lr_actor": -0.1}, "lr_actor"),
        ({"reward_radius": -1}, "reward_radius"),
        ({"critic_init": math.nan}, "critic_init"),
        ({"start_heading": "north"}, "start_heading"),
    ):
        with pytest.raises(ValueError, match=match):
            DockingConfig(**bad)
    a = DockingConfig.authors()
    assert (a.view_code, a.gamma, a.trace_decay, a.critic_init) == ("onehot", 0.9, 0.0, 0.0)
    assert (a.lr_critic, a.lr_actor, a.episode_steps) == (0.1, 0.1, 50)
    assert DockingConfig().n_steps == 256 * 4000  # about 1M training steps


def test_training_is_deterministic_per_seed() -> None:
    cfg = DockingConfig(n_updates=60, batch=16, seed=5)
    a, b = train_docking(cfg), train_docking(cfg)
    np.testing.assert_array_equal(a.actor, b.actor)
    np.testing.assert_array_equal(a.critic, b.critic)
    c = train_docking(DockingConfig(n_updates=60, batch=16, seed=6))
    assert not np.array_equal(a.actor, c.actor)
    # The authors' configuration trains too (one-hot code, TD(0)).
    d = train_docking(DockingConfig.authors(n_updates=60, batch=16))
    assert d.actor.shape == (4, 2688) and np.isfinite(d.actor).all()


def test_single_state_and_batch_policies_agree(policy: DockingPolicy) -> None:
    x, y, phi = sample_docking_starts(100, np.random.default_rng(7))
    phi = np.random.default_rng(8).uniform(-1.0, 1.0, 100)
    batch = policy.action_index(x, y, phi)
    for i in range(100):
        assert policy(State(x[i], y[i], phi[i])) == ACTIONS[batch[i]]


def test_trained_policy_docks_from_90_percent_of_twin_starts(policy: DockingPolicy) -> None:
    res = evaluate_twin(policy, n=500, seed=21)
    assert res["success_rate"] >= 0.9
    assert sum(res["action_mix"].values()) == pytest.approx(1.0)
    assert policy(State(12.0, -0.5, 0.0)) == "forward"  # straight at the target


def test_trained_policy_docks_in_pybullet(policy: DockingPolicy) -> None:
    res = evaluate_docking(policy, n=60, seed=3, backend="bullet")
    assert res["success_rate"] >= 0.9
    assert res["mean_steps"] < 60


def test_scripted_docking_oracle_docks_from_the_authors_starts() -> None:
    res = evaluate_twin(ScriptedDocking(), n=300, seed=5)
    assert res["success_rate"] >= 0.95
