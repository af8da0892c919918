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
)
from sim_bullet.docking import docking_cache_paths
from sim_bullet.docking_evaluation import evaluate_twin
from sim_bullet.geometry import DEFAULT_GEOMETRY, is_free, target_in_view, wall_frame


@pytest.fixture(scope="module")
def teacher(_isolated_cache: Path) -> Teacher:
    return Teacher(cache_dir=_isolated_cache)


def run_episode(teacher: Teacher, emb, behaviour: str, start: State, limit: int = 1000):
    teacher.reset_episode(behaviour)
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
    teacher.reset_episode("go")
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
        teacher.reset_episode("go")
        s = tw.reset(start)
        for _ in range(60):
            a = teacher.go_action(s)
            if a == "forward":
                break
            s = tw.apply(a)
        assert abs(wall_frame(s, wall)[2]) >= teacher.config.away_angle - 0.11


def test_go_leaves_corners_diagonally(teacher: Teacher) -> None:
    teacher.reset_episode("go")
    tw = KinematicTwin()
    s = tw.reset(State(3.0, -24.0, 0.5))  # front-right corner, facing the front wall
    for _ in range(60):
        if teacher.go_action(s) == "forward":
            break
        s = tw.apply(teacher.go_action(s))
    # the authors' corner heading: the diagonal, -135 deg here, within the tolerance
    assert math.remainder(s.phi - (-3 * math.pi / 4), 2 * math.pi) == pytest.approx(0.0, abs=0.11)
    for _ in range(10):
        s = tw.apply(teacher.go_action(s))
    assert s.x > 6.0 and s.y > -21.0


def test_go_never_hits_a_wall(teacher: Teacher, rng: np.random.Generator) -> None:
    teacher.reset_episode("go")
    tw = KinematicTwin()
    s = tw.reset(State(33.0, 0.0, 0.3))
    for _ in range(3000):
        s = tw.apply(teacher.go_action(s))
        assert not tw.collided
    assert is_free(s.x, s.y)


#: Facing a wall (or a corner) exactly, in its frame: the authors' 'go' turns left.
FACING_EXACTLY = [
    State(4.0, 10.0, 0.0),  # front wall
    State(62.0, 0.0, math.pi),  # back wall
    State(33.0, -23.0, math.pi / 2),  # right wall
    State(33.0, 23.0, -math.pi / 2),  # left wall
    State(3.0, -24.0, math.pi / 4),  # front-right corner
    State(3.0, 24.0, -math.pi / 4),  # front-left corner
    State(63.0, -24.0, 3 * math.pi / 4),  # back-right corner
    State(63.0, 24.0, -3 * math.pi / 4),  # back-left corner
]


@pytest.mark.parametrize("start", FACING_EXACTLY)
def test_go_turns_left_when_facing_a_wall_exactly(teacher: Teacher, start: State) -> None:
    """Facing a wall exactly it turns left, and keeps turning left (across steps) until
    the away heading is reached, then goes forward."""
    teacher.reset_episode("go")
    tw = KinematicTwin()
    s = tw.reset(start)
    acts = []
    for _ in range(60):
        a = teacher.action(s, "go")
        acts.append(a)
        if a == "forward":
            break
        assert teacher.turning == "left"
        s = tw.apply(a)
    assert acts[-1] == "forward" and set(acts[:-1]) == {"left"}
    assert teacher.turning is None
    limit = teacher.config.away_angle - teacher.config.turn_tolerance
    near = [w for w, d in enumerate((s.x, 66 - s.x, 27 + s.y, 27 - s.y)) if d < 5]
    assert all(abs(wall_frame(s, w)[2]) >= limit for w in near)


def test_go_front_wall_turn_reaches_the_away_heading(teacher: Teacher) -> None:
    teacher.reset_episode("go")
    tw = KinematicTwin()
    s = tw.reset(State(4.0, 10.0, 0.0))
    acts = []
    while (a := teacher.action(s, "go")) != "forward":
        acts.append(a)
        s = tw.apply(a)
    assert acts == ["left"] * 20  # 20 x 0.1 rad >= 120 deg - 0.11 rad
    assert s.phi == pytest.approx(-2.0, abs=1e-9)


