"""Report helpers: trajectory plots."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from sim_bullet import plot_trajectories


def test_plot_trajectories_dataframe_and_arrays() -> None:
    df = pd.DataFrame(
        {
            "x": [30.0, 29.1, 28.2, 28.2],
            "y": [0.0, 0.0, 0.0, 0.0],
            "behaviour": ["go"] * 2 + ["pick"] * 2,
        }
    )
    fig, ax = plt.subplots()
    try:
        out = plot_trajectories(df, ax)
        assert out is ax
        assert len(ax.lines) >= 3
        assert ax.get_ylim()[0] > ax.get_ylim()[1]  # front wall (x = 0) at the top
        labels = {t.get_text() for t in ax.get_legend().get_texts()}
        assert {"go", "pick"} <= labels
        ax2 = plot_trajectories(
            [np.array([[10, 1, 0], [9, 1, 0]]), np.array([[20, -5], [21, -5]])],
            ax,
            labels=["a", "b"],
        )
        assert ax2 is ax
    finally:
        plt.close(fig)


def test_plot_trajectories_bad_array() -> None:
    fig, ax = plt.subplots()
    try:
        with pytest.raises(ValueError, match="trajectory"):
            plot_trajectories(np.zeros((3, 1)), ax)
    finally:
        plt.close(fig)


# -- closed-loop figures: hand-made trajectories ------------------------------------------
def _episode(behaviour: str, episode: int, start, actions, seed: int = 0) -> list[tuple]:
    """Rows of one episode: the teacher follows ``actions``, the student the same but drifts
    0.5 units to the side, so the two paths differ."""
    from sim_bullet.geometry import step_kinematics
    from sim_bullet.vocabulary import State

    rows = []
    for agent, drift in (("teacher", 0.0), ("student", 0.5)):
        s = State(*start)
        rows.append((seed, behaviour, episode, agent, 0, s.x, s.y, s.phi, None))
        for k, a in enumerate(actions, start=1):
            s = step_kinematics(s, a)
            rows.append((seed, behaviour, episode, agent, k, s.x, s.y + drift * k / 10, s.phi, a))
    return rows


COLUMNS = ["seed", "behaviour", "episode", "agent", "step", "x", "y", "phi", "action"]
GO = ["forward"] * 9 + ["right"] * 6 + ["forward"] * 5


def _trajectories() -> pd.DataFrame:
    rows = []
    for e, y in enumerate((-6.0, 7.0)):
        rows += _episode("go", e, (12.65, y, 0.1), GO)
        rows += _episode("pick", e, (12.0, y, 0.0), ["forward"] * 10)
        rows += _episode("lift", e, (2.8, y / 3, 0.0), ["backward"] * 12 + ["left"] * 5)
    return pd.DataFrame(rows, columns=COLUMNS)


def _path_lines(ax) -> dict[str, list]:
    out: dict[str, list] = {"teacher": [], "student": []}
    for line in ax.lines:
        for agent in out:
            if line.get_gid() == f"{agent} path":
                out[agent].append(line)
    return out


def test_behaviour_trajectories_show_both_agents_in_each_panel() -> None:
    from sim_bullet.episode_plots import plot_behaviour_trajectories

    data = _trajectories()
    outcomes = pd.DataFrame(
        {
            "behaviour": ["go", "go", "pick", "pick", "lift", "lift"],
            "episode": [0, 1] * 3,
            "agent": ["student"] * 6,
            "success": [True, False, True, True, False, True],
        }
    )
    fig = plot_behaviour_trajectories(data, episodes=2, outcomes=outcomes)
    try:
        panels = [ax for ax in fig.axes if ax.get_title()]
        assert [ax.get_title() for ax in panels] == [
            "'go': 2 starts",
            "'pick': 2 starts",
            "'lift': 2 starts",
        ]
        for ax in panels:
            lines = _path_lines(ax)
            assert len(lines["teacher"]) == 2 and len(lines["student"]) == 2
            t, s = lines["teacher"][0], lines["student"][0]
            assert t.get_linestyle() != s.get_linestyle()
            assert t.get_linewidth() > s.get_linewidth()
            assert t.get_zorder() < s.get_zorder()  # the teacher underneath
            assert t.get_color() == s.get_color()  # one colour per start
            assert lines["teacher"][0].get_color() != lines["teacher"][1].get_color()
            assert sum(line.get_gid() == "start" for line in ax.lines) == 2
            assert ax.get_ylim()[0] > ax.get_ylim()[1]  # front wall at the top
        docking = [p for p in panels[1].patches if p.get_gid() == "docking region"]
        assert len(docking) == 1 and not any(
            p.get_gid() == "docking region" for p in panels[0].patches
        )
        legend = {t.get_text() for t in panels[0].get_legend().get_texts()}
        assert legend == {"start 1: student succeeded", "start 2: student failed"}
        shared = {t.get_text() for t in fig.legends[0].get_texts()}
        assert {"teacher", "student", "start", "docked region"} <= shared
        assert panels[1].get_xlim()[0] - panels[1].get_xlim()[1] < 54  # 'pick' zoomed in
    finally:
        plt.close(fig)


def test_go_episode_figure_draws_the_robot_and_both_paths() -> None:
    from sim_bullet.episode_plots import plot_go_episode

    data = _trajectories()
    one = data[(data["behaviour"] == "go") & (data["episode"] == 0)]
    fig = plot_go_episode(one, highlight_step=10)
    try:
        arena, zoom = fig.axes[:2]
        for ax in (arena, zoom):
            lines = _path_lines(ax)
            assert len(lines["teacher"]) == 1 and len(lines["student"]) == 1
            assert lines["teacher"][0].get_linestyle() != lines["student"][0].get_linestyle()
            robots = {p.get_gid() for p in ax.patches}
            assert {"student robot", "teacher robot", "wall margin"} <= robots
        # the zoom marks every step up to 14 and numbers steps 0, 5 and 10 of both agents
        assert len(_path_lines(zoom)["student"][0].get_xdata()) == 15
        assert _path_lines(zoom)["student"][0].get_marker() == "o"
        numbers = {t.get_gid() for t in zoom.texts if t.get_gid()}
        assert {"student step 10", "teacher step 10", "student step 0"} <= numbers
        robot = next(p for p in zoom.patches if p.get_gid() == "student robot")
        at10 = one[(one["agent"] == "student") & (one["step"] == 10)].iloc[0]
        assert robot.center == pytest.approx((at10["y"], at10["x"]))
        assert zoom.get_xlim()[0] - zoom.get_xlim()[1] < 30  # a zoom, not the arena
    finally:
        plt.close(fig)


def test_trajectory_figures_reject_bad_input() -> None:
    from sim_bullet.episode_plots import plot_behaviour_trajectories, plot_go_episode

    data = _trajectories()
    with pytest.raises(ValueError, match=r"lacks columns \['agent'\]"):
        plot_behaviour_trajectories(data.drop(columns="agent"))
    with pytest.raises(ValueError, match=r"unknown behaviour\(s\) \['walk'\]"):
        plot_behaviour_trajectories(data.assign(behaviour="walk"))
    with pytest.raises(ValueError, match=r"unknown behaviour\(s\) \['walk'\]"):
        plot_behaviour_trajectories(data, behaviours=["go", "walk"])
    with pytest.raises(ValueError, match=r"unknown agent\(s\) \['observer'\]"):
        plot_behaviour_trajectories(data.assign(agent="observer"))
    with pytest.raises(ValueError, match="no rows"):
        plot_behaviour_trajectories(data.iloc[:0])
    with pytest.raises(ValueError, match="DataFrame"):
        plot_behaviour_trajectories(data.to_numpy())
    go = data[data["behaviour"] == "go"]
    with pytest.raises(ValueError, match="one episode"):
        plot_go_episode(go)
    with pytest.raises(ValueError, match=r"lacks columns \['phi'\]"):
        plot_go_episode(go[go["episode"] == 0].drop(columns="phi"))
    with pytest.raises(ValueError, match="'go' episode"):
        plot_go_episode(data[(data["behaviour"] == "pick") & (data["episode"] == 0)])
    with pytest.raises(ValueError, match="several seeds"):
        plot_behaviour_trajectories(pd.concat([data, data.assign(seed=1)]))


# -- Fig. 1: the start rule and the closed-loop episode ------------------------------------
@pytest.fixture(scope="module")
def scripted_teacher():
    from sim_bullet.teacher import Teacher, TeacherConfig

    return Teacher(TeacherConfig(pick_controller="scripted", go_end="leave_front"))


@pytest.mark.parametrize("seed", range(4))
def test_fig1_start_is_ten_forward_steps_from_the_wall_margin(scripted_teacher, seed) -> None:
    from analyses.closed_loop import FIG1_STEPS, fig1_start
    from sim_bullet.geometry import step_kinematics, wall_distances

    t = scripted_teacher
    margin = t.config.wall_margin
    start = fig1_start(t, np.random.default_rng(seed))
    assert start == fig1_start(t, np.random.default_rng(seed))  # fixed by the seed
    assert t.front_nearest(start) and not t.in_pick_zone(start)
    s = start
    for _ in range(FIG1_STEPS - 1):
        assert min(wall_distances(s)) >= margin  # outside the margin: the teacher goes on
        s = step_kinematics(s, "forward")
    assert s.x < margin < s.x + 0.9  # step 10 starts half a step inside the margin
    assert step_kinematics(s, "forward").x < margin  # ten forward steps reach it
    assert t.fresh_action(s, "go") in ("right", "left")  # ... where the teacher turns away


def test_fig1_falls_back_to_a_closed_loop_episode_where_the_student_turns(
    scripted_teacher, monkeypatch
) -> None:
    from dataclasses import replace

    from analyses import closed_loop
    from sim_bullet.teacher import Teacher

    class Subject:  # a student that never turns: pushes on into the wall
        seed = 3
        teacher = Teacher(replace(scripted_teacher.config, go_timeout=14))
        network = type("Net", (), {"act": staticmethod(lambda x, y, phi, word: "forward")})()

        def rng(self, stream):
            return np.random.default_rng(0)

    trajectories = _trajectories().assign(seed=3)
    fig1 = closed_loop.fig1_paths(Subject(), trajectories)
    assert set(fig1["origin"]) == {"closed-loop episode 0"}
    assert set(fig1["highlight"]) == {10}  # the student's first turn at a wall
    fig = closed_loop.plot_go_trajectories(fig1)
    try:
        assert len(_path_lines(fig.axes[1])["student"]) == 1
    finally:
        plt.close(fig)
    caption = closed_loop.fig1_caption(fig1)
    assert "closed-loop episode 0" in caption and "seed 3" in caption
    assert (
        "teacher first turns at a wall at step 10; the student first turns at a wall at "
        "step 10" in caption
    )


def test_fig1_caption_of_the_rule_start() -> None:
    from analyses import closed_loop

    go = _trajectories()
    fig1 = go[(go["behaviour"] == "go") & (go["episode"] == 1)].assign(
        episode=-1, origin="start rule", highlight=10
    )
    caption = closed_loop.fig1_caption(fig1)
    assert "start chosen by rule" in caption and "robot is drawn at step 10" in caption
    assert "x = 12.7, y = 7.0 units" in caption
    straight = fig1.assign(action=fig1["action"].where(fig1["agent"] == "teacher", "forward"))
    assert "the student does not turn at a wall" in closed_loop.fig1_caption(straight)


def test_closed_loop_section_writes_both_trajectory_figures(tmp_path) -> None:
    from analyses import closed_loop
    from analyses.report import Report

    tr = _trajectories()
    ep = tr.groupby(["seed", "behaviour", "episode", "agent"], as_index=False).agg(
        steps=("step", "max")
    )
    ep = ep.assign(status="done", success=ep["agent"] == "teacher")
    go = tr[(tr["behaviour"] == "go") & (tr["episode"] == 0)]
    frames = {
        "closed_loop_episodes": ep,
        "closed_loop_trajectories": tr,
        "closed_loop_fig1": go.assign(episode=-1, origin="start rule", highlight=10),
    }
    closed_loop.section(Report(tmp_path), frames)
    for name in ("fig1_go_trajectories", "closed_loop_trajectories"):
        assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 10_000
    text = (tmp_path / "closed_loop.md").read_text()
    assert "robot is drawn at step 10" in text and "first 2 episodes" in text
