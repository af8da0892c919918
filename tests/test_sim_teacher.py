"""Teacher behaviours: policies, end conditions, the loop, and the docking learner."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import pytest

from sim_bullet import (
    Arena,
    DockingConfig,
    KinematicTwin,
    ScriptedDocking,
    State,
    Teacher,
    TeacherConfig,
    load_or_train_docking,
    sample_start_state,
    teacher_action,
    train_docking,
)
from sim_bullet.docking import docking_cache_paths, evaluate_twin
from sim_bullet.geometry import DEFAULT_GEOMETRY, is_free, target_in_view, wall_frame


@pytest.fixture(scope="module")
def teacher(_isolated_cache: Path) -> Teacher:
    return Teacher(cache_dir=_isolated_cache)


def run_episode(teacher: Teacher, emb, behaviour: str, start: State, limit: int = 1000):
    s = emb.reset(start)
    traj, acts = [s], []
    for k in range(1, limit + 1):
        a = teacher.action(s, behaviour)
        s = emb.apply(a)
        traj.append(s)
        acts.append(a)
        status = teacher.end_status(behaviour, s, k)
        if status is not None:
            return status, traj, acts
    return None, traj, acts


# ---------------------------------------------------------------- go
def test_go_forward_away_from_walls(teacher: Teacher) -> None:
    assert teacher.action(State(33.0, 0.0, 0.7), "go") == "forward"


def test_go_turns_away_from_front_wall(teacher: Teacher) -> None:
    tw = KinematicTwin()
    s = tw.reset(State(4.0, 10.0, 0.2))
    acts = []
    for _ in range(40):
        a = teacher.go_action(s)
        acts.append(a)
        if a == "forward":
            break
        s = tw.apply(a)
    assert set(acts[:-1]) == {"right"}  # one consistent direction
    assert abs(s.phi) >= teacher.config.away_angle - teacher.config.turn_tolerance
    assert abs(s.phi) == pytest.approx(2 * math.pi / 3, abs=0.12)


def test_go_turns_away_from_every_wall_in_its_frame(teacher: Teacher) -> None:
    cases = [
        (State(62.0, 0.0, math.pi), 1),
        (State(33.0, -23.0, 1.4), 2),
        (State(33.0, 23.0, -1.4), 3),
    ]
    tw = KinematicTwin()
    for start, wall in cases:
        s = tw.reset(start)
        for _ in range(60):
            a = teacher.go_action(s)
            if a == "forward":
                break
            s = tw.apply(a)
        assert abs(wall_frame(s, wall)[2]) >= teacher.config.away_angle - 0.11


def test_go_leaves_corners_diagonally(teacher: Teacher) -> None:
    tw = KinematicTwin()
    s = tw.reset(State(3.0, -24.0, 0.5))  # front-right corner, facing the front wall
    for _ in range(60):
        if teacher.go_action(s) == "forward":
            break
        s = tw.apply(teacher.go_action(s))
    assert math.remainder(s.phi - (-3 * math.pi / 4), 2 * math.pi) == pytest.approx(0.0, abs=0.6)
    for _ in range(10):
        s = tw.apply(teacher.go_action(s))
    assert s.x > 6.0 and s.y > -21.0


def test_go_never_hits_a_wall(teacher: Teacher, rng: np.random.Generator) -> None:
    tw = KinematicTwin()
    s = tw.reset(State(33.0, 0.0, 0.3))
    for _ in range(3000):
        s = tw.apply(teacher.go_action(s))
        assert not tw.collided
    assert is_free(s.x, s.y)


def test_go_end_condition_pick_zone(teacher: Teacher) -> None:
    assert teacher.end_status("go", State(10.0, 0.0, 0.0), 5) == "done"
    assert teacher.end_status("go", State(10.0, 0.0, math.pi), 5) is None  # target behind
    assert teacher.end_status("go", State(40.0, 0.0, 0.0), 5) is None  # far wall nearer
    assert teacher.end_status("go", State(40.0, 0.0, 0.0), 400) == "timeout"


def test_go_end_condition_leave_front(_isolated_cache: Path) -> None:
    t = Teacher(TeacherConfig(go_end="leave_front", pick_controller="scripted"))
    assert t.end_status("go", State(10.0, 0.0, math.pi), 3) is None
    assert t.end_status("go", State(30.0, 25.0, math.pi), 3) == "done"  # left wall nearest
    rng = np.random.default_rng(0)
    for _ in range(50):
        s = t.sample_start_state("go", rng)
        assert t.front_nearest(s)


def test_go_episode_reaches_its_end(teacher: Teacher) -> None:
    status, traj, _ = run_episode(teacher, KinematicTwin(), "go", State(50.0, 10.0, 2.0))
    assert status == "done"
    assert teacher.in_pick_zone(traj[-1])


# ---------------------------------------------------------------- pick
def test_pick_end_conditions(teacher: Teacher) -> None:
    assert teacher.end_status("pick", State(2.6, 1.0, 0.0), 3) == "done"
    assert teacher.end_status("pick", State(2.6, 4.5, 1.0), 3) is None  # in view, not centred
    assert teacher.end_status("pick", State(10.0, 0.0, math.pi / 2), 3) == "abandoned"  # lost
    assert teacher.end_status("pick", State(10.0, 0.0, 0.0), 200) == "abandoned"  # timeout


def test_pick_docks_from_typical_starts_in_pybullet(teacher: Teacher) -> None:
    rng = np.random.default_rng(11)
    ok, steps = 0, []
    with Arena() as arena:
        for _ in range(30):
            status, traj, _ = run_episode(
                teacher, arena, "pick", teacher.sample_start_state("pick", rng)
            )
            if status == "done":
                ok += 1
                steps.append(len(traj) - 1)
                assert teacher.docked(traj[-1])
    assert ok >= 27
    assert 5 <= np.mean(steps) <= 40


def test_scripted_docking_oracle_docks_in_twin() -> None:
    res = evaluate_twin(ScriptedDocking(), n=300, seed=4)
    assert res["success_rate"] >= 0.9


def test_learner_agrees_with_oracle_on_straight_approach(teacher: Teacher) -> None:
    s = State(12.0, 0.0, 0.0)
    assert teacher.pick_action(s) == ScriptedDocking()(s) == "forward"


def test_docking_training_is_deterministic() -> None:
    cfg = DockingConfig(n_updates=200, batch=16, seed=5)
    a, b = train_docking(cfg), train_docking(cfg)
    np.testing.assert_array_equal(a.actor, b.actor)
    np.testing.assert_array_equal(a.critic, b.critic)
    c = train_docking(DockingConfig(n_updates=200, batch=16, seed=6))
    assert not np.array_equal(a.actor, c.actor)


def test_docking_cache_reused_retrained_and_corruption_detected(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cfg = DockingConfig(n_updates=100, batch=8, seed=9)
    first = load_or_train_docking(cfg, cache_dir=tmp_path)
    npz, meta = docking_cache_paths(cfg, DEFAULT_GEOMETRY, tmp_path)
    assert npz.exists() and meta.exists()
    again = load_or_train_docking(cfg, cache_dir=tmp_path)
    np.testing.assert_array_equal(first.actor, again.actor)
    # A changed configuration gets its own entry (retrained).
    other = DockingConfig(n_updates=100, batch=8, seed=10)
    assert docking_cache_paths(other, DEFAULT_GEOMETRY, tmp_path)[0] != npz
    # Corrupt the file: detected, warned about, rebuilt.
    npz.write_bytes(b"not an npz at all")
    with caplog.at_level(logging.WARNING, logger="sim_bullet.docking"):
        rebuilt = load_or_train_docking(cfg, cache_dir=tmp_path)
    assert any("invalid" in r.getMessage() for r in caplog.records)
    np.testing.assert_array_equal(rebuilt.actor, first.actor)
    assert np.load(npz, allow_pickle=False)["actor"].shape == first.actor.shape


# ---------------------------------------------------------------- lift
def test_lift_backs_off_then_turns_to_the_middle(teacher: Teacher) -> None:
    start = State(2.8, 1.0, 0.2)
    status, traj, acts = run_episode(teacher, KinematicTwin(), "lift", start)
    assert status == "done"
    assert len(acts) == teacher.config.lift_steps
    first_turn = next(i for i, a in enumerate(acts) if a != "backward")
    assert first_turn > 0 and all(a == "backward" for a in acts[:first_turn])
    assert traj[first_turn].x >= teacher.config.lift_back_x
    assert acts[first_turn] == "right"  # phi > 0: turn right, toward the middle
    assert abs(traj[-1].phi) > 2.0  # turned around, away from the table


def test_lift_end_condition_is_fixed_length(teacher: Teacher) -> None:
    n = teacher.config.lift_steps
    assert teacher.end_status("lift", State(20.0, 0.0, 3.0), n - 1) is None
    assert teacher.end_status("lift", State(20.0, 0.0, 3.0), n) == "done"


# ---------------------------------------------------------------- loop and start states
def test_loop_order() -> None:
    nb = Teacher.next_behaviour
    assert nb("go", "done") == "pick"
    assert nb("pick", "done") == "lift"
    assert nb("lift", "done") == "go"
    assert nb("pick", "abandoned") == "go"
    assert nb("go", "timeout") == "go"


def test_sample_start_states(teacher: Teacher) -> None:
    rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
    for b in ("go", "pick", "lift"):
        for _ in range(50):
            s = teacher.sample_start_state(b, rng_a)
            assert s == teacher.sample_start_state(b, rng_b)
            assert is_free(s.x, s.y)
            if b == "pick":
                assert teacher.in_pick_zone(s) and target_in_view(s)
            if b == "lift":
                assert teacher.docked(s)
            if b == "go":
                assert not teacher.in_pick_zone(s)


def test_module_functions_and_bad_input(rng: np.random.Generator) -> None:
    s = sample_start_state("pick", rng)
    assert teacher_action(s, "pick") in ("forward", "backward", "right", "left")
    assert teacher_action(State(33.0, 0.0, 0.0), "go") == "forward"
    with pytest.raises(ValueError, match="behaviour"):
        teacher_action(s, "fly")
    with pytest.raises(ValueError, match="behaviour"):
        sample_start_state("fly", rng)
    with pytest.raises(ValueError, match="not finite"):
        teacher_action((math.nan, 0.0, 0.0), "go")
    with pytest.raises(ValueError, match="outside the arena"):
        teacher_action(State(80.0, 0.0, 0.0), "lift")
    with pytest.raises(ValueError, match="Generator"):
        sample_start_state("go", 42)  # type: ignore[arg-type]


def test_teacher_config_validation() -> None:
    with pytest.raises(ValueError, match="pick_controller"):
        TeacherConfig(pick_controller="magic")
    with pytest.raises(ValueError, match="go_end"):
        TeacherConfig(go_end="never")
    with pytest.raises(ValueError, match="lift_steps"):
        TeacherConfig(lift_steps=0)


@pytest.mark.slow
def test_docking_success_200_starts_in_pybullet(teacher: Teacher) -> None:
    """The issue's figure: >= 90 % docked from 200 starts of the learner's distribution."""
    from sim_bullet.docking import evaluate_docking

    res = evaluate_docking(teacher.docking, n=200, seed=1, backend="bullet")
    assert res["success_rate"] >= 0.9
    assert res["mean_steps"] < 30
