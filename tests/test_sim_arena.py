"""The PyBullet arena: lifetime, placement, calibration of a step, rendering, embodiments."""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

from sim_bullet import Arena, ArenaConfig, BulletEmbodiment, KinematicTwin, State, robot_urdf_path
from sim_bullet.calibration import measure, measure_step

# Tolerances measured with `python -m sim_bullet.calibration --steps 4000` (docs/arena.md):
# forward 0.9007 +- 0.0047 (range 0.890..0.910), turn 0.1001 +- 0.0056 (0.074..0.123),
# lateral drift <= 0.009, translation during a turn <= 0.027, turn during a translation <= 0.013.
STEP_TOL = 0.02
TURN_TOL = 0.035
CROSS_TRANSLATION_TOL = 0.04
CROSS_TURN_TOL = 0.02


def test_urdf_is_package_data() -> None:
    path = robot_urdf_path()
    assert path.endswith("robot.urdf")
    with open(path) as fh:
        text = fh.read()
    assert "left_wheel_joint" in text and "right_wheel_joint" in text and "caster" in text


def test_close_is_idempotent_and_context_manager() -> None:
    with Arena() as a:
        cid = a.client_id
        assert pybullet.getConnectionInfo(physicsClientId=cid)["isConnected"] == 1
    assert a.closed
    assert pybullet.getConnectionInfo(physicsClientId=cid)["isConnected"] == 0
    a.close()  # second close is a no-op
    with pytest.raises(RuntimeError, match="closed"):
        a.apply("forward")


def test_200_arenas_leave_no_client_behind() -> None:
    probe = pybullet.connect(pybullet.DIRECT)
    pybullet.disconnect(probe)
    ids = []
    for _ in range(200):
        a = Arena()
        ids.append(a.client_id)
        a.close()
    assert all(pybullet.getConnectionInfo(physicsClientId=i)["isConnected"] == 0 for i in ids)
    # The lowest free client slot is the same as before: nothing leaked.
    again = pybullet.connect(pybullet.DIRECT)
    try:
        assert again == probe
    finally:
        pybullet.disconnect(again)


def test_many_arenas_coexist() -> None:
    arenas = [Arena() for _ in range(3)]
    try:
        for i, a in enumerate(arenas):
            a.reset(State(20.0 + i, 0.0, 0.0))
        for a in arenas:
            a.apply("forward")
        xs = [a.state.x for a in arenas]
        assert xs == pytest.approx([19.1, 20.1, 21.1], abs=STEP_TOL)
    finally:
        for a in arenas:
            a.close()


