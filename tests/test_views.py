"""Time-resolved views (mirror_analysis.probing.views): ground truth on hand-built recordings."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.plots import (
    plot_observation_execution,
    plot_raster,
    plot_time_courses,
    plot_trajectories,
    plot_tuning_curves,
)
from mirror_analysis.probing import views as V
from mirror_analysis.probing.probes import Recording

F0 = 1.0 / 65.0
#: (episode id, behaviour, length, step at which the teacher turns 'left' or None)
EPISODES = [
    (10, "go", 5, 2),
    (11, "go", 7, 3),
    (12, "pick", 4, None),
    (13, "pick", 6, 1),
    (14, "lift", 8, 4),
    (15, "lift", 3, 2),  # a change at the episode's last step
]
#: The action changes of EPISODES as (episode, step); ep. 10 ends 'left' and ep. 11 starts
#: 'forward', a difference across episodes that is no event.
CHANGES = [(10, 2), (11, 3), (13, 1), (14, 4), (15, 2)]
CLASSES = pd.DataFrame(
    {
        "seed": 3,
        "definition": "field",
        "unit": [0, 1, 2, 3],
        "cls": ["mirror", "unmodulated", "canonical", "visual"],
        "execution_change": [0.5, 0.0, 0.3, 0.01],
    }
)


def make_trials(episodes=EPISODES) -> pd.DataFrame:
    rows = []
    for i, (ep, behaviour, n, change) in enumerate(episodes):
        for s in range(n):
            left = change is not None and s >= change
            rows.append(
                {
                    "episode": ep,
                    "step": s,
                    "behaviour": behaviour,
                    "x": 2.0 * s + i,
                    "y": -3.0 + s,
                    "phi": 0.1 * s,
                    "vision_x": 2.0 * s + i,
                    "vision_y": -3.0 + s,
                    "vision_phi": 0.1 * s,
                    "action": "left" if left else "forward",
                }
            )
    return pd.DataFrame(rows)


def is_change(trials: pd.DataFrame) -> np.ndarray:
    pairs = set(CHANGES)
    return np.array(
        [(e, s) in pairs for e, s in zip(trials["episode"], trials["step"], strict=True)]
    )


def make_recording(trials: pd.DataFrame | None = None, seed: int = 3) -> Recording:
    """Four HM units with known activity: unit 0 rises exactly 3 steps after each onset in
    observation (2 steps in execution), unit 1 is constant, unit 2 answers the steps where
    the teacher's action changes, unit 3 follows x."""
    t = make_trials() if trials is None else trials
    n = len(t)
    step, x = t["step"].to_numpy(), t["x"].to_numpy(float)
    obs = np.stack(
        [
            np.where(step == 3, 0.9, 0.1),
            np.full(n, 0.5),
            np.where(is_change(t), 0.8, 0.2),
            0.05 * x,
        ],
        axis=1,
    )
    exe = obs.copy()
    exe[:, 0] = np.where(step == 2, 0.7, 0.1)
    motor = np.zeros((n, 4))
    motor[np.arange(n), [ACTIONS.index(a) for a in t["action"]]] = 1.0
    som = np.stack([step * 1.0, x, np.ones(n)], axis=1)
    arrays = {
        ("observation", "HM.r"): obs,
        ("execution", "HM.r2"): exe,
        ("vision_only", "HM.r"): np.full((n, 4), 0.1),
        ("null", "HM.r1"): np.full((n, 4), F0),
        ("execution", "motor.output"): motor,
        ("observation", "SOM.distance"): som,
        ("execution", "SOM.distance"): som + 1.0,
    }
    arrays = {k: np.asarray(v, dtype=np.float32) for k, v in arrays.items()}
    return Recording(seed=seed, trials=t, arrays=arrays, shapes={"HM.r": (2, 2)})


def lag_truth(rec: Recording, events: list[tuple[int, int]], lag: int, unit: int):
    """Mean of one unit ``lag`` steps after each event, by a plain loop over events."""
    t = rec.trials
    X = rec.arrays[("observation", "HM.r")]
    where = {(e, s): i for i, (e, s) in enumerate(zip(t["episode"], t["step"], strict=True))}
    values = [X[where[(e, s + lag)], unit] for e, s in events if (e, s + lag) in where]
    return (float(np.mean(values)) if values else np.nan), len(values)


