"""Benchmark of the PyBullet arena (issue 3).

Prints, from one run:

1. demonstration generation speed (control steps per second, one process, the full
   ``record_demonstrations`` path: teacher policies, vision frames, recording, assembly);
2. bare PyBullet calls with the same substeps per control step, in the same arena:
   (a) a replay of exactly the physics of the recorded table (same resets, the same two motor
   commands and 8 ``stepSimulation`` calls per step, nothing else) and (b) ``stepSimulation``
   alone with the robot turning on the spot; and the overhead of (1) over each;
   (c) splits one long demonstration run into the time spent in the bare PyBullet calls
   (measured inside ``Arena.apply`` with ``PhysicsTimer``) and the rest, in the same run,
   which is immune to background load changing between measurements;
3. the speed-up of ``record_demonstrations`` from 1 to 2 worker processes (wall clock,
   including the start of the spawned worker processes).

Measurements of (1) and (2) are interleaved over several rounds, so background load affects
both alike; the medians and the best rounds are reported, each in wall-clock and in the
process's CPU time (the fairer figure on a loaded machine). The load average is printed too.

Usage::

    python benchmarks/bench_arena.py [--steps 10000] [--rounds 7] [--parallel-steps 60000]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
import pybullet

from sim_bullet import Arena, ArenaConfig, State, record_demonstrations
from sim_bullet.arena import PhysicsTimer


def time_demonstrations(n: int, seed: int, workers: int = 1) -> tuple[float, float]:
    """(wall, CPU) seconds to record ``n`` steps (no table cache; docking learner cached)."""
    w0, c0 = time.perf_counter(), time.process_time()
    df = record_demonstrations(
        n, seed=seed, mode="jump", workers=workers, cache=False, progress=False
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


def time_replay(n: int, seed: int, cfg: ArenaConfig) -> tuple[float, float]:
    """(wall, CPU) seconds to replay the physics of a recorded table with bare PyBullet calls.

    The same resets (at every episode start, jump mode) and, per control step, the same two
    motor commands and ``substeps`` stepSimulation calls as ``Arena.apply`` -- the identical
    physical workload with none of the teacher, vision or recording code.
    """
    df = record_demonstrations(n, seed=seed, mode="jump", cache=False, progress=False)
    starts = np.r_[True, np.diff(df["episode"].to_numpy()) != 0].tolist()
    xs, ys, ps = (df[c].tolist() for c in ("x", "y", "phi"))
    vel = [cfg.wheel_velocities(a) for a in df["action"]]
    drive, rest = cfg.drive_substeps, cfg.substeps - cfg.drive_substeps
    forces = (cfg.max_wheel_force,) * 2
    with Arena(cfg) as arena:
        cid, rid, joints = arena.client_id, arena.robot_id, arena.wheel_joints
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


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the results."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=int, default=10_000, help="control steps per round")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--parallel-steps", type=int, default=60_000)
    args = ap.parse_args(argv)
    cfg = ArenaConfig()
    print(
        f"# bench_arena: Python {platform.python_version()}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.2f}; control step = {cfg.substeps} substeps "
        f"x {cfg.time_step} s"
    )
    time_demonstrations(500, seed=99)  # warm-up: docking learner loaded / trained and cached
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
    demo, replay, bare = [], [], []
    for r in range(args.rounds):
        demo.append(time_demonstrations(args.steps, seed=r))
        replay.append(time_replay(args.steps, seed=r, cfg=cfg))
        bare.append(time_bare(args.steps, cfg))
    n = args.steps
    print(f"({args.rounds} interleaved rounds of {n} control steps each)")
    print("                                       wall clock      CPU time of the process")
    for label, pick in (("median", statistics.median), ("best-of", min)):
        dw, dc = (pick(t[i] for t in demo) for i in (0, 1))
        rw, rc = (pick(t[i] for t in replay) for i in (0, 1))
        bw, bc = (pick(t[i] for t in bare) for i in (0, 1))
        print(f"[{label}]")
        print(
            f"demonstrations, 1 process            : {n / dw:6.0f} steps/s   {n / dc:6.0f} steps/s"
        )
        print(
            f"bare replay of the same physics (a)  : {n / rw:6.0f} steps/s   {n / rc:6.0f} steps/s"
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
