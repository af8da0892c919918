"""Population analyses: cross-condition decoding, RSA and subspace alignment."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, toy_pair
from matplotlib.figure import Figure

from mirror_analysis import MirrorNetwork
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.plots.population import plot_alignment, plot_decoding, plot_rdms
from mirror_analysis.probing.population.decoding import cross_decoding, episode_folds
from mirror_analysis.probing.population.rsa import (
    condition_rdms,
    partial_spearman,
    rdm_similarity,
    vision_codes,
)
from mirror_analysis.probing.population.subspaces import alignment_index, subspace_alignment
from mirror_analysis.probing.probes import Recording, record

N_UNITS = 30


def make_trials(episodes_per_behaviour: int = 6, steps: int = 12) -> pd.DataFrame:
    """Episodes of every behaviour; actions in runs of 3 steps, drawn at random (aperiodic)."""
    blocks = np.random.default_rng(99).integers(0, 4, size=(3 * episodes_per_behaviour, steps))
    rows = []
    episode = 0
    for _ in range(episodes_per_behaviour):
        for behaviour in WORDS:
            for step in range(steps):
                rows.append(
                    {
                        "episode": episode,
                        "step": step,
                        "behaviour": behaviour,
                        "vision_x": 0.0,
                        "vision_y": 0.0,
                        "vision_phi": 0.0,
                        "action": ACTIONS[blocks[episode, step // 3]],
                    }
                )
            episode += 1
    return pd.DataFrame(rows)


def coded(trials: pd.DataFrame, rng: np.random.Generator, units: slice, noise: float = 0.3):
    """Activity coding behaviour and teacher's action in ``units`` (plus noise everywhere)."""
    n = len(trials)
    X = rng.normal(0, noise, (n, N_UNITS))
    b = np.array([WORDS.index(v) for v in trials["behaviour"]])
    a = np.array([ACTIONS.index(v) for v in trials["action"]])
    idx = np.arange(N_UNITS)[units]
    rows = np.arange(n)
    X[rows, idx[b]] += 2.0
    X[rows, idx[3 + a]] += 2.0
    # a smooth within-episode drift gives the data structure beyond the labels
    X[:, idx[7:]] += np.outer(trials["step"].to_numpy() / 12.0, np.linspace(0.5, 1.5, idx.size - 7))
    return X


def make_recording(obs: np.ndarray, exe: np.ndarray, vis: np.ndarray, trials: pd.DataFrame):
    n = len(trials)
    motor = np.full((n, 4), 0.1)
    motor[np.arange(n), [ACTIONS.index(a) for a in trials["action"]]] = 1.0  # produced = seen
    arrays = {
        ("observation", "HM.r"): obs,
        ("vision_only", "HM.r"): vis,
        ("execution", "HM.r2"): exe,
        ("execution", "motor.output"): motor,
        ("observation", "SOM.distance"): np.abs(obs[:, :16]) + 1.0,
        ("execution", "SOM.distance"): np.abs(exe[:, :16]) + 1.0,
        ("vision_only", "SOM.distance"): np.abs(vis[:, :16]) + 1.0,
    }
    arrays = {k: np.asarray(v, dtype=np.float32) for k, v in arrays.items()}
    return Recording(seed=3, trials=trials, arrays=arrays, shapes={"HM.r": (5, 6)})


@pytest.fixture(scope="module")
def identical():
    trials = make_trials()
    X = coded(trials, np.random.default_rng(0), slice(0, 20))
    return make_recording(X, X, X, trials)


@pytest.fixture(scope="module")
def disjoint():
    """Observation codes in units 0-14, execution in units 15-29: orthogonal subspaces."""
    trials = make_trials()
    rng = np.random.default_rng(1)
    obs = coded(trials, rng, slice(0, 15), noise=0.01)
    exe = coded(trials, rng, slice(15, 30), noise=0.01)
    noise = rng.normal(0, 0.3, obs.shape)
    return make_recording(obs, exe, noise, trials)