# -- events and time courses ----------------------------------------------------------------
def test_events_are_onsets_and_changes_within_an_episode():
    ev = V.alignment_events(make_recording())
    onset = ev[ev["event"] == "onset"]
    assert onset["episode"].tolist() == [e for e, *_ in EPISODES] and (onset["step"] == 0).all()
    change = ev[ev["event"] == "action_change"]
    assert list(zip(change["episode"], change["step"], strict=True)) == CHANGES
    assert set(change["previous_action"]) == {"forward"} and set(change["action"]) == {"left"}
    assert onset["previous_action"].isna().all()


def test_time_courses_of_a_unit_that_rises_three_steps_after_onset():
    rec = make_recording()
    tc = V.time_courses(rec, CLASSES, lags=(-2, 9))
    key = (tc["event"] == "onset") & (tc["behaviour"] == V.ALL) & (tc["cls"] == "mirror")
    obs = tc[key & (tc["condition"] == "observation")].set_index("lag")
    exe = tc[key & (tc["condition"] == "execution")].set_index("lag")
    assert obs.loc[3, "value"] == pytest.approx(0.9) and exe.loc[2, "value"] == pytest.approx(0.7)
    for lag in (0, 1, 2, 4, 5):
        assert obs.loc[lag, "value"] == pytest.approx(0.1)
    # lags outside the episode are not filled: none before the onset, fewer late
    lengths = np.array([n for _, _, n, _ in EPISODES])
    assert obs["n_events"].tolist() == [
        int(np.sum(lengths > k)) if k >= 0 else 0 for k in range(-2, 10)
    ]
    assert np.isnan(obs.loc[-1, "value"]) and np.isnan(obs.loc[8, "value"])
    assert obs.loc[7, "n_events"] == 1 and (obs["n_units"] == 1).all()
    # the whole population is the mean of its units, event by event
    whole = tc[(tc["event"] == "onset") & (tc["behaviour"] == V.ALL) & (tc["cls"] == V.ALL)]
    whole = whole[whole["condition"] == "observation"].set_index("lag")
    onsets = [(e, 0) for e, *_ in EPISODES]
    for lag in (0, 3, 6):
        truth = np.mean([lag_truth(rec, onsets, lag, u)[0] for u in range(4)])
        assert whole.loc[lag, "value"] == pytest.approx(truth, rel=1e-6)
    go = tc[(tc["event"] == "onset") & (tc["behaviour"] == "go") & (tc["cls"] == "mirror")]
    assert (go[go["lag"] == 0]["n_events"] == 2).all()


def test_time_courses_aligned_to_action_changes():
    rec = make_recording()
    tc = V.time_courses(rec, CLASSES, conditions=["observation"], events=["action_change"])
    canonical = tc[(tc["cls"] == "canonical") & (tc["behaviour"] == V.ALL)].set_index("lag")
    assert canonical.loc[0, "value"] == pytest.approx(0.8)
    assert canonical.loc[1, "value"] == pytest.approx(0.2)
    assert canonical.loc[0, "n_events"] == len(CHANGES)
    assert canonical.loc[1, "n_events"] == len(CHANGES) - 1  # ep. 15 changes at its end
    for lag in (-3, -1, 1, 2, 5):
        truth, n = lag_truth(rec, CHANGES, lag, 3)
        row = tc[(tc["cls"] == "visual") & (tc["behaviour"] == V.ALL) & (tc["lag"] == lag)]
        assert row["value"].iloc[0] == pytest.approx(truth, rel=1e-6, nan_ok=True)
        assert row["n_events"].iloc[0] == n


def test_time_courses_do_not_depend_on_the_order_of_the_rows(rng):
    rec = make_recording()
    perm = rng.permutation(len(rec.trials))
    shuffled = Recording(
        seed=rec.seed,
        trials=rec.trials.iloc[perm].reset_index(drop=True),
        arrays={k: v[perm] for k, v in rec.arrays.items()},
        shapes=rec.shapes,
    )
    a, b = V.time_courses(rec, CLASSES), V.time_courses(shuffled, CLASSES)
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-6)