def test_go_keeps_its_turning_direction_until_the_away_heading(teacher: Teacher) -> None:
    """The turning state, not the heading, decides the direction once a turn has begun."""
    began, later = State(4.0, 10.0, 0.0), State(4.0, 10.0, 0.3)
    assert teacher.fresh_action(later, "go") == "right"  # a fresh episode: by the heading
    teacher.reset_episode("go")
    assert teacher.action(began, "go") == "left"
    tw = KinematicTwin()
    s = tw.reset(later)
    acts = []
    while (a := teacher.action(s, "go")) != "forward":
        acts.append(a)
        s = tw.apply(a)
    assert set(acts) == {"left"} and len(acts) == 23  # from +0.3 the long way, to -2.0
    assert teacher.turning is None  # the away heading ends the turn
    # reset_episode clears the turning state
    teacher.reset_episode("go")
    assert teacher.action(began, "go") == "left" and teacher.turning == "left"
    teacher.reset_episode("go")
    assert teacher.turning is None
    assert teacher.action(later, "go") == "right"
    # an action for another behaviour starts a fresh episode of it
    assert teacher.action(State(33.0, 0.0, 0.0), "lift") == "left"
    assert teacher.episode_behaviour == "lift" and teacher.turning is None
    assert teacher.action(later, "go") == "right"


def test_fresh_action_and_teacher_action_keep_no_state(teacher: Teacher) -> None:
    teacher.reset_episode("go")
    assert teacher.action(State(4.0, 10.0, 0.0), "go") == "left"
    assert teacher.fresh_action(State(4.0, 10.0, 0.3), "go") == "right"
    assert teacher.turning == "left"  # untouched
    for _ in range(2):
        assert teacher_action(State(4.0, 10.0, 0.3), "go") == "right"
        assert teacher_action(State(4.0, 10.0, 0.0), "go") == "left"


def test_reset_episode_validation(teacher: Teacher) -> None:
    with pytest.raises(ValueError, match="behaviour"):
        teacher.reset_episode("fly")
    with pytest.raises(ValueError, match="lift_steps"):
        teacher.reset_episode("go", lift_steps=20)
    with pytest.raises(ValueError, match="lift_steps"):
        teacher.reset_episode("lift", lift_steps=0)
    teacher.reset_episode("go")


def test_go_end_condition_pick_zone(teacher: Teacher) -> None:
    teacher.reset_episode("go")
    assert not teacher.go_reached_wall
    assert teacher.end_status("go", State(10.0, 0.0, 0.0), 5) is None  # no wall reached yet
    assert teacher.end_status("go", State(4.0, 0.0, 0.0), 6) == "done"  # by the front wall
    assert teacher.go_reached_wall
    assert teacher.end_status("go", State(10.0, 0.0, 0.0), 7) == "done"
    assert teacher.end_status("go", State(10.0, 0.0, math.pi), 5) is None  # target behind
    assert teacher.end_status("go", State(40.0, 0.0, 0.0), 5) is None  # far wall nearer
    assert teacher.end_status("go", State(40.0, 0.0, 0.0), 400) == "timeout"
    assert teacher.end_status("go", State(17.0, 0.0, 0.0), 5) is None  # beyond the starts' box
    assert teacher.end_status("go", State(10.0, 13.0, -0.9), 5) is None  # |y| beyond it
    teacher.reset_episode("go")
    assert not teacher.go_reached_wall


def test_pick_zone_is_where_pick_can_start(teacher: Teacher, rng: np.random.Generator) -> None:
    """Front wall nearest, in the docking starts' box, target in view: a pick start but for
    the heading; 'pick' does not end at once there (unless docked)."""
    n_in = 0
    for _ in range(2000):
        s = State(rng.uniform(1.5, 20.0), rng.uniform(-14.0, 14.0), rng.uniform(-1.5, 1.5))
        if not is_free(s.x, s.y) or not teacher.in_pick_zone(s):
            continue
        n_in += 1
        assert s.x < 16.0 and abs(s.y) < 12.0 and target_in_view(s) and teacher.front_nearest(s)
        assert teacher.end_status("pick", s, 1) in (None, "done")
    assert n_in > 100
    starts = [teacher.sample_start_state("pick", rng) for _ in range(300)]
    assert np.mean([teacher.in_pick_zone(s) for s in starts]) > 0.95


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
    assert teacher.end_status("pick", State(10.0, 0.0, 2.0), 3) == "abandoned"  # lost
    assert teacher.target_visible(State(10.0, 0.0, 0.0))
    assert not teacher.target_visible(State(10.0, 0.0, 2.0))
    # the timeout: 50 steps of docking, then at most 5 of the left turn
    assert teacher.end_status("pick", State(10.0, 0.0, 0.0), 54) is None
    assert teacher.end_status("pick", State(10.0, 0.0, 0.0), 55) == "abandoned"