def test_reset_places_exactly(rng: np.random.Generator) -> None:
    with Arena() as a:
        for _ in range(20):
            s = State(rng.uniform(5, 60), rng.uniform(-20, 20), rng.uniform(-math.pi, math.pi))
            got = a.reset(s)
            assert got.x == pytest.approx(s.x, abs=1e-6)
            assert got.y == pytest.approx(s.y, abs=1e-6)
            assert math.remainder(got.phi - s.phi, 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
            a.apply("forward")  # moves, then a reset puts it back exactly at rest
            got = a.reset(s)
            assert got.x == pytest.approx(s.x, abs=1e-6)


def test_reset_rejects_bad_states() -> None:
    with Arena() as a:
        with pytest.raises(ValueError, match="not finite"):
            a.reset((math.nan, 0.0, 0.0))
        with pytest.raises(ValueError, match="outside"):
            a.reset(State(70.0, 0.0, 0.0))
        with pytest.raises(ValueError, match="unknown action"):
            a.apply("jump")


def test_calibration_of_a_step() -> None:
    df = measure(n_steps=400, seed=3)
    fwd = df[df.action == "forward"]
    back = df[df.action == "backward"]
    turns = df[df.action.isin(["right", "left"])]
    assert fwd.along.mean() == pytest.approx(0.9, abs=0.005)
    assert back.along.mean() == pytest.approx(-0.9, abs=0.005)
    assert (fwd.along - 0.9).abs().max() <= STEP_TOL
    assert (back.along + 0.9).abs().max() <= STEP_TOL
    right = df[df.action == "right"].turn
    left = df[df.action == "left"].turn
    assert right.mean() == pytest.approx(0.1, abs=0.005)
    assert left.mean() == pytest.approx(-0.1, abs=0.005)
    assert (turns.turn.abs() - 0.1).abs().max() <= TURN_TOL
    # Cross-talk: drift during translations, translation during turns.
    assert df[df.action.isin(["forward", "backward"])].lateral.abs().max() <= CROSS_TRANSLATION_TOL
    assert df[df.action.isin(["forward", "backward"])].turn.abs().max() <= CROSS_TURN_TOL
    assert np.hypot(turns.along, turns.lateral).max() <= CROSS_TRANSLATION_TOL


def test_measure_step_decomposition() -> None:
    m = measure_step(State(10, 0, math.pi / 2), State(10, -0.9, math.pi / 2 + 0.1), "forward")
    assert m.along == pytest.approx(0.9)
    assert m.lateral == pytest.approx(0.0, abs=1e-12)
    assert m.turn == pytest.approx(0.1)


def test_robot_stays_upright_and_steps_start_at_rest(rng: np.random.Generator) -> None:
    with Arena() as a:
        a.reset(State(33.0, 0.0, 0.0))
        for _ in range(200):
            a.apply(["forward", "backward", "right", "left"][int(rng.integers(4))])
            s = a.state
            if not (10 < s.x < 56 and abs(s.y) < 17):
                a.reset(State(33.0, 0.0, float(rng.uniform(-3, 3))))
        _, quat = a.pose3d()
        roll, pitch, _ = pybullet.getEulerFromQuaternion(quat)
        assert abs(roll) < 0.02 and abs(pitch) < 0.02
        lin, ang = a.client.getBaseVelocity(a.robot_id)
        assert np.linalg.norm(lin) < 0.02 and np.linalg.norm(ang) < 0.2


def test_physics_matches_twin_over_a_sequence() -> None:
    seq = ["forward"] * 8 + ["right"] * 5 + ["forward"] * 6 + ["left"] * 9 + ["backward"] * 4
    start = State(30.0, 5.0, 0.3)
    tw = KinematicTwin(state=start)
    with BulletEmbodiment() as emb:
        emb.reset(start)
        for a in seq:
            emb.apply(a)
            tw.apply(a)
        ps, ts = emb.state, tw.state
    assert math.hypot(ps.x - ts.x, ps.y - ts.y) < 0.3
    assert abs(math.remainder(ps.phi - ts.phi, 2 * math.pi)) < 0.1


def test_physics_stops_at_the_table_like_the_twin() -> None:
    with Arena() as a:
        a.reset(State(6.0, 0.0, 0.0))
        for _ in range(8):
            s = a.apply("forward")
    assert s.x == pytest.approx(2.5, abs=0.1)  # table face (1) + robot radius (1.5)
    assert abs(s.y) < 0.2


def test_sleeping_fixed_bodies_change_no_bit_of_the_physics() -> None:
    """The floor, walls, table and target sleep (``Arena.static_ids``, for speed); the robot
    moves, pushes into walls and the table, and is reset exactly as with them awake."""
    awake = pybullet.ACTIVATION_STATE_WAKE_UP | pybullet.ACTIVATION_STATE_DISABLE_SLEEPING
    moves = (["forward"] * 8 + ["right"] * 3 + ["backward"] * 2) * 2
    starts = [
        State(6.0, 0.0, 0.0),  # into the table
        State(30.0, -23.0, math.pi / 2),  # into the right wall
        State(4.0, 22.0, -0.8),  # into the front-left corner
        State(62.0, 3.0, math.pi - 0.2),  # into the back wall
    ]
    with Arena() as asleep, Arena() as woken:
        bodies = set(range(asleep.client.getNumBodies()))
        assert bodies == {*asleep.static_ids, asleep.robot_id}
        for body in woken.static_ids:
            woken.client.changeDynamics(body, -1, activationState=awake)
        touched = set()
        for start in starts:
            assert asleep.reset(start) == woken.reset(start)
            for action in moves:
                assert asleep.apply(action) == woken.apply(action)
                assert asleep.pose3d() == woken.pose3d()
                touched |= {c[2] for c in asleep.client.getContactPoints(asleep.robot_id)}
        assert touched == {asleep.floor_id, asleep.table_id, *asleep.wall_ids}


def test_a_rebuilt_arena_runs_as_a_new_one() -> None:
    moves = ["forward"] * 8 + ["left"] * 4 + ["backward"] * 3
    with Arena() as used, Arena() as new:
        used.reset(State(6.0, 1.0, 0.2))
        for action in moves:  # against the table: contacts, warm-started impulses
            used.apply(action)
        used.rebuild()
        assert (used.robot_id, used.static_ids) == (new.robot_id, new.static_ids)
        assert used.state == new.state and used.pose3d() == new.pose3d()
        for start in (State(6.0, 0.0, 0.0), State(30.0, -23.0, math.pi / 2)):
            assert used.reset(start) == new.reset(start)
            for action in moves:
                assert used.apply(action) == new.apply(action)


def test_the_shared_arena_is_one_client_rebuilt_per_use() -> None:
    first = Arena.shared()
    first.reset(State(20.0, 5.0, 1.0))
    first.apply("forward")
    again = Arena.shared(ArenaConfig())
    assert again is first and again.client_id == first.client_id
    assert again.state == pytest.approx(State(33.0, 0.0, 0.0), abs=1e-6)  # rebuilt as new
    other = Arena.shared(ArenaConfig(solver_iterations=30))  # another configuration
    assert other is not first and first.closed and other.config.solver_iterations == 30
    other.close()
    renewed = Arena.shared()  # after a close: a new client
    assert renewed is not other and not renewed.closed


def test_top_down_image() -> None:
    with Arena() as a:
        a.reset(State(30.0, 0.0, 0.0))
        img = a.top_down_image(120)
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[1] == 120 and img.shape[0] == round(120 * 66 / 54)
    assert img.std() > 5  # not a blank frame
    # The orange target sits at the top middle of the image (front wall at the top).
    top = img[: img.shape[0] // 8, img.shape[1] // 3 : 2 * img.shape[1] // 3].reshape(-1, 3)
    orange = (top[:, 0] > 180) & (top[:, 1] > 80) & (top[:, 1] < 190) & (top[:, 2] < 80)
    assert orange.any()


def test_embodiment_protocol_both_backends() -> None:
    for emb in (KinematicTwin(), BulletEmbodiment()):
        with emb:
            s = emb.reset(State(20.0, 20.0, 1.0))
            assert isinstance(s, State)
            emb.set_behaviour("go")
            assert emb.behaviour == "go"
            assert emb.vision_frame()[0] == pytest.approx(7.0, abs=1e-6)  # left wall nearest
            emb.set_behaviour("pick")
            assert emb.vision_frame() == pytest.approx(tuple(emb.state))
            assert emb.vision_frame(State(60.0, 0.0, 0.0))[0] == 33.0
            s2 = emb.apply("left")
            assert s2.phi == pytest.approx(0.9, abs=TURN_TOL)
            assert emb.teacher_action("go", State(30.0, 0.0, 0.0)) == "forward"
            with pytest.raises(ValueError, match="behaviour"):
                emb.set_behaviour("dance")


def test_arena_config_validation() -> None:
    with pytest.raises(ValueError, match="substeps"):
        ArenaConfig(substeps=0)
    with pytest.raises(ValueError, match="drive_substeps"):
        ArenaConfig(substeps=4, drive_substeps=5)
    with pytest.raises(ValueError, match="time_step"):
        ArenaConfig(time_step=float("nan"))