def test_som_time_courses_are_the_negated_distance():
    rec = make_recording()
    tc = V.time_courses(rec, area="SOM", conditions=["observation"], events=["onset"])
    lag0 = tc[(tc["lag"] == 0) & (tc["behaviour"] == V.ALL)]
    assert set(tc["cls"]) == {V.ALL} and set(tc["signal"]) == {"-distance"}
    x0 = np.mean([i for i in range(len(EPISODES))])  # x at step 0 is the episode's index
    assert lag0["value"].iloc[0] == pytest.approx(-(0.0 + x0 + 1.0) / 3)


# -- rasters --------------------------------------------------------------------------------
def preference_recording() -> Recording:
    """Units preferring (in execution) lift, go, pick and go (weaker than unit 1)."""
    rec = make_recording()
    b = rec.trials["behaviour"].to_numpy()
    exe = np.stack(
        [
            np.where(b == "lift", 0.9, 0.1),
            np.where(b == "go", 0.8, 0.2),
            np.where(b == "pick", 0.7, 0.1),
            np.where(b == "go", 0.4, 0.3),
        ],
        axis=1,
    ).astype(np.float32)
    rec.arrays[("execution", "HM.r2")] = exe
    return rec


def test_unit_raster_sorts_units_by_preferred_behaviour():
    rec = preference_recording()
    raster = V.unit_raster(rec, "execution")
    order = raster.drop_duplicates("unit").sort_values("order")
    assert order["unit"].tolist() == [1, 3, 2, 0]
    assert order["preferred"].tolist() == ["go", "go", "pick", "lift"]
    # every cell is the recorded value of that unit at that step
    X = rec.arrays[("execution", "HM.r2")]
    assert np.allclose(raster["value"], X[raster["t"].to_numpy(), raster["unit"].to_numpy()])
    # with classes, rows are grouped by class first (mirror, canonical, ..., unmodulated)
    by_class = V.unit_raster(rec, "execution", classes=CLASSES)
    rows = by_class.drop_duplicates("unit").sort_values("order")
    assert rows["unit"].tolist() == [0, 2, 3, 1]
    assert rows["cls"].tolist() == ["mirror", "canonical", "visual", "unmodulated"]


def test_unit_raster_by_action_uses_the_stated_condition():
    rec = preference_recording()
    left = (rec.trials["action"] == "left").to_numpy()
    rec.arrays[("observation", "HM.r")] = np.stack(
        [np.where(left, 0.2, 0.9), np.where(left, 0.9, 0.2)], axis=1
    ).astype(np.float32)
    rec.arrays[("execution", "HM.r2")] = rec.arrays[("execution", "HM.r2")][:, :2]
    raster = V.unit_raster(rec, "execution", sort_by="action", preference="observation")
    rows = raster.drop_duplicates("unit").sort_values("order")
    assert rows["preferred"].tolist() == ["forward", "left"] and rows["unit"].tolist() == [0, 1]
    assert set(raster["preference"]) == {"observation"}


def test_raster_steps_episodes_and_class_means():
    rec = make_recording()
    raster = V.unit_raster(rec, "observation", units=[2, 0], episodes=[11, 14], max_steps=4)
    assert set(raster["unit"]) == {0, 2} and raster["t"].nunique() == 8
    steps = raster.drop_duplicates("t").sort_values("t")
    assert steps["episode"].tolist() == [11] * 4 + [14] * 4
    assert steps["step"].tolist() == [0, 1, 2, 3] * 2
    cr = V.class_raster(rec, CLASSES, "observation")
    X = rec.arrays[("observation", "HM.r")]
    whole = cr[cr["cls"] == V.ALL].sort_values("t")
    assert np.allclose(whole["value"], X.mean(axis=1))
    assert cr[cr["cls"] == "canonical"].sort_values("t")["value"].tolist() == pytest.approx(
        X[:, 2].tolist()
    )
    assert V.typical_episodes(rec).tolist() == [10, 12, 14]  # nearest the median length


