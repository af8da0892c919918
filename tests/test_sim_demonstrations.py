"""Demonstration tables: schema, loop, determinism across workers, cache integrity."""

from __future__ import annotations

import itertools
import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sim_bullet import (
    ACTIONS,
    BEHAVIOURS,
    COLUMNS,
    DockingConfig,
    KinematicTwin,
    Teacher,
    TeacherConfig,
    record_demonstrations,
    vision_frame,
)
from sim_bullet.demonstrations import (
    DemonstrationConfig,
    demonstration_cache_path,
    docking_for,
    run_segment,
)
from sim_bullet.geometry import vision_frame_unchecked


@pytest.fixture(scope="module")
def jump_df() -> pd.DataFrame:
    return record_demonstrations(3000, seed=7, mode="jump", cache=False, progress=False)


@pytest.fixture(scope="module")
def cont_df() -> pd.DataFrame:
    return record_demonstrations(3000, seed=7, mode="continue", cache=False, progress=False)


def test_schema_and_dtypes(jump_df: pd.DataFrame) -> None:
    df = jump_df
    assert tuple(df.columns) == COLUMNS
    assert len(df) == 3000
    assert df["episode"].dtype == np.int64 and df["step"].dtype == np.int64
    for c in ("x", "y", "phi", "vision_x", "vision_y", "vision_phi"):
        assert df[c].dtype == np.float64
    assert df["direction_change"].dtype == bool
    assert set(df["behaviour"]) == {"go", "pick", "lift"}
    assert set(df["action"]) <= {"forward", "backward", "right", "left"}
    json.dumps(df.attrs)  # JSON-serialisable metadata
    for k in ("arena_units", "seed", "mode", "package_version", "config_hash", "n_steps"):
        assert k in df.attrs
    assert df.attrs["seed"] == 7 and df.attrs["mode"] == "jump" and df.attrs["n_steps"] == 3000


def test_episodes_and_steps(jump_df: pd.DataFrame) -> None:
    df = jump_df
    ep = df["episode"].to_numpy()
    assert ep[0] == 0 and np.all(np.diff(ep) >= 0) and np.all(np.diff(ep) <= 1)
    for _, g in df.groupby("episode"):
        assert g["step"].tolist() == list(range(len(g)))
        assert g["behaviour"].nunique() == 1


def test_direction_change_flag(jump_df: pd.DataFrame) -> None:
    a = jump_df["action"].to_numpy()
    expected = np.r_[False, a[1:] != a[:-1]]
    np.testing.assert_array_equal(jump_df["direction_change"].to_numpy(), expected)
    assert jump_df["direction_change"].any()


def test_vision_columns_are_the_vision_frame(jump_df: pd.DataFrame) -> None:
    for row in jump_df.sample(200, random_state=0).itertuples():
        v = vision_frame((row.x, row.y, row.phi), row.behaviour)
        assert (row.vision_x, row.vision_y, row.vision_phi) == pytest.approx(v)


@pytest.mark.parametrize("name", ["jump_df", "cont_df"])
def test_loop_order_in_recording(name: str, request: pytest.FixtureRequest) -> None:
    df = request.getfixturevalue(name)
    seq = df.groupby("episode")["behaviour"].first().tolist()
    allowed = {("go", "pick"), ("go", "go"), ("pick", "lift"), ("pick", "go"), ("lift", "go")}
    assert seq[0] == "go"
    assert all(pair in allowed for pair in itertools.pairwise(seq))
    assert ("pick", "lift") in set(itertools.pairwise(seq))


@pytest.mark.parametrize("name", ["jump_df", "cont_df"])
def test_picks_dock_in_both_modes(name: str, request: pytest.FixtureRequest) -> None:
    df = request.getfixturevalue(name)
    seq = df.groupby("episode")["behaviour"].first()
    after_pick = seq.shift(-1)[seq == "pick"].iloc[:-1]
    # jump: the learner from the authors' placements; continue: the learner from any heading
    assert (after_pick == "lift").mean() >= 0.8, after_pick.value_counts()


def test_the_modes_resolve_the_auto_teacher() -> None:
    jump = DemonstrationConfig(n_steps=10, seed=1).teacher
    cont = DemonstrationConfig(n_steps=10, seed=1, mode="continue").teacher
    assert (jump.go_end, jump.pick_controller) == ("leave_front", "actor_critic")
    assert (cont.go_end, cont.pick_controller) == ("pick_zone", "actor_critic")
    assert jump.docking == DockingConfig()  # the authors' phi = 0 placements
    assert cont.docking == DockingConfig(start_heading="uniform")
    # an explicit choice is kept
    mine = TeacherConfig(pick_controller="actor_critic", go_end="pick_zone")
    assert DemonstrationConfig(n_steps=10, seed=1, mode="continue", teacher=mine).teacher == mine
    scripted = TeacherConfig(pick_controller="scripted")
    assert not DemonstrationConfig(n_steps=10, seed=1, teacher=scripted).teacher.uses_learner
    assert TeacherConfig().uses_learner


