"""Performance in closed loop: the student acts in the arena from the instruction alone.

From random start states of each behaviour, the teacher and the student each run the
behaviour in the PyBullet arena from the same start until the teacher's end condition holds
or its timeout passes. The student sees only its own vision frame and the word. Success:
'go' reaches its end condition, 'pick' docks, 'lift' backs off the table (x >= the
teacher's ``lift_back_x``) within the episode.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from mirror_analysis.model.encoding import WORDS
from mirror_analysis.stats.claims import format_estimate

from .entries import cached_frame, cached_frames
from .entry import entry_points
from .report import Report
from .subjects import Subject
from .table1 import summarise_over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("reproduction", 50)
#: Where this experiment's headline stands in "What this run found".
HEADLINE_RANK = 3

NAME = "closed_loop"
TITLE = "Performance in closed loop"


def max_steps(teacher, behaviour: str) -> int:
    cfg = teacher.config
    dc = cfg.docking
    return {"go": cfg.go_timeout, "pick": dc.timeout + dc.turn_steps, "lift": cfg.lift_steps}[
        behaviour
    ]


def rollout(embodiment, teacher, behaviour: str, start, policy) -> tuple[list, str]:
    """Run ``policy(embodiment) -> action`` from ``start`` until the behaviour ends.

    Each rollout is a fresh episode: a teacher with episode state ('go''s turning direction)
    is reset first, so the teacher's policy starts afresh; end rules without such state
    (e.g. ``probe_switch.EitherEnd``) are used as they are.
    """
    reset_episode = getattr(teacher, "reset_episode", None)
    if reset_episode is not None:
        reset_episode(behaviour)
    state = embodiment.reset(start)
    path = [(0, state.x, state.y, state.phi, None)]
    status = None
    limit = max_steps(teacher, behaviour)
    for step in range(1, limit + 1):
        action = policy(embodiment)
        state = embodiment.apply(action)
        path.append((step, state.x, state.y, state.phi, action))
        status = teacher.end_status(behaviour, state, step)
        if status is not None:
            break
    return path, status or "timeout"


def success(teacher, behaviour: str, status: str, final) -> bool:
    if behaviour == "lift":
        return bool(final[1] >= teacher.config.lift_back_x)
    return status == "done"


def run_episodes(subject: Subject) -> tuple[pd.DataFrame, pd.DataFrame]:
    from sim_bullet import BulletEmbodiment

    teacher = subject.teacher
    net = subject.network
    rng = subject.rng("closed-loop")
    episodes, paths = [], []
    with BulletEmbodiment() as body:
        for behaviour in WORDS:
            body.set_behaviour(behaviour)
            for episode in range(subject.config.closed_loop_episodes):
                start = teacher.sample_start_state(behaviour, rng)
                agents = {
                    "teacher": lambda b, beh=behaviour: teacher.action(b.state, beh),
                    "student": lambda b, beh=behaviour: net.act(*b.vision_frame(), beh),
                }
                for agent, policy in agents.items():
                    path, status = rollout(body, teacher, behaviour, start, policy)
                    episodes.append(
                        (
                            subject.seed,
                            behaviour,
                            episode,
                            agent,
                            status,
                            success(teacher, behaviour, status, path[-1]),
                            len(path) - 1,
                        )
                    )
                    paths.extend((subject.seed, behaviour, episode, agent, *p) for p in path)
    ep = pd.DataFrame(
        episodes, columns=["seed", "behaviour", "episode", "agent", "status", "success", "steps"]
    )
    tr = pd.DataFrame(
        paths, columns=["seed", "behaviour", "episode", "agent", "step", "x", "y", "phi", "action"]
    )
    return ep, tr


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    def compute() -> dict[str, pd.DataFrame]:
        return dict(zip(("episodes", "trajectories"), run_episodes(subject), strict=True))

    paths = {w: subject.result_entry(f"{NAME}-{w}") for w in ("episodes", "trajectories")}
    frames = {f"{NAME}_{w}": frame for w, frame in cached_frames(paths, compute).items()}
    entry = subject.result_entry(f"{NAME}-fig1", settings=FIG1_SETTINGS)
    frames[f"{NAME}_fig1"] = cached_frame(
        entry, lambda: fig1_paths(subject, frames[f"{NAME}_trajectories"])
    )
    return frames


# -- Fig. 1: ten steps of 'go', turning away from the wall -----------------------------------
#: Fig. 1's robot "has performed ten movement steps and currently turns away from the wall".
FIG1_STEPS = 10
#: Fig. 1's start: |y| and |phi| (phi = 0 faces the front wall) are drawn up to these.
FIG1_MAX_Y = 14.0
FIG1_MAX_PHI = math.pi / 6
#: Length of one forward step (units; the arena's calibrated step, docs/arena.md section 4).
STEP_UNITS = 0.9
#: A student's turn counts as turning away from a wall if it is closer than the wall margin
#: plus this (units) before the turn.
TURN_SLACK = STEP_UNITS
FIG1_SETTINGS = {
    "fig1": {
        "steps": FIG1_STEPS,
        "max_y": FIG1_MAX_Y,
        "max_phi": FIG1_MAX_PHI,
        "step_units": STEP_UNITS,
        "turn_slack": TURN_SLACK,
    }
}


def fig1_start(teacher, rng: np.random.Generator, *, steps: int = FIG1_STEPS, max_draws=10_000):
    """Fig. 1's start: facing the front wall, ``steps - 1`` forward steps from the wall margin.

    Draws ``y ~ U[-14, 14]`` and ``phi ~ U[-pi/6, pi/6]`` from ``rng`` (the subject's
    ``'fig1'`` stream, so the start is fixed by the seed) and places the robot at
    ``x = wall_margin + (steps - 1.5) * 0.9 * cos(phi)``: the paper's 5 + 9 x 0.9 units from
    the front wall, less half a step, so that after ``steps - 1`` forward steps of 0.9 units it
    is half a step inside the margin, its ``steps``-th step is the first turn away from the
    wall, and ``steps`` forward steps reach the margin. A draw is kept if it is a valid 'go'
    start (the footprint free, not in the pick zone, and in the front wall's region when 'go'
    ends on leaving it) and the teacher, moved by the authors' kinematics (no physics), goes
    forward ``steps - 1`` times and then turns, without its episode ending; else it is drawn
    again.

    Raises
    ------
    RuntimeError
        No draw of ``max_draws`` is kept (a teacher configuration without such a start).
    """
    from sim_bullet.geometry import is_free, step_kinematics
    from sim_bullet.vocabulary import State

    cfg = teacher.config
    for _ in range(max_draws):
        y = float(rng.uniform(-FIG1_MAX_Y, FIG1_MAX_Y))
        phi = float(rng.uniform(-FIG1_MAX_PHI, FIG1_MAX_PHI))
        start = State(cfg.wall_margin + (steps - 1.5) * STEP_UNITS * math.cos(phi), y, phi)
        if not (is_free(start.x, start.y, teacher.geometry) and _go_start(teacher, start)):
            continue
        reset_episode = getattr(teacher, "reset_episode", None)
        if reset_episode is not None:
            reset_episode("go")
        state, actions, ended = start, [], False
        for step in range(1, steps + 1):
            actions.append(teacher.action(state, "go"))
            state = step_kinematics(state, actions[-1], STEP_UNITS)
            ended = ended or teacher.end_status("go", state, step) is not None
        forward = actions[:-1] == ["forward"] * (steps - 1)
        if forward and actions[-1] in ("right", "left") and not ended:
            return start
    raise RuntimeError(f"no Fig. 1 start in {max_draws} draws for this teacher")


def _go_start(teacher, s) -> bool:
    if teacher.config.go_end == "leave_front":
        return teacher.front_nearest(s) and not teacher.in_pick_zone(s)
    return not teacher.in_pick_zone(s)


def first_wall_turn(rows: pd.DataFrame, wall_margin: float, geometry=None) -> int | None:
    """The first step of one agent's path that turns (right or left) within
    ``wall_margin + TURN_SLACK`` of a wall (measured before the turn), or None."""
    from sim_bullet.geometry import DEFAULT_GEOMETRY, wall_distances
    from sim_bullet.vocabulary import State

    g = geometry if geometry is not None else DEFAULT_GEOMETRY
    path = rows.sort_values("step")
    before = path[["x", "y", "phi"]].to_numpy(float)
    for k, (step, action) in enumerate(zip(path["step"], path["action"], strict=True)):
        if k and action in ("right", "left"):
            if min(wall_distances(State(*before[k - 1]), g)) < wall_margin + TURN_SLACK:
                return int(step)
    return None


def fig1_paths(subject: Subject, trajectories: pd.DataFrame) -> pd.DataFrame:
    """Fig. 1's 'go' episode: the teacher and the student from :func:`fig1_start`.

    Both run in the PyBullet arena through :func:`rollout`, as in :func:`run_episodes` (the
    student acts through ``net.act`` from its own vision frame and the word). If the student
    does not turn at a wall (:func:`first_wall_turn`), the first closed-loop 'go' episode of
    ``trajectories`` in which it does is used instead. Columns: those of the trajectories
    plus ``origin`` (``'start rule'`` or ``'closed-loop episode <k>'``) and ``highlight`` (the
    step at which the figure draws the robot: ``FIG1_STEPS`` for the rule's start, the
    student's first turn otherwise). The rule's episode is numbered -1.
    """
    from sim_bullet import BulletEmbodiment

    teacher, net = subject.teacher, subject.network
    margin = teacher.config.wall_margin
    start = fig1_start(teacher, subject.rng("fig1"))
    agents = {
        "teacher": lambda b: teacher.action(b.state, "go"),
        "student": lambda b: net.act(*b.vision_frame(), "go"),
    }
    rows = []
    with BulletEmbodiment("go") as body:
        for agent, policy in agents.items():
            path, _ = rollout(body, teacher, "go", start, policy)
            rows.extend((subject.seed, "go", -1, agent, *p) for p in path)
    frame = pd.DataFrame(rows, columns=list(trajectories.columns))
    if first_wall_turn(frame[frame["agent"] == "student"], margin) is not None:
        return frame.assign(origin="start rule", highlight=FIG1_STEPS)
    go = trajectories[trajectories["behaviour"] == "go"]
    for episode, ep in go.groupby("episode", sort=True):
        turn = first_wall_turn(ep[ep["agent"] == "student"], margin)
        if turn is not None:
            return ep.assign(origin=f"closed-loop episode {episode}", highlight=turn)
    return frame.assign(origin="start rule", highlight=FIG1_STEPS)


def plot_go_trajectories(fig1: pd.DataFrame, seed: int | None = None):
    """Fig. 1: the teacher's and the student's 'go' paths of :func:`fig1_paths` (first seed
    unless ``seed``), the robot drawn at the frame's ``highlight`` step."""
    from sim_bullet.episode_plots import plot_go_episode
    from sim_bullet.teacher import TeacherConfig

    rows = _one_seed(fig1, seed)
    step = int(rows["highlight"].iloc[0])
    return plot_go_episode(
        rows.drop(columns=["origin", "highlight"]),
        highlight_step=step,
        wall_margin=TeacherConfig().wall_margin,
        title=f"Fig. 1: 'go' in closed loop, the robot after {step} steps",
    )


def fig1_caption(fig1: pd.DataFrame, seed: int | None = None) -> str:
    """What Fig. 1 shows, with the start and the steps at which each agent turned."""
    from sim_bullet.teacher import TeacherConfig

    rows = _one_seed(fig1, seed)
    margin = TeacherConfig().wall_margin
    step, origin = int(rows["highlight"].iloc[0]), str(rows["origin"].iloc[0])
    s0 = rows.sort_values("step").iloc[0]
    turns = {a: first_wall_turn(rows[rows["agent"] == a], margin) for a in ("teacher", "student")}
    said = "; ".join(
        f"the {a} first turns at a wall at step {t}"
        if t is not None
        else f"the {a} does not turn at a wall"
        for a, t in turns.items()
    )
    where = (
        f"a start chosen by rule from the seed (facing the front wall, "
        f"{FIG1_STEPS - 1.5:g} steps of {STEP_UNITS:g} units outside its {margin:g}-unit margin)"
        if origin == "start rule"
        else f"the first closed-loop 'go' start at which the student turned at a wall ({origin})"
    )
    return (
        f"Fig. 1: 'go' in closed loop in the PyBullet arena, seed {int(s0['seed'])}, from "
        f"{where}: x = {s0['x']:.1f}, y = {s0['y']:.1f} units, phi = "
        f"{math.degrees(s0['phi']):.0f} deg. The teacher (orange, dashed) and the trained "
        "student (blue, solid: the network acting from its own vision frame and the word "
        f"'go') start together. The robot is drawn at step {step} (footprint and heading; "
        f"the student's solid, the teacher's dashed): {said}. "
        f"(a) The whole arena to scale (1 unit = 3 cm; table and target at the middle of the "
        f"front wall; dotted: the {margin:g}-unit wall margin within which 'go' turns). "
        f"(b) Zoom on steps 0-{step + 4} with a marker at every step and step numbers."
    )


def plot_closed_loop_trajectories(
    trajectories: pd.DataFrame,
    episodes: pd.DataFrame | None = None,
    seed: int | None = None,
    n_episodes: int = 4,
):
    """Each behaviour's teacher and student paths from the first ``n_episodes`` starts of
    one seed (the first unless ``seed``); the student's success in the legend."""
    from sim_bullet.episode_plots import plot_behaviour_trajectories

    rows = _one_seed(trajectories, seed)
    outcomes = None if episodes is None else episodes[episodes["seed"] == rows["seed"].iloc[0]]
    return plot_behaviour_trajectories(rows, episodes=n_episodes, outcomes=outcomes)


def trajectories_caption(seed: int, n_shown: int) -> str:
    """What the closed-loop trajectories figure shows, with the outcomes its legends name."""
    from sim_bullet.teacher import TeacherConfig

    cfg = TeacherConfig()
    return (
        f"Closed loop, seed {seed}: the teacher's (dashed, wide, pale) and the student's "
        f"(solid) paths of the first {n_shown} episodes of each behaviour, each start in its "
        "own colour (circle: start; squares: ends, the teacher's open). 'go' in the whole "
        "arena; 'pick' and 'lift' in the front part of it, with the table and target; the "
        "hatched region is where 'pick' counts as docked (x < 3 and |y| < 4, or x < 1). The "
        "legends give the student's outcome: 'succeeded' ('go' reaches its end condition, "
        f"'pick' docks, 'lift' has backed off to x >= {cfg.lift_back_x:g} when its "
        f"{cfg.lift_steps} steps end); 'failed (timeout)': 'go''s {cfg.go_timeout}-step limit "
        "passed before its end condition; 'failed (abandoned)': 'pick' ended undocked because "
        "the target left the robot's field of view or its "
        f"{cfg.docking.timeout + cfg.docking.turn_steps}-step limit passed (the teacher turns "
        f"left after {cfg.docking.timeout} steps); 'failed' ('lift'): not backed off when its "
        "steps end. Units: 1 unit = 3 cm."
    )


def _one_seed(frame: pd.DataFrame, seed: int | None) -> pd.DataFrame:
    if frame.empty:
        raise ValueError("no closed-loop trajectories to plot")
    seed = int(frame["seed"].min()) if seed is None else int(seed)
    rows = frame[frame["seed"] == seed]
    if rows.empty:
        raise ValueError(f"no trajectories of seed {seed}; the frame has {sorted(set(frame.seed))}")
    return rows


#: What success is in each behaviour's episodes, in words.
SUCCESS = {
    "go": "reaches 'go''s end condition",
    "pick": "docks",
    "lift": "backs off the table",
}


def headline(results: dict[str, object], seeds: int) -> list[str]:
    """The report's opening sentence on the closed loop."""
    rows = {(r["behaviour"], r["agent"]): r for r in results["closed_loop"]}

    def rate(behaviour: str, agent: str) -> str:
        r = rows[(behaviour, agent)]
        low, high = r["ci_low_success"], r["ci_high_success"]
        return format_estimate(100 * r["mean_success"], 100 * low, 100 * high, ".0f") + " %"

    student = ", ".join(f"{SUCCESS[b]} in {rate(b, 'student')}" for b in WORDS)
    teacher = ", ".join(rate(b, "teacher") for b in WORDS)
    return [
        f"Acting in the arena from the instruction alone (closed loop, no figure in the "
        f"paper), the student {student} of its episodes (the teacher from the same starts: "
        f"{teacher})."
    ]


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    ep, tr = frames[f"{NAME}_episodes"], frames[f"{NAME}_trajectories"]
    fig1 = frames[f"{NAME}_fig1"]
    per_seed_rate = (
        ep.groupby(["seed", "behaviour", "agent"], sort=False)
        .agg(success_rate=("success", "mean"), mean_steps=("steps", "mean"))
        .reset_index()
    )
    rate = summarise_over_seeds(per_seed_rate, "success_rate", ["behaviour", "agent"], (0.0, 1.0))
    steps = summarise_over_seeds(per_seed_rate, "mean_steps", ["behaviour", "agent"])
    table = rate.merge(steps, on=["behaviour", "agent"], suffixes=("_success", "_steps"))
    wide = rate.pivot(index="behaviour", columns="agent", values="mean").reindex(list(WORDS))
    lines = [
        f"{b!r}: student {wide.loc[b, 'student']:.0%} vs teacher {wide.loc[b, 'teacher']:.0%}"
        for b in wide.index
    ]
    seed = int(tr["seed"].min())
    n_shown = min(4, int(ep["episode"].max()) + 1)
    body = "\n\n".join(
        [
            __doc__.split("\n\n", 1)[1].strip(),
            report.table("closed_loop_success", table),
            report.figure("fig1_go_trajectories", plot_go_trajectories(fig1), fig1_caption(fig1)),
            report.figure(
                "closed_loop_trajectories",
                plot_closed_loop_trajectories(tr, ep, seed, n_episodes=n_shown),
                trajectories_caption(seed, n_shown),
            ),
            "Success rates (mean over seeds): " + "; ".join(lines) + ".",
        ]
    )
    report.section(NAME, TITLE, body)
    return {"closed_loop": table.to_dict(orient="records")}


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