# -- trajectories ---------------------------------------------------------------------------
def test_trajectories_in_one_shared_space():
    """Activity on one line v: observation s * v, execution (s + 2) * v; PC1 is v and the
    execution trajectory is the observation one shifted by 2 |v| along it."""
    episodes = [(i, b, 4 + i // 3 % 3, None) for i, b in enumerate(["go", "pick", "lift"] * 4)]
    t = make_trials(episodes)
    step = t["step"].to_numpy(float)
    offset = t["behaviour"].map({"go": 0.0, "pick": 1.0, "lift": 3.0}).to_numpy()
    s = step + offset
    v = np.array([0.6, 0.0, 0.8])  # |v| = 1
    rec = make_recording(t)
    rec.arrays[("observation", "HM.r")] = (s[:, None] * v).astype(np.float32)
    rec.arrays[("execution", "HM.r2")] = ((s + 2.0)[:, None] * v).astype(np.float32)
    traj = V.population_trajectories(rec, n_components=2, min_episodes=3)
    pc1 = traj[traj["component"] == 1]
    assert pc1["explained"].iloc[0] == pytest.approx(1.0, abs=1e-6)
    obs = pc1[pc1["condition"] == "observation"].set_index(["behaviour", "step"])["value"]
    exe = pc1[pc1["condition"] == "execution"].set_index(["behaviour", "step"])["value"]
    sign = np.sign(obs[("go", 1)] - obs[("go", 0)])
    assert (exe - obs).to_numpy() == pytest.approx(np.full(len(obs), 2.0 * sign), abs=1e-5)
    assert obs[("lift", 0)] - obs[("go", 0)] == pytest.approx(3.0 * sign, abs=1e-5)
    # 4 episodes of each behaviour, 4, 5, 6 and 4 steps long: step 4 is reached by 2 only
    counts = pc1.drop_duplicates(["behaviour", "step"]).set_index(["behaviour", "step"])
    assert counts.loc[("go", 3), "n_episodes"] == 4 and ("go", 4) not in counts.index
    assert sorted(set(pc1["step"])) == [0, 1, 2, 3]


# -- tuning curves --------------------------------------------------------------------------
def test_tuning_curve_of_a_unit_tuned_to_x():
    rec = make_recording()
    x = rec.trials["x"].to_numpy()
    edges = np.array([0.0, 4.0, 8.0, 12.0, 19.0, 30.0])
    tc = V.tuning_curves(rec, "x", "observation", "HM.r", bins=edges, units=[3, 1])
    unit3 = tc[tc["unit"] == 3].set_index("bin")
    for k in range(4):
        inside = (x >= edges[k]) & (x < edges[k + 1])
        assert unit3.loc[k, "n"] == inside.sum()
        assert unit3.loc[k, "value"] == pytest.approx(np.mean(0.05 * x[inside]), rel=1e-6)
    assert unit3.loc[4, "n"] == 0 and np.isnan(unit3.loc[4, "value"])  # x <= 18 here
    assert unit3["centre"].tolist() == pytest.approx((edges[:-1] + edges[1:]) / 2)
    assert np.allclose(tc[tc["unit"] == 1]["value"].dropna(), 0.5)
    # integer bins: numpy's equal bins over the range, the last bin closed, as np.histogram
    auto = V.tuning_curves(rec, "x", "observation", "HM.r", bins=7, units=[3])
    counts, numpy_edges = np.histogram(x, bins=7)
    assert auto["n"].tolist() == counts.tolist()
    assert auto["left"].tolist() == pytest.approx(numpy_edges[:-1].tolist())
    last = x >= numpy_edges[-2]  # the last bin holds the maximum, on its right edge
    assert auto["value"].iloc[-1] == pytest.approx(np.mean(0.05 * x[last]), rel=1e-6)
    # values outside the given edges are left out
    narrow = V.tuning_curves(rec, "x", "observation", "HM.r", bins=[2.0, 6.0], units=[3])
    assert narrow["n"].iloc[0] == np.sum((x >= 2) & (x <= 6))


# -- observation against execution ----------------------------------------------------------
def test_observation_execution_responses_against_their_references():
    rec = make_recording()
    out = V.observation_execution(rec, CLASSES)
    obs, exe = rec.arrays[("observation", "HM.r")], rec.arrays[("execution", "HM.r2")]
    wide = out.pivot_table(index="unit", columns="test", values="value")
    assert wide["execution"].to_numpy() == pytest.approx((exe - F0).mean(axis=0), rel=1e-5)
    assert wide["observation_increment"].to_numpy() == pytest.approx(
        (obs - 0.1).mean(axis=0), rel=1e-5
    )
    assert wide["scene"].to_numpy() == pytest.approx(np.full(4, 0.1 - F0), rel=1e-5)
    first = out[out["test"] == "execution"].set_index("unit")
    assert first["cls"].tolist() == CLASSES["cls"].tolist()
    assert first["row"].tolist() == [0, 0, 1, 1] and first["col"].tolist() == [0, 1, 0, 1]
    assert set(out["reference"]) == {"null/HM.r1", "vision_only/HM.r"}


# -- bad input ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda r: V.time_courses(r, lags=(5, 1)), "run forward"),
        (lambda r: V.time_courses(r, lags=(0.5, 3)), "pair"),
        (lambda r: V.time_courses(r, events=["offset"]), "unknown event"),
        (lambda r: V.alignment_events(r, events=[]), "no event given"),
        (lambda r: V.time_courses(r, conditions=[]), "no condition"),
        (lambda r: V.time_courses(r, conditions=["motor_only"]), "unknown condition"),
        (lambda r: V.time_courses(r, CLASSES, area="SOM"), "classes of HM units"),
        (lambda r: V.time_courses(r, CLASSES.assign(seed=9)), "no unit of seed 3"),
        (lambda r: V.time_courses(r, CLASSES.assign(cls="grandmother")), "unknown unit classes"),
        (lambda r: V.time_courses(r, CLASSES.assign(unit=[0, 1, 2, 2])), "twice"),
        (lambda r: V.time_courses(r, CLASSES.assign(unit=[0, 1, 2, 7])), "out of range"),
        (lambda r: V.unit_raster(r, episodes=[99]), "not in the recording"),
        (lambda r: V.unit_raster(r, sort_by="colour"), "unknown label"),
        (lambda r: V.unit_raster(r, units=[4]), "out of range"),
        (lambda r: V.population_trajectories(r, n_components=9), "at most"),
        (lambda r: V.population_trajectories(r, min_episodes=0), "min_episodes"),
        (lambda r: V.tuning_curves(r, feature="speed"), "unknown feature"),
        (lambda r: V.tuning_curves(r, "x", "execution", "HM.r"), "cannot record"),
        (lambda r: V.tuning_curves(r, "x", "motor_only", "HM.r"), "lacks motor_only/HM.r"),
        (lambda r: V.tuning_curves(r, "x", "observation", "HMr"), "area.signal"),
        (lambda r: V.tuning_curves(r, "x", "observation", "HM.r", bins=[3, 1]), "increasing"),
        (lambda r: V.tuning_curves(r, "x", "observation", "HM.r", bins=0), "bins"),
        (lambda r: V.observation_execution(Recording(0, r.trials)), "lacks"),
        (lambda r: V.time_courses("recording"), "probes.Recording"),
    ],
)
def test_bad_input_is_refused_naming_it(call, message):
    with pytest.raises(ValueError, match=message):
        call(make_recording())