def test_pick_turns_left_after_its_timeout(teacher: Teacher) -> None:
    """The authors' teacher stops docking after 200 calls of its behaviour routine (50
    steps at 4 calls per step) and turns left (their motor unit 3: phi decreases)."""
    s = State(12.0, 0.0, 0.0)  # the learner drives forward here (test below)
    teacher.reset_episode("pick")
    actions = [teacher.action(s, "pick") for _ in range(55)]
    assert actions[:50] == [teacher.docking(s)] * 50 and actions[50:] == ["left"] * 5
    assert teacher.fresh_action(s, "pick") == teacher.docking(s)  # a new episode docks again
    teacher.reset_episode("pick")
    assert teacher.action(s, "pick") == teacher.docking(s)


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
    assert ok >= 22  # the authors' learner docks from 80-94 % of their starts
    assert 5 <= np.mean(steps) <= 40


def test_scripted_docking_oracle_docks_in_twin() -> None:
    res = evaluate_twin(ScriptedDocking(), n=300, seed=4)
    assert res["success_rate"] >= 0.9


def test_learner_agrees_with_oracle_on_straight_approach(teacher: Teacher) -> None:
    s = State(12.0, 0.0, 0.0)
    assert teacher.pick_action(s) == ScriptedDocking()(s) == "forward"