# -- decoding -------------------------------------------------------------------------------
def test_identical_conditions_transfer_exactly_as_within(identical):
    dec = cross_decoding(
        identical, n_splits=3, n_components=10, n_permutations=100, rng=np.random.default_rng(2)
    )
    assert set(dec["target"]) == {"behaviour", "action"} and len(dec) == 2 * 9
    for target, part in dec.groupby("target"):
        acc = part["accuracy"].to_numpy()
        assert np.allclose(acc, acc[0]), target  # every (train, test) pair is the same
        assert acc[0] > 0.9 and (part["p_value"] < 0.02).all()
    beh = dec[dec["target"] == "behaviour"]
    assert beh["chance_mean"].between(0.25, 0.42).all()
    assert set(dec["kind"]) == {"within", "transfer"}


def test_transfer_fails_between_disjoint_codes_but_within_succeeds(disjoint):
    dec = cross_decoding(
        disjoint,
        targets=["behaviour"],
        conditions=["execution", "observation"],
        n_splits=3,
        n_components=10,
        n_permutations=100,
        rng=np.random.default_rng(3),
    )
    within = dec[dec["kind"] == "within"]
    transfer = dec[dec["kind"] == "transfer"]
    assert (within["accuracy"] > 0.9).all()
    assert (transfer["accuracy"] < 0.6).all()


def test_noise_decodes_at_chance():
    trials = make_trials()
    rng = np.random.default_rng(5)
    X = rng.normal(size=(len(trials), N_UNITS))
    rec = make_recording(X, X, X, trials)
    dec = cross_decoding(
        rec,
        targets=["behaviour"],
        conditions=["observation"],
        n_splits=3,
        n_components=5,
        n_permutations=200,
        rng=rng,
    )
    row = dec.iloc[0]
    assert abs(row["accuracy"] - 1 / 3) < 0.15 and row["p_value"] > 0.01


def test_folds_hold_out_whole_episodes_of_every_behaviour(identical):
    folds = episode_folds(identical, 3, np.random.default_rng(0))
    episode = identical.trials["episode"].to_numpy()
    behaviour = identical.trials["behaviour"].to_numpy()
    held = np.zeros(len(episode), int)
    for train, test in folds:
        assert not set(episode[train]) & set(episode[test])
        assert set(behaviour[test]) == set(WORDS)
        held[test] += 1
    assert (held == 1).all()


def test_same_rng_gives_identical_results(identical):
    kw = {"n_splits": 3, "n_components": 5, "n_permutations": 50}
    a = cross_decoding(identical, rng=np.random.default_rng(11), **kw)
    b = cross_decoding(identical, rng=np.random.default_rng(11), **kw)
    pd.testing.assert_frame_equal(a, b)
    a = subspace_alignment(
        identical, n_components=3, n_permutations=30, rng=np.random.default_rng(4)
    )
    b = subspace_alignment(
        identical, n_components=3, n_permutations=30, rng=np.random.default_rng(4)
    )
    pd.testing.assert_frame_equal(a, b)


# -- RSA ------------------------------------------------------------------------------------
def test_rsa_of_identical_conditions_is_one_and_significant(identical):
    rdms = condition_rdms(identical, min_steps=3)
    cells = rdms["n_cells"].iloc[0]
    # a response and a vision-code RDM per condition, every ordered cell pair
    assert cells >= 6 and len(rdms) == 3 * 2 * cells * cells
    assert set(rdms["pattern"]) == {"response", "vision"}
    assert np.allclose(rdms[rdms["cell_a"] == rdms["cell_b"]]["dissimilarity"], 0.0)
    sim = rdm_similarity(rdms, n_permutations=300, rng=np.random.default_rng(6))
    assert len(sim) == 3
    assert np.allclose(sim["spearman"], 1.0) and (sim["p_value"] < 0.02).all()
    assert (sim["null_mean"].abs() < 0.2).all()
    # every step sees the same scene: a constant vision RDM partials out nothing
    assert np.allclose(sim["partial_spearman"], 1.0)
    assert sim["vision_a"].isna().all()


