"""A Gymnasium environment over the PyBullet arena (imports gymnasium; optional extra 'gym').

Observation: the raw state (x, y, phi) in paper units, a ``Box``; actions: ``Discrete(4)``
indexing :data:`~sim_bullet.ACTIONS`. The behaviour is chosen at construction; ``reset``
places the robot at a random start state of that behaviour (drawn from the environment's
``np_random``, so ``reset(seed=...)`` is reproducible). Reward: +1 on the step at which the
behaviour's end condition is met successfully (go: end condition met; pick: docked; lift: the
fixed length reached), -0.3 when 'pick' is abandoned (target lost from view), 0 otherwise.
``terminated`` is True when the end condition is met (success or abandonment); ``truncated``
when ``max_episode_steps`` is reached. ``info`` carries the vision frame and the teacher's
action in the current state.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .arena import Arena, ArenaConfig
from .geometry import vision_frame
from .teacher import Teacher, TeacherConfig
from .vocabulary import ACTIONS, State, check_behaviour


class ArenaEnv(gym.Env):
    """Gymnasium env: one behaviour of the teacher's repertoire in the PyBullet arena.

    Parameters
    ----------
    behaviour : str
        'go', 'pick' or 'lift'.
    max_episode_steps : int
        Truncation limit.
    teacher_config, arena_config : optional
        Teacher and physics configuration.
    render_mode : {None, 'rgb_array'}
        'rgb_array' returns the top-down TinyRenderer image.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 6}

    def __init__(
        self,
        behaviour: str = "pick",
        max_episode_steps: int = 200,
        teacher_config: TeacherConfig | None = None,
        arena_config: ArenaConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.behaviour = check_behaviour(behaviour)
        if not (isinstance(max_episode_steps, int) and max_episode_steps >= 1):
            raise ValueError(f"max_episode_steps={max_episode_steps!r}; expected an int >= 1")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}; expected None or 'rgb_array'")
        self.render_mode = render_mode
        self.max_episode_steps = max_episode_steps
        self.arena = Arena(arena_config)
        g = self.arena.geometry
        self.teacher = Teacher(teacher_config, g)
        self.observation_space = spaces.Box(
            low=np.array([0.0, -g.half_width, -np.pi], dtype=np.float64),
            high=np.array([g.depth, g.half_width, np.pi], dtype=np.float64),
            dtype=np.float64,
        )
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._steps = 0

    def _obs(self, s: State) -> np.ndarray:
        lo, hi = self.observation_space.low, self.observation_space.high
        return np.clip(np.array([s.x, s.y, s.phi], dtype=np.float64), lo, hi)

    def _info(self, s: State) -> dict[str, Any]:
        return {
            "vision": vision_frame(s, self.behaviour, self.arena.geometry),
            "teacher_action": self.teacher.action(s, self.behaviour),
            "steps": self._steps,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode at a random start state (or ``options['state']``)."""
        super().reset(seed=seed)
        if options and "state" in options:
            start = options["state"]
        else:
            start = self.teacher.sample_start_state(self.behaviour, self.np_random)
        s = self.arena.reset(start)
        self.teacher.reset_episode(self.behaviour)  # a new episode: no turn carried over
        self._steps = 0
        return self._obs(s), self._info(s)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` (an index into ACTIONS)."""
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r}; expected an integer in [0, {len(ACTIONS)})")
        s = self.arena.apply(ACTIONS[int(action)])
        self._steps += 1
        status = self.teacher.end_status(self.behaviour, s, self._steps)
        reward = 0.0
        if status == "done":
            reward = 1.0
        elif status == "abandoned":
            reward = -0.3
        terminated = status in ("done", "abandoned")
        truncated = not terminated and self._steps >= self.max_episode_steps
        return self._obs(s), reward, terminated, truncated, self._info(s)

    def render(self) -> np.ndarray | None:
        """Top-down RGB image when ``render_mode='rgb_array'``."""
        if self.render_mode == "rgb_array":
            return self.arena.top_down_image(160)
        return None

    def close(self) -> None:
        """Close the physics client."""
        self.arena.close()