def test_continue_mode_is_physically_continuous(cont_df: pd.DataFrame) -> None:
    # Within a segment (2000 steps) consecutive states are one control step apart.
    d = np.hypot(np.diff(cont_df["x"][:2000]), np.diff(cont_df["y"][:2000]))
    assert d.max() < 0.95


def test_jump_mode_replaces_at_behaviour_changes(jump_df: pd.DataFrame) -> None:
    d = np.hypot(np.diff(jump_df["x"]), np.diff(jump_df["y"]))
    new_ep = np.diff(jump_df["episode"].to_numpy()) == 1
    assert d[~new_ep].max() < 0.95
    assert d[new_ep].max() > 2.0


def _lengths(df: pd.DataFrame) -> pd.DataFrame:
    lengths = df.groupby("episode").agg(b=("behaviour", "first"), n=("step", "size"))
    return lengths.iloc[:-1]  # the last episode may be truncated


def test_behaviour_lengths_and_actions(jump_df: pd.DataFrame) -> None:
    full = _lengths(jump_df)
    lifts = full[full.b == "lift"].n.to_numpy()
    assert 20 <= lifts[0] <= 29  # the recording's first 'lift': 20 + U{0..9}
    assert (lifts[1:] == 40).all()  # afterwards 40
    assert 5 <= full[full.b == "pick"].n.mean() <= 40
    freq = jump_df.groupby("behaviour")["action"].value_counts(normalize=True)
    assert freq["lift"]["backward"] > 0.2
    assert "forward" not in freq["lift"]  # 'lift' never drives forward
    assert freq["go"]["forward"] > 0.5
    assert "backward" not in freq["go"]


@pytest.mark.parametrize("name", ["jump_df", "cont_df"])
def test_mean_behaviour_lengths(name: str, request: pytest.FixtureRequest) -> None:
    """Printed (``-s``): the paper says a behaviour lasts about 25 steps on average."""
    full = _lengths(request.getfixturevalue(name))
    means = full.groupby("b")["n"].agg(["count", "mean"]).reindex(["go", "pick", "lift"])
    print(f"\n{name}: mean length over all behaviours {full.n.mean():.1f} steps")
    print(means.round(1).to_string())
    assert means["count"].min() >= 3
    assert 5 <= full.n.mean() <= 150


def _segment_step_by_step(cfg: DemonstrationConfig, index: int, quota: int) -> pd.DataFrame:
    """:func:`run_segment` written out row by row (twin backend): the reference."""
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed, spawn_key=(index,)))
    teacher = Teacher(cfg.teacher, cfg.arena.geometry, docking_policy=docking_for(cfg))
    policies = {"go": teacher.go_action, "pick": teacher.pick_action, "lift": teacher.lift_action}
    twin = KinematicTwin(geometry=cfg.arena.geometry)
    behaviour, episode, first_lift, rows = "go", 0, index == 0, []
    state = twin.reset(teacher.sample_start_state(behaviour, rng))
    while len(rows) < quota:
        lift_steps = None
        if behaviour == "lift" and first_lift:
            lift_steps, first_lift = teacher.first_lift_steps(rng), False
        teacher.reset_episode(behaviour, lift_steps=lift_steps)
        step, status = 0, None
        while status is None:
            action = policies[behaviour](state)
            vision = vision_frame_unchecked(state, behaviour, cfg.arena.geometry)
            b, a = BEHAVIOURS.index(behaviour), ACTIONS.index(action)
            rows.append((episode, step, b, *state, *vision, a))
            state = twin.apply(action)
            step += 1
            status = teacher.end_status(behaviour, state, step)
        episode += 1
        behaviour = teacher.next_behaviour(behaviour, status)
        if cfg.mode == "jump":
            state = twin.reset(teacher.sample_start_state(behaviour, rng))
    names = ["episode", "step", "behaviour", "x", "y", "phi", "vision_x", "vision_y"]
    df = pd.DataFrame(rows, columns=[*names, "vision_phi", "action"])
    return df.astype({"behaviour": np.int8, "action": np.int8})


@pytest.mark.parametrize(("mode", "index"), [("jump", 0), ("jump", 1), ("continue", 0)])
def test_segment_columns_are_the_rows_step_by_step(mode: str, index: int) -> None:
    """The segment keeps per step only state, vision frame and action, and derives the
    episode, step and behaviour columns from the episodes' lengths."""
    cfg = DemonstrationConfig(n_steps=600, seed=9, mode=mode, backend="twin")
    got = pd.DataFrame(run_segment(cfg, index, 600, docking_for(cfg)))
    expected = _segment_step_by_step(cfg, index, 600)
    assert len(got) >= 600 and got["episode"].iloc[-1] > 3
    pd.testing.assert_frame_equal(got, expected, check_exact=True)