def test_rsa_null_of_unrelated_rdms(disjoint):
    rng = np.random.default_rng(7)
    trials = disjoint.trials
    a = rng.normal(size=(len(trials), N_UNITS))
    b = rng.normal(size=(len(trials), N_UNITS))
    rec = make_recording(a, b, a, trials)
    rdms = condition_rdms(rec, conditions=["observation", "execution"], min_steps=3)
    sim = rdm_similarity(rdms, n_permutations=300, rng=rng).iloc[0]
    assert sim["p_value"] > 0.01


def test_partial_spearman_by_hand():
    x = np.array([3.0, 1.0, 4.0, 1.5, 5.0, 9.0, 2.0, 6.0])
    y = np.array([2.0, 7.0, 1.0, 8.0, 2.5, 8.5, 1.8, 2.8])
    z = np.array([1.0, 4.0, 2.0, 8.0, 5.0, 7.0, 3.0, 6.0])
    w = np.array([0.5, 0.1, 0.9, 0.3, 0.7, 0.2, 0.8, 0.4])

    def ranks(v):  # no ties in these vectors
        return np.argsort(np.argsort(v)).astype(float) + 1.0

    def residual(v, covs):
        design = np.column_stack([np.ones(v.size), *covs])
        return v - design @ np.linalg.solve(design.T @ design, design.T @ v)

    rx, ry, rz, rw = ranks(x), ranks(y), ranks(z), ranks(w)
    one = np.corrcoef(residual(rx, [rz]), residual(ry, [rz]))[0, 1]
    assert partial_spearman(x, y, z) == pytest.approx(one)
    # the textbook formula with one covariate
    r = np.corrcoef([rx, ry, rz])
    formula = (r[0, 1] - r[0, 2] * r[1, 2]) / np.sqrt((1 - r[0, 2] ** 2) * (1 - r[1, 2] ** 2))
    assert one == pytest.approx(formula)
    two = np.corrcoef(residual(rx, [rz, rw]), residual(ry, [rz, rw]))[0, 1]
    assert partial_spearman(x, y, np.stack([z, w])) == pytest.approx(two)
    assert abs(two - one) > 0.01  # the second covariate matters here
    # a monotone transform changes nothing (ranks); x explained by z: undefined
    assert partial_spearman(np.exp(x), y**3, z) == pytest.approx(one)
    assert np.isnan(partial_spearman(2 * z + 1, y, z))
    with pytest.raises(ValueError, match="same length"):
        partial_spearman(x, y[:-1], z)


def _scene_trials(seed: int) -> pd.DataFrame:
    """Trials whose scene (x, y, phi) depends on the (behaviour, action) cell, with jitter."""
    trials = make_trials()
    rng = np.random.default_rng(seed)
    centres = {
        (b, a): (rng.uniform(3, 30), rng.uniform(-30, 30), rng.uniform(-3, 3))
        for b in WORDS
        for a in ACTIONS
    }
    c = np.array([centres[k] for k in zip(trials["behaviour"], trials["action"], strict=True)])
    jitter = rng.normal(0, 1, c.shape) * [1.0, 1.0, 0.1]
    x, y, phi = (c + jitter).T
    return trials.assign(vision_x=x, vision_y=y, vision_phi=phi)