def test_repeated_steps_and_missing_columns_are_refused():
    rec = make_recording()
    twice = Recording(3, pd.concat([rec.trials.iloc[:1], rec.trials]), rec.arrays)
    with pytest.raises(ValueError, match="holds step 0 twice"):
        V.alignment_events(twice)
    no_x = Recording(3, rec.trials.drop(columns="x"), rec.arrays)
    with pytest.raises(ValueError, match=r"lacks columns \['x'\]"):
        V.tuning_curves(no_x, "x", "observation", "HM.r")


# -- figures --------------------------------------------------------------------------------
def test_plot_functions_return_figures():
    rec = preference_recording()
    two = pd.concat(
        [V.time_courses(make_recording(seed=s), CLASSES.assign(seed=s)) for s in (0, 1)]
    )
    traj_rec = make_recording(make_trials([(i, b, 5, 2) for i, b in enumerate(["go"] * 3)]))
    curves = V.tuning_curves(rec, "x", "observation", "HM.r", bins=4, units=[0, 3])
    figures = [
        plot_time_courses(two),
        plot_raster(V.unit_raster(rec, "execution", classes=CLASSES)),
        plot_raster(V.class_raster(rec, CLASSES, "execution")),
        plot_trajectories(V.population_trajectories(traj_rec, n_components=2)),
        plot_tuning_curves(curves),
        plot_tuning_curves(curves.assign(cls="mirror")),
        plot_observation_execution(V.observation_execution(rec, CLASSES)),
    ]
    for fig in figures:
        assert isinstance(fig, matplotlib.figure.Figure) and fig.axes
        plt.close(fig)
    with pytest.raises(ValueError, match="no rows of behaviour"):
        plot_time_courses(two, behaviour="dance")


