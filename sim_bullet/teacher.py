"""The teacher's behaviours 'go', 'pick' and 'lift': policies, end conditions and the loop.

Each behaviour is a policy from state to action plus an end condition checked after every step
(so every episode lasts at least one step). The loop is

    go --(end condition, see TeacherConfig.go_end)--> pick --(docked)--> lift --(its length)--> go
    pick --(target lost from view, or the end of its timeout's turn)--> go
    go --(timeout, a safeguard)--> go

No behaviour is a function of the state alone. 'go': as in the authors' simulator, once it
starts turning away from a wall it keeps turning the same way until the away heading is
reached, so its action depends on the state *and* on the turning state of the current episode.
'pick' is the docking learner's action until its timeout (``DockingConfig.timeout``, 50 steps:
the authors' 200 calls of their behaviour routine, read at 4 calls per step), then a left turn
until the target leaves the view, for at most ``DockingConfig.turn_steps`` (5) steps: it
counts its episode's steps.
'lift' backs off, then turns until the episode ends: once its turning phase has begun it does
not back again (in the authors' simulator a turn leaves x unchanged; in PyBullet it may move x a
few thousandths below 14, which must not send the turned robot backward into the table).
:meth:`Teacher.reset_episode` starts an episode (clears its states, sets the length of 'lift');
:meth:`Teacher.action` advances it; :meth:`Teacher.fresh_action` and the module-level
:func:`teacher_action` give a fresh episode's action without touching any state.

See docs/arena.md for how each choice reads the authors' rules (docs/authors_simulator.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from typing import Any, Literal

import numpy as np

from .docking import DockingPolicy, ScriptedDocking, load_or_train_docking
from .docking_task import DOCKING_START_BOX, DockingConfig, sample_docking_starts
from .geometry import (
    DEFAULT_GEOMETRY,
    ArenaGeometry,
    check_in_arena,
    is_free,
    target_in_view,
    wall_distances,
    wall_frame,
)
from .vocabulary import BEHAVIOURS, State, check_behaviour, wrap_angle

#: Bumped whenever a behaviour's rules change (the demonstrations are recorded again).
TEACHER_SCHEMA = 3
#: Outward normals (in x, y) of the front, back, right and left walls.
_AWAY = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))

EndStatus = Literal["done", "abandoned", "timeout"]
GO_ENDS: tuple[str, ...] = ("auto", "pick_zone", "leave_front")
PICK_CONTROLLERS: tuple[str, ...] = ("auto", "actor_critic", "scripted")


@dataclass(frozen=True)
class TeacherConfig:
    """Parameters of the teacher's behaviours (defaults: docs/authors_simulator.md).

    Parameters
    ----------
    wall_margin : float
        'go' turns away from a wall closer than this (units).
    away_angle : float
        'go' turns until its heading is at least this far (rad) from facing a near wall
        (120 deg: +-120 deg at the front wall, +-60 deg at the far wall).
    turn_tolerance : float
        Angular tolerance (rad) of 'go''s "turn until" rule.
    go_timeout : int
        Safeguard: a 'go' episode longer than this ends and a new 'go' starts.
    pick_controller : {'auto', 'actor_critic', 'scripted'}
        Which docking controller produces 'pick': the reinforcement learner configured by
        ``docking``, or :class:`~sim_bullet.docking.ScriptedDocking`. 'auto' (default): the
        learner, trained from the starts 'pick' meets in the recording's mode. A recording
        resolves it (:meth:`for_mode`) to 'actor_critic' with ``docking`` as given in jump
        mode (the authors' phi = 0 placements) and with ``docking.start_heading='uniform'``
        in continue mode, where 'pick' starts at the heading 'go' enters the pick zone with
        and the phi = 0 learner docks in fewer of the picks (34 % against 42 % in 20,000
        continue-mode steps; docs/arena.md, section 7).
        A stand-alone :class:`Teacher` treats it as 'actor_critic'.
    docking : DockingConfig
        The learner's configuration.
    lift_back_x : float
        'lift' moves backward while x < lift_back_x.
    lift_steps : int
        Length of a 'lift' episode (the authors' "afterwards" length, 40).
    lift_first_min, lift_first_max : int
        The first 'lift' of a recording lasts ``U{lift_first_min..lift_first_max}`` steps
        (the authors' 20 + U{0..9}); see :meth:`Teacher.first_lift_steps`.
    pick_zone_x, pick_zone_half_y : float
        The box x < pick_zone_x, |y| < pick_zone_half_y from which the docking starts are
        drawn (:func:`~sim_bullet.docking_task.sample_docking_starts`: x ~ U[0, 16),
        y ~ U[-12, 12)); part of the pick zone (:meth:`Teacher.in_pick_zone`).
    go_end : {'auto', 'pick_zone', 'leave_front'}
        End condition of 'go'. 'pick_zone' (works in both continuity modes): 'go' ends when
        the robot is in the pick zone (:meth:`Teacher.in_pick_zone`: front wall nearest,
        robot in the docking starts' box, target in view) once the episode has come within
        ``wall_margin`` of a wall, where 'go' turns (:attr:`Teacher.go_reached_wall`).
        'leave_front' (the authors' rule read literally, jump mode only): 'go' starts in the front
        wall's region and ends when the front wall is no longer nearest. 'auto' (default): a
        recording resolves it to 'leave_front' in jump mode and 'pick_zone' in continue mode;
        a stand-alone :class:`Teacher` treats it as 'pick_zone'.
    """

    wall_margin: float = 5.0
    away_angle: float = 2.0 * math.pi / 3.0
    turn_tolerance: float = 0.11
    go_timeout: int = 400
    pick_controller: str = "auto"
    docking: DockingConfig = field(default_factory=DockingConfig)
    lift_back_x: float = 14.0
    lift_steps: int = 40
    lift_first_min: int = 20
    lift_first_max: int = 29
    pick_zone_x: float = DOCKING_START_BOX["x"][1]
    pick_zone_half_y: float = DOCKING_START_BOX["y"][1]
    go_end: str = "auto"

    def __post_init__(self) -> None:
        if self.go_end not in GO_ENDS:
            raise ValueError(f"go_end={self.go_end!r}; expected one of {GO_ENDS}")
        if self.pick_controller not in PICK_CONTROLLERS:
            raise ValueError(
                f"pick_controller={self.pick_controller!r}; expected one of {PICK_CONTROLLERS}"
            )
        for name in (
            "wall_margin",
            "away_angle",
            "turn_tolerance",
            "lift_back_x",
            "pick_zone_x",
            "pick_zone_half_y",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"TeacherConfig.{name}={v!r}; expected a positive number")
        if not self.away_angle < math.pi:
            raise ValueError(f"away_angle={self.away_angle!r}; expected < pi")
        for name in ("go_timeout", "lift_steps", "lift_first_min", "lift_first_max"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"TeacherConfig.{name}={v!r}; expected an integer >= 1")
        if self.lift_first_max < self.lift_first_min:
            raise ValueError(
                f"lift_first_max={self.lift_first_max!r}; expected >= lift_first_min="
                f"{self.lift_first_min!r}"
            )

    @property
    def uses_learner(self) -> bool:
        """Whether 'pick' is the actor-critic learner ('auto' outside a recording: yes)."""
        return self.pick_controller != "scripted"

    def for_mode(self, mode: str) -> TeacherConfig:
        """This configuration with its 'auto' settings resolved for a recording in ``mode``:
        jump mode 'leave_front' and the learner of ``docking``; continue mode 'pick_zone'
        and that learner trained from any heading."""
        jump = mode == "jump"
        changes: dict[str, Any] = {}
        if self.go_end == "auto":
            changes["go_end"] = "leave_front" if jump else "pick_zone"
        if self.pick_controller == "auto":
            changes["pick_controller"] = "actor_critic"
            if not jump:
                changes["docking"] = replace(self.docking, start_heading="uniform")
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (enters the demonstration cache key)."""
        return asdict(self)


class Teacher:
    """The teacher robot's policies and end conditions, and the state of its current episode.

    The episode state is 'go''s turning direction (None when not turning) and whether it has
    reached a wall yet, whether 'lift' has begun turning, and the length of 'lift'.
    :meth:`reset_episode` starts an episode; :meth:`action` (and the unchecked
    :meth:`go_action` and :meth:`lift_action`) advances it, and :meth:`end_status` keeps
    whether 'go' has reached a wall.
    An :meth:`action` for another behaviour than the current episode's starts a fresh episode
    of that behaviour.

    Parameters
    ----------
    config : TeacherConfig, optional
    geometry : ArenaGeometry
    cache_dir, cache, progress
        Passed to :func:`~sim_bullet.docking.load_or_train_docking` for the docking learner.
    docking_policy : DockingPolicy, optional
        An already trained learner for ``config.docking`` (skips loading and training).
    """

    def __init__(
        self,
        config: TeacherConfig | None = None,
        geometry: ArenaGeometry = DEFAULT_GEOMETRY,
        *,
        cache_dir=None,
        cache: bool = True,
        progress: bool = False,
        docking_policy: DockingPolicy | None = None,
    ) -> None:
        self.config = config if config is not None else TeacherConfig()
        self.geometry = geometry
        cfg = self.config
        if docking_policy is not None and cfg.uses_learner:
            if docking_policy.config != cfg.docking:
                raise ValueError("docking_policy was trained with a different DockingConfig")
            self.docking = docking_policy
        elif cfg.uses_learner:
            self.docking: DockingPolicy | ScriptedDocking = load_or_train_docking(
                cfg.docking, geometry, cache_dir=cache_dir, cache=cache, progress=progress
            )
        else:
            self.docking = ScriptedDocking(geometry)
        self._policies = {"go": self.go_action, "pick": self.pick_action, "lift": self.lift_action}
        self.episode_behaviour: str | None = None
        self._turning: str | None = None
        self._go_reached_wall = False
        self._lift_turning = False
        self._lift_steps = cfg.lift_steps
        self._pick_steps = 0

    # ------------------------------------------------------------------ episodes
    def reset_episode(self, behaviour: str, *, lift_steps: int | None = None) -> None:
        """Start a fresh episode of ``behaviour``.

        Clears 'go''s turning state (and whether it has reached a wall) and 'lift''s turning
        phase, and sets the length of a 'lift' episode to ``lift_steps`` (default
        ``config.lift_steps``; a recording passes :meth:`first_lift_steps` for its first
        'lift').

        Raises
        ------
        ValueError
            Unknown behaviour, or ``lift_steps`` given for another behaviour or not >= 1.
        """
        b = check_behaviour(behaviour)
        if lift_steps is not None:
            if b != "lift":
                raise ValueError(f"lift_steps is for a 'lift' episode, not {b!r}")
            if isinstance(lift_steps, bool) or not isinstance(lift_steps, int | np.integer):
                raise ValueError(f"lift_steps={lift_steps!r}; expected an integer >= 1")
            if lift_steps < 1:
                raise ValueError(f"lift_steps={lift_steps!r}; expected an integer >= 1")
        self.episode_behaviour = b
        self._turning = None
        self._go_reached_wall = False
        self._lift_turning = False
        self._lift_steps = int(lift_steps) if lift_steps is not None else self.config.lift_steps
        self._pick_steps = 0

    def first_lift_steps(self, rng: np.random.Generator) -> int:
        """Length of a recording's first 'lift': ``U{lift_first_min..lift_first_max}``."""
        cfg = self.config
        return int(rng.integers(cfg.lift_first_min, cfg.lift_first_max + 1))

    @property
    def turning(self) -> str | None:
        """'go''s turning direction in the current episode ('right', 'left' or None)."""
        return self._turning

    @property
    def lift_turning(self) -> bool:
        """Whether the current 'lift' episode has begun its turning phase."""
        return self._lift_turning

    @property
    def lift_steps(self) -> int:
        """Length of the current episode if it is a 'lift' (else the default length)."""
        return self._lift_steps

    # ------------------------------------------------------------------ policies
    def action(self, state: object, behaviour: str) -> str:
        """The teacher's action for ``behaviour`` in ``state``, in the current episode.

        'go' and 'lift' update the episode's state. If ``behaviour`` is not the current
        episode's, a fresh episode of it starts first (:meth:`reset_episode`).

        Raises
        ------
        ValueError
            Unknown behaviour, non-finite state or a state outside the arena.
        """
        b = check_behaviour(behaviour)
        s = check_in_arena(state, self.geometry)
        if b != self.episode_behaviour:
            self.reset_episode(b)
        return self._policies[b](s)

    def fresh_action(self, state: object, behaviour: str) -> str:
        """The action of a fresh episode of ``behaviour`` in ``state`` (changes no state)."""
        b = check_behaviour(behaviour)
        s = check_in_arena(state, self.geometry)
        if b == "go":
            return self._go(s, None)[0]
        if b == "lift":
            return self._lift(s, False)[0]
        return self.docking(s)  # a fresh 'pick' is before its timeout

    def go_action(self, s: State) -> str:
        """'go' in the current episode (no validation): advances the turning state."""
        action, self._turning = self._go(s, self._turning)
        return action

    def _go(self, s: State, turning: str | None) -> tuple[str, str | None]:
        """'go' from ``s`` with turning state ``turning``: (action, new turning state).

        Forward unless a wall is closer than ``wall_margin`` and the heading does not point
        away from it yet. Away from one wall: at least ``away_angle - turn_tolerance`` from
        facing it (i.e. within the tolerance of +-120 deg, coming from the wall's side). In a
        corner (two walls near): within ``turn_tolerance`` of the diagonal pointing away from
        both (+-135 deg at the front corners, +-45 deg at the far ones). Once turning, keep
        turning the way the turn began until then; a new turn goes by the sign of the heading
        relative to the wall (facing it exactly: left, the authors' rule), in a corner the
        short way to the diagonal (facing the corner exactly: left).
        """
        cfg = self.config
        d = wall_distances(s, self.geometry)
        near = [i for i in range(4) if d[i] < cfg.wall_margin]
        if not near:
            return "forward", None
        if len(near) == 1:
            rel = wall_frame(s, near[0], self.geometry)[2]
            if abs(rel) >= cfg.away_angle - cfg.turn_tolerance:
                return "forward", None
            turn = "right" if rel > 0.0 else "left"
        else:
            ax = sum(_AWAY[w][0] for w in near)
            ay = sum(_AWAY[w][1] for w in near)
            desired = math.atan2(-ay, -ax)  # heading (-cos phi, -sin phi) along (ax, ay)
            err = wrap_angle(desired - s.phi)
            if abs(err) <= cfg.turn_tolerance:
                return "forward", None
            turn = "right" if 0.0 < err < math.pi else "left"
        if turning is not None:
            return turning, turning
        return turn, turn

    def pick_action(self, s: State) -> str:
        """'pick' in the current episode (no validation): the docking controller (the
        actor-critic's greedy policy by default) until ``DockingConfig.timeout`` steps, then
        'left' (the authors' turn after their timeout)."""
        timed_out = self._pick_steps >= self.config.docking.timeout
        self._pick_steps += 1
        return "left" if timed_out else self.docking(s)

    def lift_action(self, s: State) -> str:
        """'lift' in the current episode (no validation): advances its turning phase."""
        action, self._lift_turning = self._lift(s, self._lift_turning)
        return action

    def _lift(self, s: State, turning: bool) -> tuple[str, bool]:
        """'lift' from ``s``: (action, turning phase begun). Backward while x < lift_back_x
        (whatever the heading), then, until the episode ends, turn right if phi > 0, else
        left. It never drives forward."""
        if not turning and s.x < self.config.lift_back_x:
            return "backward", False
        return ("right" if s.phi > 0.0 else "left"), True

    # ------------------------------------------------------------------ end conditions
    def docked(self, s: State) -> bool:
        """'pick' success: x < 3 and |y| < 4, or x < 1."""
        dc = self.config.docking
        return (s.x < dc.success_x and abs(s.y) < dc.success_y) or s.x < dc.success_x_any

    def target_visible(self, s: State) -> bool:
        """Target in the robot's field of view (:func:`~sim_bullet.geometry.target_in_view`)."""
        return target_in_view(s, self.geometry)

    def in_pick_zone(self, s: State) -> bool:
        """Where 'pick' can start ('go''s 'pick_zone' end): the front wall is nearest, the
        robot is in the docking starts' box (x < pick_zone_x, |y| < pick_zone_half_y) and
        the target is in view. It differs from a docking start only by the heading."""
        cfg = self.config
        if not (s.x < cfg.pick_zone_x and abs(s.y) < cfg.pick_zone_half_y):
            return False
        return self.front_nearest(s) and target_in_view(s, self.geometry)

    def front_nearest(self, s: State) -> bool:
        """Whether the front wall is the nearest wall (ties count as front)."""
        d = wall_distances(s, self.geometry)
        return d[0] <= min(d[1], d[2], d[3])

    @property
    def go_reached_wall(self) -> bool:
        """Whether the current 'go' episode has come within ``wall_margin`` of a wall, where
        'go' turns away (as seen by :meth:`end_status`, whoever drives)."""
        return self._go_reached_wall

    def _go_done(self, s: State) -> bool:
        if self.config.go_end == "leave_front":
            return not self.front_nearest(s)
        # Only after reaching a wall: else a 'pick' abandoned at the zone's edge hands back to a
        # 'go' that drives straight back in, and the two alternate in place (docs/arena.md).
        if min(wall_distances(s, self.geometry)) < self.config.wall_margin:
            self._go_reached_wall = True
        return self._go_reached_wall and self.in_pick_zone(s)

    def end_status(self, behaviour: str, s: State, steps: int) -> EndStatus | None:
        """End condition of ``behaviour`` after ``steps`` steps in state ``s`` (None = go on).

        Call it after every step of an episode, whoever drives: a 'go' with the 'pick_zone'
        end remembers whether the episode has reached a wall (:attr:`go_reached_wall`). A
        'lift' lasts the current episode's length (:attr:`lift_steps`).
        """
        if behaviour == "go":
            if self._go_done(s):
                return "done"
            return "timeout" if steps >= self.config.go_timeout else None
        if behaviour == "pick":
            if self.docked(s):
                return "done"
            dc = self.config.docking
            if not self.target_visible(s) or steps >= dc.timeout + dc.turn_steps:
                return "abandoned"
            return None
        if behaviour == "lift":
            return "done" if steps >= self._lift_steps else None
        raise ValueError(f"unknown behaviour {behaviour!r}; expected one of {BEHAVIOURS}")

    @staticmethod
    def next_behaviour(behaviour: str, status: EndStatus) -> str:
        """The loop: go -> pick -> lift -> go; a failed pick returns to go."""
        if behaviour == "go":
            return "pick" if status == "done" else "go"
        if behaviour == "pick":
            return "lift" if status == "done" else "go"
        if behaviour == "lift":
            return "go"
        raise ValueError(f"unknown behaviour {behaviour!r}; expected one of {BEHAVIOURS}")

    # ------------------------------------------------------------------ start states
    def sample_start_state(self, behaviour: str, rng: np.random.Generator) -> State:
        """A random start state of ``behaviour`` (the distributions of docs/arena.md).

        'go': uniform over the robot's free space outside the pick zone (with
        ``go_end='leave_front'``: inside the front wall's region); 'pick': a docking start
        (:func:`~sim_bullet.docking_task.sample_docking_starts`, the authors' placement); 'lift':
        a docked pose (x in [2.5, 3), |y| < 4, |phi| < 0.5).
        """
        b = check_behaviour(behaviour)
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng={rng!r}; expected a numpy.random.Generator")
        g = self.geometry
        if b == "pick":
            x, y, p = sample_docking_starts(1, rng, g)
            return State(float(x[0]), float(y[0]), float(p[0]))
        if b == "lift":
            dc = self.config.docking
            x0 = g.table_depth + g.robot_radius
            return State(
                float(rng.uniform(x0, dc.success_x)),
                float(rng.uniform(-dc.success_y, dc.success_y)),
                float(rng.uniform(-0.5, 0.5)),
            )
        r = g.robot_radius
        while True:
            s = State(
                float(rng.uniform(r, g.depth - r)),
                float(rng.uniform(-g.half_width + r, g.half_width - r)),
                float(rng.uniform(-math.pi, math.pi)),
            )
            if is_free(s.x, s.y, g) and self._valid_go_start(s):
                return s

    def _valid_go_start(self, s: State) -> bool:
        if self.config.go_end == "leave_front":
            return self.front_nearest(s) and not self.in_pick_zone(s)
        return not self.in_pick_zone(s)


@lru_cache(maxsize=4)
def default_teacher(pick_controller: str = "actor_critic") -> Teacher:
    """Process-wide teacher with the default configuration (docking learner from the cache)."""
    return Teacher(TeacherConfig(pick_controller=pick_controller))


def teacher_action(state: object, behaviour: str) -> str:
    """What the default teacher does in ``state`` at the start of a fresh ``behaviour``
    episode (:meth:`Teacher.fresh_action`; no episode state is kept between calls)."""
    check_behaviour(behaviour)
    return default_teacher().fresh_action(state, behaviour)


def sample_start_state(behaviour: str, rng: np.random.Generator) -> State:
    """A random start state of ``behaviour`` from the default teacher."""
    check_behaviour(behaviour)
    return default_teacher().sample_start_state(behaviour, rng)