@pytest.mark.parametrize("seed", [0, 1])
def test_partial_rsa_removes_what_only_the_shared_scene_explains(seed):
    """Both conditions carry the vision code plus a private cell code each: their raw RDMs
    agree (rho ~ 1) only because they see the same scenes, and the partial correlation with
    the vision RDM partialled out is near 0. A cell code shared by both keeps it high."""
    trials = _scene_trials(seed)
    rng = np.random.default_rng(100 + seed)
    vision = vision_codes(Recording(0, trials, {}))
    cell = np.array(
        [
            WORDS.index(b) * 4 + ACTIONS.index(a)
            for b, a in zip(trials["behaviour"], trials["action"], strict=True)
        ]
    )

    def condition(shared: np.ndarray | None) -> np.ndarray:
        private = 0.3 * rng.normal(0, 1, (12, 40))[cell] + 0.3 * rng.normal(0, 1, (cell.size, 40))
        parts = [vision, private] + ([shared] if shared is not None else [])
        return np.concatenate(parts, axis=1)

    result = {}
    for name, shared in (("scene", None), ("shared", 0.6 * rng.normal(0, 1, (12, 40))[cell])):
        obs, exe = condition(shared), condition(shared)
        rec = make_recording(obs, exe, obs, trials)
        rdms = condition_rdms(rec, conditions=["execution", "observation"], min_steps=3)
        result[name] = rdm_similarity(rdms, n_permutations=100, rng=rng).iloc[0]
    for row in result.values():
        assert row["spearman"] > 0.9 and row["p_value"] < 0.05
        assert row["vision_a"] > 0.9 and row["vision_b"] > 0.9
    assert abs(result["scene"]["partial_spearman"]) < 0.4
    assert result["shared"]["partial_spearman"] > 0.7


def test_population_claim_values_and_bounded_rsa_summary():
    from analyses import probe_population, registry

    rows = []
    for seed, (rho, partial) in enumerate([(0.99, 0.10), (0.97, 0.30), (1.0, 0.25)]):
        for area in ("HM", "SOM"):
            rows.append(
                {
                    "seed": seed,
                    "area": area,
                    "condition_a": "execution",
                    "condition_b": "observation",
                    "spearman": rho if area == "HM" else rho - 0.5,
                    "null_mean": 0.05,
                    "null_q95": 0.4,
                    "p_value": 0.01,
                    "partial_spearman": partial if area == "HM" else np.nan,
                    "vision_a": 0.98,
                    "vision_b": 0.99,
                    "n_cells": 10,
                }
            )
        rows.append({**rows[-2], "condition_b": "vision_only", "partial_spearman": 0.9})
    rsa = pd.DataFrame(rows)
    values = probe_population.claim_values(rsa).set_index(["claim", "seed"])["value"]
    assert values[("rsa_hm", 1)] == pytest.approx(0.30)  # the partial rho, not the raw one
    assert values[("rsa_hm_raw", 1)] == pytest.approx(0.97 - 0.05)
    assert np.isnan(values[("rsa_som", 0)])
    assert len(registry.section_values("probe_population", values.reset_index())) == 9
    table = probe_population.rsa_summary(rsa).set_index(["area", "condition_b"])
    hm = table.loc[("HM", "observation")]
    # rho near 1 over three seeds: a Student-t interval would pass 1, this one cannot
    assert hm["spearman"] == pytest.approx((0.99 + 0.97 + 1.0) / 3)
    assert -1 <= hm["spearman_low"] < hm["spearman"] < hm["spearman_high"] <= 1
    assert table.loc[("SOM", "observation"), "n_seeds"] == 3
    assert np.isnan(table.loc[("SOM", "observation"), "partial_spearman"])


# -- subspace alignment ---------------------------------------------------------------------
def test_alignment_is_one_for_identical_and_near_zero_for_orthogonal(identical, disjoint):
    same = subspace_alignment(
        identical, n_components=4, n_permutations=200, rng=np.random.default_rng(8)
    )
    assert np.allclose(same["alignment"], 1.0)
    assert (same["p_value"] < 0.01).all() and (same["null_q95"] < 1.0).all()
    assert (same["within"] > 0.8).all() and same["variance_explained"].between(0, 1).all()
    apart = subspace_alignment(
        disjoint,
        conditions=["execution", "observation"],
        n_components=4,
        n_permutations=200,
        rng=np.random.default_rng(8),
    )
    assert (apart["alignment"] < 0.05).all()
    assert (apart["p_value"] > 0.5).all()


