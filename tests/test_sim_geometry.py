"""Geometry, frames, vocabulary and input validation of sim_bullet (no physics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bullet import ACTIONS, BEHAVIOURS, DEFAULT_GEOMETRY, State, nearest_wall, vision_frame
from sim_bullet.embodiment import KinematicTwin
from sim_bullet.geometry import (
    ArenaGeometry,
    check_free,
    check_in_arena,
    target_in_view,
    target_polar,
    wall_frame,
)
from sim_bullet.kinematics import kinematic_step
from sim_bullet.vocabulary import as_state, check_action, check_behaviour, wrap_angle

G = DEFAULT_GEOMETRY


def test_vocabulary_contract() -> None:
    assert ACTIONS == ("forward", "backward", "right", "left")
    assert BEHAVIOURS == ("go", "pick", "lift")
    s = State(1.0, 2.0, 3.0)
    assert (s.x, s.y, s.phi) == (1.0, 2.0, 3.0)


def test_arena_dimensions_in_metres() -> None:
    assert G.depth * G.unit_m == pytest.approx(1.98)
    assert G.width * G.unit_m == pytest.approx(1.62)
    assert G.half_width == 27.0


@pytest.mark.parametrize("a", [0.0, 1.0, -1.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 7.5])
def test_wrap_angle_range(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-12)


def test_wrap_pi_maps_to_plus_pi() -> None:
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)


def test_kinematics_follow_design() -> None:
    s = State(30.0, 0.0, 0.0)
    f, _ = kinematic_step(s, "forward")
    assert f == pytest.approx(State(29.1, 0.0, 0.0))
    b, _ = kinematic_step(s, "backward")
    assert b == pytest.approx(State(30.9, 0.0, 0.0))
    r, _ = kinematic_step(s, "right")
    assert r.phi == pytest.approx(0.1) and (r.x, r.y) == (30.0, 0.0)
    # Rotated right by 90 deg the robot faces the right wall (y < 0).
    f2, _ = kinematic_step(State(30.0, 0.0, math.pi / 2), "forward")
    assert f2.y == pytest.approx(-0.9) and f2.x == pytest.approx(30.0)


def test_slightly_overlapping_recorded_states_are_accepted() -> None:
    # Physical contacts penetrate by a few hundredths of a unit; such states stay valid.
    tw = KinematicTwin()
    s = tw.reset(State(2.45, 1.0, 0.0))
    assert s.x == 2.45
    tw.apply("forward")  # cannot go deeper
    assert tw.state.x == pytest.approx(2.45) and tw.collided
    tw.apply("backward")  # can leave
    assert tw.state.x == pytest.approx(3.35) and not tw.collided


def test_twin_stops_at_walls_and_table() -> None:
    tw = KinematicTwin(state=State(3.0, 0.0, 0.0))
    s = tw.apply("forward")
    assert tw.collided
    assert s.x == pytest.approx(G.table_depth + G.robot_radius, abs=1e-6)
    tw.reset(State(30.0, -24.0, math.pi / 2))
    for _ in range(5):
        s = tw.apply("forward")
    assert s.y == pytest.approx(-G.half_width + G.robot_radius, abs=1e-6)
    assert s.x == pytest.approx(30.0)


def test_vision_frame_front_wall_is_raw_state() -> None:
    s = State(10.0, -3.0, 0.4)
    assert nearest_wall(s) == 0
    assert vision_frame(s) == pytest.approx(tuple(s))


def test_vision_frame_back_wall() -> None:
    s = State(60.0, 5.0, math.pi - 0.2)  # near the back wall, nearly facing it
    vx, vy, vphi = vision_frame(s)
    assert nearest_wall(s) == 1
    assert vx == pytest.approx(6.0)
    assert vy == pytest.approx(-5.0)
    assert vphi == pytest.approx(-0.2)


def test_vision_frame_side_walls() -> None:
    # Right wall (y = -27), facing it (phi = +pi/2); its right-hand side is the back (x > 33).
    s = State(40.0, -24.0, math.pi / 2 + 0.3)
    assert vision_frame(s) == pytest.approx((3.0, 33.0 - 40.0, 0.3))
    s = State(20.0, 25.0, -math.pi / 2)  # left wall, facing it
    assert vision_frame(s) == pytest.approx((2.0, 20.0 - 33.0, 0.0))


def test_vision_frame_turning_right_increases_vphi_in_every_frame() -> None:
    for s in [State(5, 0, 0.2), State(60, 0, 3.0), State(33, -25, 1.0), State(33, 25, -2.0)]:
        v0 = vision_frame(s)[2]
        v1 = vision_frame(kinematic_step(s, "right")[0])[2]
        assert wrap_angle(v1 - v0) == pytest.approx(0.1)


def test_vision_frame_pick_and_lift_use_front_wall() -> None:
    s = State(20.0, 20.0, 1.0)  # nearest wall is the left one
    assert nearest_wall(s) == 3
    assert vision_frame(s, "pick") == pytest.approx(tuple(s))
    assert vision_frame(s, "lift") == pytest.approx(tuple(s))
    assert vision_frame(s, "go") == vision_frame(s)
    assert vision_frame(State(50.0, 0.0, 0.0), "pick")[0] == 33.0  # clipped to the encoder range


def test_vision_frame_ranges(rng: np.random.Generator) -> None:
    for _ in range(2000):
        s = State(rng.uniform(0, 66), rng.uniform(-27, 27), rng.uniform(-math.pi, math.pi))
        for b in (None, *BEHAVIOURS):
            vx, vy, vphi = vision_frame(s, b)
            assert 0.0 <= vx <= 33.0
            assert -33.0 <= vy <= 33.0
            assert -math.pi < vphi <= math.pi


def test_wall_frames_are_rotations(rng: np.random.Generator) -> None:
    # Distances to the wall equal the plain geometric distances.
    for _ in range(200):
        s = State(rng.uniform(0, 66), rng.uniform(-27, 27), rng.uniform(-3, 3))
        d = (s.x, 66 - s.x, 27 + s.y, 27 - s.y)
        for w in range(4):
            assert wall_frame(s, w)[0] == pytest.approx(d[w])


def test_target_bearing_signs() -> None:
    dist, b = target_polar(State(10.0, 0.0, 0.0))
    assert dist == pytest.approx(10.0) and b == pytest.approx(0.0)
    _, b = target_polar(State(10.0, 5.0, 0.0))  # left of the centre line: target to the right
    assert b > 0
    assert not target_in_view(State(10.0, 0.0, math.pi))


@pytest.mark.parametrize("bad", ["jump", "Forward", None, 1])
def test_unknown_action(bad: object) -> None:
    with pytest.raises(ValueError, match="action"):
        check_action(bad)
    with pytest.raises(ValueError, match="expected one of"):
        KinematicTwin().apply(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", ["walk", "", None, 3])
def test_unknown_behaviour(bad: object) -> None:
    with pytest.raises(ValueError, match="behaviour"):
        check_behaviour(bad)
    with pytest.raises(ValueError, match="behaviour"):
        KinematicTwin(behaviour=bad if bad is not None else "x")


@pytest.mark.parametrize(
    "state", [State(-1.0, 0.0, 0.0), State(67.0, 0.0, 0.0), State(30.0, 28.0, 0.0)]
)
def test_state_outside_arena(state: State) -> None:
    with pytest.raises(ValueError, match="outside the arena"):
        check_in_arena(state)
    with pytest.raises(ValueError, match="outside"):
        vision_frame(state)


@pytest.mark.parametrize(
    "state", [State(0.5, 10.0, 0.0), State(2.3, 0.0, 0.0), State(30.0, 26.0, 0.0)]
)
def test_state_outside_free_space(state: State) -> None:
    with pytest.raises(ValueError, match="free space"):
        check_free(state)
    with pytest.raises(ValueError, match="free space"):
        KinematicTwin().reset(state)


@pytest.mark.parametrize("state", [(math.nan, 0, 0), (10, math.inf, 0), (10, 0, math.nan)])
def test_nan_in_state(state: tuple) -> None:
    with pytest.raises(ValueError, match="not finite"):
        as_state(state)
    with pytest.raises(ValueError, match="not finite"):
        vision_frame(state)
    with pytest.raises(ValueError, match="not finite"):
        KinematicTwin().reset(state)


def test_not_a_state() -> None:
    with pytest.raises(ValueError, match="not a state"):
        as_state((1.0, 2.0))
    with pytest.raises(ValueError, match="not a state"):
        as_state("abc")


def test_geometry_validation() -> None:
    with pytest.raises(ValueError, match="depth"):
        ArenaGeometry(depth=-1.0)
    with pytest.raises(ValueError, match="view_depth"):
        ArenaGeometry(view_depth=0.0)


def test_sim_bullet_never_imports_mirror_analysis_or_gymnasium() -> None:
    import subprocess
    import sys

    code = (
        "import sys, sim_bullet, sim_bullet.demonstrations, sim_bullet.report;"
        "bad = [m for m in ('mirror_analysis', 'gymnasium') if m in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