def test_docking_cache_reused_retrained_and_corruption_detected(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cfg = DockingConfig(n_steps=800, seed=9)
    first = load_or_train_docking(cfg, cache_dir=tmp_path)
    npz, meta = docking_cache_paths(cfg, DEFAULT_GEOMETRY, tmp_path)
    assert npz.exists() and meta.exists()
    again = load_or_train_docking(cfg, cache_dir=tmp_path)
    np.testing.assert_array_equal(first.actor, again.actor)
    # A changed configuration gets its own entry (retrained).
    other = DockingConfig(n_steps=800, seed=10)
    assert docking_cache_paths(other, DEFAULT_GEOMETRY, tmp_path)[0] != npz
    # Corrupt the file: detected, warned about, rebuilt.
    npz.write_bytes(b"not an npz at all")
    with caplog.at_level(logging.WARNING, logger="sim_bullet.docking"):
        rebuilt = load_or_train_docking(cfg, cache_dir=tmp_path)
    assert any("invalid" in r.getMessage() for r in caplog.records)
    np.testing.assert_array_equal(rebuilt.actor, first.actor)
    assert np.load(npz, allow_pickle=False)["actor"].shape == first.actor.shape


# ---------------------------------------------------------------- lift
def test_lift_backs_off_then_turns_by_the_sign_of_phi(teacher: Teacher) -> None:
    for phi, turn in ((0.2, "right"), (-0.2, "left"), (0.0, "left")):
        start = State(2.8, 1.0, phi)
        status, traj, acts = run_episode(teacher, KinematicTwin(), "lift", start)
        assert status == "done"
        assert len(acts) == teacher.config.lift_steps == 40
        first_turn = next(i for i, a in enumerate(acts) if a != "backward")
        assert first_turn > 0 and all(a == "backward" for a in acts[:first_turn])
        assert traj[first_turn].x >= teacher.config.lift_back_x
        assert set(acts[first_turn:]) == {turn}  # then turns until the episode ends
        assert abs(traj[-1].phi) > 2.0  # turned around, away from the table


def test_lift_rule_over_random_states(teacher: Teacher, rng: np.random.Generator) -> None:
    """Never forward; backward whenever x < 14 whatever phi; else turn by the sign of phi."""
    n = 5000
    xs = rng.uniform(1.5, 64.5, n)
    ys = rng.uniform(-25.5, 25.5, n)
    phis = rng.uniform(-math.pi, math.pi, n)
    counts = {"backward": 0, "right": 0, "left": 0}
    for x, y, phi in zip(xs, ys, phis, strict=True):
        s = State(float(x), float(y), float(phi))
        teacher.reset_episode("lift")
        a = teacher.action(s, "lift")
        assert a != "forward"
        assert teacher.fresh_action(s, "lift") == a == teacher_action(s, "lift")
        if x < 14.0:
            assert a == "backward"
        else:
            assert a == ("right" if phi > 0 else "left")
        counts[a] += 1
    assert min(counts.values()) > 500  # every branch exercised
    assert np.sum((xs < 14.0) & (np.abs(phis) > math.pi / 2)) > 300  # backs facing away too


def test_lift_keeps_turning_once_turning(teacher: Teacher) -> None:
    """Once turned (x >= 14), a state a hair below x = 14 (a PyBullet turn may move the axle
    by thousandths) does not send the turned robot backward into the table."""
    teacher.reset_episode("lift")
    assert teacher.action(State(13.0, 0.0, -2.4), "lift") == "backward"
    assert not teacher.lift_turning
    assert teacher.action(State(14.0, 0.0, -2.4), "lift") == "left"
    assert teacher.lift_turning
    assert teacher.action(State(13.9997, 0.0, -2.5), "lift") == "left"
    assert teacher.action(State(13.9997, 0.0, 2.5), "lift") == "right"  # by the sign of phi
    assert teacher.fresh_action(State(13.9997, 0.0, -2.5), "lift") == "backward"
    teacher.reset_episode("lift")
    assert not teacher.lift_turning
    assert teacher.action(State(13.9997, 0.0, -2.5), "lift") == "backward"


def test_lift_length_first_and_afterwards(teacher: Teacher) -> None:
    rng = np.random.default_rng(3)
    draws = [teacher.first_lift_steps(rng) for _ in range(2000)]
    assert set(draws) == set(range(20, 30))  # 20 + U{0..9}
    s = State(20.0, 0.0, 3.0)
    teacher.reset_episode("lift", lift_steps=23)
    assert teacher.lift_steps == 23
    assert teacher.end_status("lift", s, 22) is None
    assert teacher.end_status("lift", s, 23) == "done"
    teacher.reset_episode("lift")  # afterwards: 40
    n = teacher.config.lift_steps
    assert teacher.lift_steps == n == 40
    assert teacher.end_status("lift", s, n - 1) is None
    assert teacher.end_status("lift", s, n) == "done"


def test_recording_first_lift_is_short_the_others_40() -> None:
    from sim_bullet import record_demonstrations

    for seed in (1, 2, 3):
        df = record_demonstrations(
            3000,
            seed=seed,
            segment_steps=600,
            backend="twin",
            cache=False,
            progress=False,
            teacher_config=TeacherConfig(pick_controller="scripted"),
        )
        ep = df.groupby("episode").agg(b=("behaviour", "first"), n=("step", "size")).iloc[:-1]
        lifts = ep[ep.b == "lift"].n.to_numpy()
        assert len(lifts) >= 10
        assert 20 <= lifts[0] <= 29
        assert (lifts[1:] == 40).all()
        assert "forward" not in set(df.loc[df.behaviour == "lift", "action"])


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
            if b == "pick":  # the authors' docking starts
                assert s.phi == 0.0 and 0.0 <= s.x < 16.0 and -12.0 <= s.y < 12.0
                assert target_in_view(s) and not teacher.docked(s)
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
    with pytest.raises(ValueError, match="lift_first_max"):
        TeacherConfig(lift_first_min=30, lift_first_max=29)


@pytest.mark.slow
def test_docking_success_200_starts_in_pybullet(teacher: Teacher) -> None:
    """The teacher docks in PyBullet from >= 75 % of 200 of the authors' docking starts (the
    authors' learner docks from 80-94 % of their starts in their kinematic world)."""
    from sim_bullet.docking_evaluation import evaluate_docking

    res = evaluate_docking(teacher.docking, n=200, seed=1, backend="bullet")
    assert res["success_rate"] >= 0.75
    assert 10 < res["mean_steps"] < 35