def test_alignment_index_by_hand():
    C = np.diag([4.0, 1.0, 0.0])
    assert alignment_index(C, np.eye(3)[:, :1], 4.0) == pytest.approx(1.0)
    assert alignment_index(C, np.eye(3)[:, 1:2], 4.0) == pytest.approx(0.25)
    assert alignment_index(C, np.eye(3)[:, 2:], 4.0) == pytest.approx(0.0)


# -- a trained network, plots -------------------------------------------------------------
def test_population_analyses_run_on_a_trained_network():
    train, test = toy_pair(5, 300)
    net = MirrorNetwork(tiny_network_config()).fit(train, progress=False)
    rec = record(net, test, seed=5)
    rng = np.random.default_rng(0)
    dec = cross_decoding(rec, n_splits=2, n_components=10, n_permutations=50, rng=rng)
    within = dec[(dec["kind"] == "within") & (dec["target"] == "behaviour")]
    assert (within["accuracy"] > within["chance_q95"]).any()
    rdms = condition_rdms(rec, min_steps=2)
    sim = rdm_similarity(rdms, n_permutations=50, rng=rng)
    al = subspace_alignment(rec, n_components=5, n_permutations=50, rng=rng)
    assert al["alignment"].between(0, 1 + 1e-9).all() and sim["spearman"].between(-1, 1).all()
    assert isinstance(plot_decoding(dec, area="HM"), Figure)
    fig = plot_rdms(rdms)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles == ["execution", "observation", "vision only", "vision code (execution cells)"]
    assert len(plot_rdms(rdms, vision=None).axes) == 3 + 1  # three panels and a colour bar
    assert isinstance(plot_alignment(al), Figure)


# -- bad input ----------------------------------------------------------------------------
def test_bad_inputs_are_refused_with_clear_errors(identical):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="too few trials for 7-fold cross-validation"):
        cross_decoding(identical, n_splits=7, rng=rng)
    with pytest.raises(ValueError, match="unknown condition for area HM 'sleep'"):
        cross_decoding(identical, conditions=["execution", "sleep"], rng=rng)
    with pytest.raises(ValueError, match=r"lacks HM\.r in condition 'observation'"):
        arrays = {k: v for k, v in identical.arrays.items() if k[0] != "observation"}
        cross_decoding(Recording(0, identical.trials, arrays), rng=rng)
    with pytest.raises(ValueError, match="conditions must be distinct"):
        subspace_alignment(identical, conditions=["execution", "execution"], rng=rng)
    with pytest.raises(ValueError, match="need at least 2 condition"):
        subspace_alignment(identical, conditions=["execution"], rng=rng)
    with pytest.raises(ValueError, match="n_components must be < the 30 units"):
        subspace_alignment(identical, n_components=30, rng=rng)
    with pytest.raises(ValueError, match="unknown target 'colour'"):
        cross_decoding(identical, targets=["colour"], rng=rng)
    with pytest.raises(ValueError, match="an RDM comparison needs at least 3"):
        condition_rdms(identical, min_steps=1000)
    rdms = condition_rdms(identical, min_steps=3)
    with pytest.raises(ValueError, match="rdms must hold one seed and one area"):
        rdm_similarity(pd.concat([rdms, rdms.assign(seed=4)]), rng=rng)
    with pytest.raises(ValueError, match="has RDMs of patterns \\['response'\\]"):
        rdm_similarity(rdms[rdms["pattern"] == "response"], rng=rng)
    with pytest.raises(ValueError, match="lack the vision state columns"):
        condition_rdms(Recording(0, identical.trials.drop(columns="vision_x"), identical.arrays))
    with pytest.raises(ValueError, match="data lacks columns"):
        plot_decoding(pd.DataFrame({"accuracy": [0.5]}))