# -- the report section ---------------------------------------------------------------------
def section_frames(rng: np.random.Generator) -> dict[str, pd.DataFrame]:
    """The section's tables for two hand-built subjects with random activity."""
    from analyses import probe_views

    frames: dict[str, list[pd.DataFrame]] = {}
    for seed in (0, 1):
        lengths = rng.integers(4, 9, size=12)
        eps = [
            (i, b, int(n), 2)
            for i, (b, n) in enumerate(zip(["go", "pick", "lift"] * 4, lengths, strict=True))
        ]
        rec = make_recording(make_trials(eps), seed=seed)
        n = len(rec.trials)
        for key in [("observation", "HM.r"), ("execution", "HM.r2"), ("vision_only", "HM.r")]:
            rec.arrays[key] = rng.uniform(0.02, 0.98, (n, 4)).astype(np.float32)
        classes = CLASSES.assign(seed=seed)
        for key, frame in probe_views.compute(rec, classes).items():
            frames.setdefault(f"{probe_views.NAME}_{key}", []).append(frame)
    return {k: pd.concat(v, ignore_index=True) for k, v in frames.items()}


def test_section_writes_figures_and_tables_and_makes_no_claims(tmp_path, rng):
    from analyses import pipeline, probe_views, registry
    from analyses.report import Report

    report = Report(tmp_path)
    findings = probe_views.section(report, section_frames(rng))
    assert not [k for k in findings if k.startswith("claim_values_")]
    text = (tmp_path / "probe_views.md").read_text()
    files = report.files[probe_views.NAME]
    assert sum(f.startswith("figures/") for f in files) == 6
    for f in files:
        assert (tmp_path / f).stat().st_size > 0, f
    assert "tables/probe_views_time_courses.csv" in text
    table = pd.read_csv(tmp_path / "tables" / "probe_views_time_courses.csv")
    assert table["mean"].dropna().between(0, 1).all() and (table["n"] == 2).any()
    assert {"ci_low", "ci_high"} <= set(table.columns)
    # the claims table is built from the other sections' values alone
    with pytest.raises(ValueError, match="no probing section reported claim values"):
        pipeline.claims_section(report, findings, rng)
    values = pd.DataFrame(
        [
            {"claim": key, "seed": seed, "value": 0.6 + 0.1 * seed}
            for key in registry.section_keys("probe_units")
            for seed in (0, 1)
        ]
    )
    both = {**findings, "claim_values_probe_units": registry.section_values("probe_units", values)}
    claims = pipeline.claims_section(report, both, rng)["claims"]
    assert {row["claim"] for row in claims} == set(registry.section_keys("probe_units"))


@pytest.mark.slow
def test_section_on_a_tiny_reproduction_beside_the_claims(tmp_path):
    from conftest import tiny_reproduce_config

    from analyses import pipeline

    names = ["probe_units", "probe_views", "claims"]
    out = tmp_path / "report"
    summary = pipeline.run(
        tiny_reproduce_config(), out=out, only=names, cache_dir=tmp_path / "cache", progress=False
    )
    assert "probe_views" in summary["files"] and (out / "probe_views.md").exists()
    assert "Time-resolved views" in (out / "README.md").read_text()
    claims = pd.read_csv(out / "tables" / "claims.csv")
    assert set(claims["claim"]) == {"most_mirror", "rf_localisation", "rf_canonical"}
    assert summary["results"]["probe_views_explained"]