def test_same_seed_identical_with_1_and_2_workers() -> None:
    kw = {"seed": 3, "mode": "jump", "cache": False, "progress": False, "segment_steps": 500}
    one = record_demonstrations(2600, workers=1, **kw)
    two = record_demonstrations(2600, workers=2, **kw)
    pd.testing.assert_frame_equal(one, two, check_exact=True)
    assert one.attrs == two.attrs
    lifts = _lengths(one).query("b == 'lift'").n.to_numpy()  # 6 segments, one first 'lift'
    assert 20 <= lifts[0] <= 29 and (lifts[1:] == 40).all()
    other = record_demonstrations(2600, workers=1, **{**kw, "seed": 4})
    assert not one[["x", "y"]].equals(other[["x", "y"]])


def test_prefix_consistency() -> None:
    kw = {"seed": 5, "cache": False, "progress": False, "segment_steps": 400, "backend": "twin"}
    short = record_demonstrations(700, **kw)
    long = record_demonstrations(1500, **kw)
    pd.testing.assert_frame_equal(short, long.iloc[:700].reset_index(drop=True), check_exact=True)


def test_cache_roundtrip_and_corruption(
    _isolated_cache: Path, caplog: pytest.LogCaptureFixture
) -> None:
    # The session cache root holds the trained docking learner; the table's entry is new.
    kw = {"seed": 2, "progress": False, "cache_dir": _isolated_cache, "backend": "twin"}
    first = record_demonstrations(800, **kw)
    cfg = DemonstrationConfig(n_steps=800, seed=2, backend="twin")
    path = demonstration_cache_path(cfg, _isolated_cache)
    assert path.exists() and path.with_suffix(".json").exists()
    assert not list(path.parent.glob("*.tmp"))  # atomic write leaves no temporary
    cached = record_demonstrations(800, **kw)
    pd.testing.assert_frame_equal(first, cached, check_exact=True)
    assert cached.attrs == first.attrs
    # 1) garbage bytes: read fails -> warning and rebuild
    path.write_bytes(b"PAR1 garbage")
    with caplog.at_level(logging.WARNING, logger="sim_bullet.demonstrations"):
        rebuilt = record_demonstrations(800, **kw)
    assert any("invalid" in r.getMessage() for r in caplog.records)
    pd.testing.assert_frame_equal(first, rebuilt, check_exact=True)
    # 2) a valid parquet file with altered content: checksum mismatch -> rebuild
    caplog.clear()
    tampered = first.copy()
    tampered.loc[0, "x"] += 1.0
    tampered.to_parquet(path)
    with caplog.at_level(logging.WARNING, logger="sim_bullet.demonstrations"):
        rebuilt = record_demonstrations(800, **kw)
    assert any("SHA-256" in r.getMessage() for r in caplog.records)  # checksum mismatch
    assert rebuilt.loc[0, "x"] == first.loc[0, "x"]


def test_cache_key_depends_on_configuration(_isolated_cache: Path) -> None:
    a = DemonstrationConfig(n_steps=100, seed=1)
    b = DemonstrationConfig(n_steps=100, seed=1, teacher=TeacherConfig(lift_steps=30))
    c = DemonstrationConfig(n_steps=100, seed=1, mode="continue")
    # the session's cache: its docking learners are trained once for all the tests
    paths = {demonstration_cache_path(x, _isolated_cache) for x in (a, b, c)}
    assert len(paths) == 3


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_steps": 0, "seed": 1}, "n_steps"),
        ({"n_steps": 10, "seed": -1}, "seed"),
        ({"n_steps": 10, "seed": 1, "mode": "teleport"}, "mode"),
        ({"n_steps": 10, "seed": 1, "backend": "mujoco"}, "backend"),
        (
            {
                "n_steps": 10,
                "seed": 1,
                "mode": "continue",
                "teacher_config": TeacherConfig(go_end="leave_front"),
            },
            "leave_front",
        ),
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    n = kwargs.pop("n_steps")
    with pytest.raises(ValueError, match=match):
        record_demonstrations(n, cache=False, progress=False, **kwargs)


def test_bad_workers() -> None:
    with pytest.raises(ValueError, match="workers"):
        record_demonstrations(10, seed=1, workers=0, cache=False, progress=False)


@pytest.mark.slow
def test_workers_identical_on_a_larger_table() -> None:
    kw = {"seed": 11, "mode": "continue", "cache": False, "progress": False}
    one = record_demonstrations(20_000, workers=1, **kw)
    two = record_demonstrations(20_000, workers=2, **kw)
    pd.testing.assert_frame_equal(one, two, check_exact=True)
