"""Benchmark of the PyBullet arena (docs/speed.md, "The arena").

Prints, from one run:

1. demonstration generation speed (control steps per second, one process, the full
   ``record_demonstrations`` path: teacher policies, vision frames, recording, assembly);
2. bare PyBullet calls with the same substeps per control step, in the same arena:
   (a) a replay of exactly the physics of the recorded table (same resets, the same two motor
   commands and 8 ``stepSimulation`` calls per step, nothing else), (a0) the same replay with
   the arena's fixed bodies woken and kept awake (the world before they were put to sleep:
   the same physics, bit for bit, at the cost of the earlier code) and (b) ``stepSimulation``
   alone with the robot turning on the spot; and the overhead of (1) over (a) and (b);
   (c) splits one long demonstration run into the time spent in the bare PyBullet calls
   (measured inside ``Arena.apply`` with ``PhysicsTimer``) and the rest, in the same run,
   which is immune to background load changing between measurements;
3. the speed-up of ``record_demonstrations`` from 1 to 2 worker processes (wall clock,
   including the start of the spawned worker processes).

Measurements of (1) and (2) are interleaved over several rounds, so background load affects
both alike; the medians and the best rounds are reported, each in wall-clock and in the
process's CPU time (the fairer figure on a loaded machine). The load average is printed too.

``--candidates`` measures instead, for each physics setting of :data:`CANDIDATES` (none is
applied: each changes what the physics gives), the demonstration speed, the calibration of a
step and the share of docked picks, with the default settings as the same-run reference.

Usage::

    python benchmarks/bench_arena.py [--steps 10000] [--rounds 7] [--parallel-steps 60000]
    python benchmarks/bench_arena.py --candidates [--steps 5000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
import pandas as pd
import pybullet

from sim_bullet import Arena, ArenaConfig, State, record_demonstrations
from sim_bullet.arena import PhysicsTimer
from sim_bullet.calibration import measure

#: ``changeDynamics`` activation state that wakes a body and keeps it awake.
AWAKE = pybullet.ACTIVATION_STATE_WAKE_UP | pybullet.ACTIVATION_STATE_DISABLE_SLEEPING


def time_demonstrations(
    n: int, seed: int, workers: int = 1, arena_config: ArenaConfig | None = None
) -> tuple[float, float]:
    """(wall, CPU) seconds to record ``n`` steps (no table cache; docking learner cached)."""
    w0, c0 = time.perf_counter(), time.process_time()
    df = record_demonstrations(
        n,
        seed=seed,
        mode="jump",
        workers=workers,
        cache=False,
        progress=False,
        arena_config=arena_config,
    )
    w, c = time.perf_counter() - w0, time.process_time() - c0
    assert len(df) == n
    return w, c


def time_bare(n: int, cfg: ArenaConfig) -> tuple[float, float]:
    """(wall, CPU) seconds of ``n * substeps`` bare stepSimulation calls, robot turning."""
    with Arena(cfg) as arena:
        arena.reset(State(33.0, 0.0, 0.0))
        vl, vr = cfg.wheel_velocities("right")
        pybullet.setJointMotorControlArray(
            arena.robot_id,
            arena.wheel_joints,
            pybullet.VELOCITY_CONTROL,
            targetVelocities=(vl, vr),
            forces=(cfg.max_wheel_force,) * 2,
            physicsClientId=arena.client_id,
        )
        step = pybullet.stepSimulation
        cid = arena.client_id
        total = n * cfg.substeps
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(total):
            step(physicsClientId=cid)
        return time.perf_counter() - w0, time.process_time() - c0


def record_table(n: int, seed: int) -> pd.DataFrame:
    """A jump-mode table of ``n`` steps (no table cache), for :func:`time_replay`."""
    return record_demonstrations(n, seed=seed, mode="jump", cache=False, progress=False)


def time_replay(df: pd.DataFrame, cfg: ArenaConfig, *, awake: bool = False) -> tuple[float, float]:
    """(wall, CPU) seconds to replay the physics of a recorded table with bare PyBullet calls.

    The same resets (at every episode start, jump mode) and, per control step, the same two
    motor commands and ``substeps`` stepSimulation calls as ``Arena.apply`` -- the identical
    physical workload with none of the teacher, vision or recording code. With ``awake`` the
    arena's fixed bodies are woken and kept awake first: the world before they slept
    (``Arena.static_ids``).
    """
    n = len(df)
    starts = np.r_[True, np.diff(df["episode"].to_numpy()) != 0].tolist()
    xs, ys, ps = (df[c].tolist() for c in ("x", "y", "phi"))
    vel = [cfg.wheel_velocities(a) for a in df["action"]]
    drive, rest = cfg.drive_substeps, cfg.substeps - cfg.drive_substeps
    forces = (cfg.max_wheel_force,) * 2
    with Arena(cfg) as arena:
        cid, rid, joints = arena.client_id, arena.robot_id, arena.wheel_joints
        if awake:
            for body in arena.static_ids:
                arena.client.changeDynamics(body, -1, activationState=AWAKE)
        motors, step = pybullet.setJointMotorControlArray, pybullet.stepSimulation
        ctrl = pybullet.VELOCITY_CONTROL
        w0, c0 = time.perf_counter(), time.process_time()
        for i in range(n):
            if starts[i]:
                arena.reset(State(xs[i], ys[i], ps[i]))
            motors(rid, joints, ctrl, targetVelocities=vel[i], forces=forces, physicsClientId=cid)
            for _ in range(drive):
                step(physicsClientId=cid)
            motors(
                rid, joints, ctrl, targetVelocities=(0.0, 0.0), forces=forces, physicsClientId=cid
            )
            for _ in range(rest):
                step(physicsClientId=cid)
        return time.perf_counter() - w0, time.process_time() - c0


#: Physics settings that make a control step cheaper (``--candidates``); none is applied.
CANDIDATES: dict[str, ArenaConfig] = {
    "default (8 x 0.02 s, 5 driving, 20 iterations)": ArenaConfig(),
    "solver_iterations=15": ArenaConfig(solver_iterations=15),
    "solver_iterations=10": ArenaConfig(solver_iterations=10),
    "solver_iterations=5": ArenaConfig(solver_iterations=5),
    "5 x 0.032 s, 3 driving": ArenaConfig(time_step=0.032, substeps=5, drive_substeps=3),
    "4 x 0.04 s, 2 driving": ArenaConfig(time_step=0.04, substeps=4, drive_substeps=2),
    "4 x 0.04 s, 3 driving": ArenaConfig(time_step=0.04, substeps=4, drive_substeps=3),
    "4 x 0.04 s, 3 driving, 10 iterations": ArenaConfig(
        time_step=0.04, substeps=4, drive_substeps=3, solver_iterations=10
    ),
}


def picks_docked(df: pd.DataFrame) -> tuple[float, int]:
    """Share of the table's complete 'pick' episodes that docked (a 'lift' follows), and
    their number."""
    first = df.groupby("episode")["behaviour"].first()
    after = first.shift(-1)[first == "pick"].iloc[:-1]
    return float((after == "lift").mean()), len(after)


def physics_candidates(steps: int, rounds: int) -> None:
    """Print, per :data:`CANDIDATES` entry: demonstration speed (CPU, median of ``rounds``
    interleaved rounds of ``steps``), the calibration (``sim_bullet.calibration.measure``,
    4000 steps, seed 0) and the share of docked picks in a 20,000-step recording (seed 3)."""
    cpu: dict[str, list[float]] = {name: [] for name in CANDIDATES}
    for r in range(rounds):
        for name, cand in CANDIDATES.items():
            cpu[name].append(time_demonstrations(steps, seed=r, arena_config=cand)[1])
    print(f"(candidates: medians of {rounds} interleaved rounds of {steps} steps, CPU time)")
    print(
        "| physics | steps/s | forward (units) | right turn (rad) | left turn (rad) "
        "| forward range | turn range | picks docked |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, cand in CANDIDATES.items():
        m = measure(4000, 0, cand)
        fwd, turns = m[m.action == "forward"], m[m.action.isin(["right", "left"])]
        right, left = m[m.action == "right"].turn, m[m.action == "left"].turn
        share, n_picks = picks_docked(
            record_demonstrations(20_000, seed=3, cache=False, progress=False, arena_config=cand)
        )
        print(
            f"| {name} | {steps / statistics.median(cpu[name]):.0f} "
            f"| {fwd.along.mean():.4f} ± {fwd.along.std():.4f} "
            f"| {right.mean():+.4f} ± {right.std():.4f} | {left.mean():+.4f} ± {left.std():.4f} "
            f"| {fwd.along.min():.3f} to {fwd.along.max():.3f} "
            f"| {turns.turn.abs().min():.3f} to {turns.turn.abs().max():.3f} "
            f"| {100 * share:.1f} % of {n_picks} |"
        )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the results."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=int, default=10_000, help="control steps per round")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--parallel-steps", type=int, default=60_000)
    ap.add_argument(
        "--candidates",
        action="store_true",
        help="only measure the faster physics settings of CANDIDATES (speed, calibration, picks)",
    )
    args = ap.parse_args(argv)
    cfg = ArenaConfig()
    print(
        f"# bench_arena: Python {platform.python_version()}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.2f}; control step = {cfg.substeps} substeps "
        f"x {cfg.time_step} s"
    )
    time_demonstrations(500, seed=99)  # warm-up: docking learner loaded / trained and cached
    if args.candidates:
        physics_candidates(args.steps, args.rounds)
        print(f"# load average at the end: {os.getloadavg()[0]:.2f}")
        return 0
    PhysicsTimer.reset(enabled=True)
    w, _ = time_demonstrations(args.steps * args.rounds, seed=1234)
    phys = PhysicsTimer.seconds
    PhysicsTimer.reset(enabled=False)
    print(
        f"(c) same run, {args.steps * args.rounds} steps: demonstrations {w:.2f} s "
        f"({args.steps * args.rounds / w:.0f} steps/s), of which bare PyBullet calls "
        f"(motor commands + stepSimulation) {phys:.2f} s; overhead over them "
        f"{100 * (w / phys - 1):.1f} %"
    )
    demo, replay, awake, bare = [], [], [], []
    for r in range(args.rounds):
        demo.append(time_demonstrations(args.steps, seed=r))
        table = record_table(args.steps, seed=r)
        replay.append(time_replay(table, cfg))
        awake.append(time_replay(table, cfg, awake=True))
        bare.append(time_bare(args.steps, cfg))
    n = args.steps
    print(f"({args.rounds} interleaved rounds of {n} control steps each)")
    print("                                       wall clock      CPU time of the process")
    for label, pick in (("median", statistics.median), ("best-of", min)):
        dw, dc = (pick(t[i] for t in demo) for i in (0, 1))
        rw, rc = (pick(t[i] for t in replay) for i in (0, 1))
        aw, ac = (pick(t[i] for t in awake) for i in (0, 1))
        bw, bc = (pick(t[i] for t in bare) for i in (0, 1))
        print(f"[{label}]")
        print(
            f"demonstrations, 1 process            : {n / dw:6.0f} steps/s   {n / dc:6.0f} steps/s"
        )
        print(
            f"bare replay of the same physics (a)  : {n / rw:6.0f} steps/s   {n / rc:6.0f} steps/s"
        )
        print(
            f"same, fixed bodies awake (a0)        : {n / aw:6.0f} steps/s   {n / ac:6.0f} steps/s"
        )
        print(
            f"bare stepSimulation, robot turning (b): {n / bw:5.0f} steps/s   {n / bc:6.0f} steps/s"
        )
        oa, oac = 100 * (dw / rw - 1), 100 * (dc / rc - 1)
        ob, obc = 100 * (dw / bw - 1), 100 * (dc / bc - 1)
        print(f"overhead over (a): {oa:5.1f} % wall, {oac:5.1f} % CPU;", end="")
        print(f" over (b): {ob:5.1f} % wall, {obc:5.1f} % CPU")
    m = args.parallel_steps
    t1, _ = time_demonstrations(m, seed=7, workers=1)
    t2, _ = time_demonstrations(m, seed=7, workers=2)
    print(
        f"{m} steps (wall clock): 1 worker {t1:.2f} s ({m / t1:.0f}/s), "
        f"2 workers {t2:.2f} s ({m / t2:.0f}/s), speed-up x{t1 / t2:.2f}"
    )
    print(f"# load average at the end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
