"""Table 1 under every reading of the paper's test: placements, the literal SOM schedule
(``MirrorNetwork.fit_som``) and the sensitivity section end to end."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from conftest import tiny_network_config, tiny_reproduce_config

from mirror_analysis import MirrorNetwork, NotFittedError
from mirror_analysis.model.config import SOMConfig, TrainingConfig, validate_knots
from mirror_analysis.synthetic import toy_demonstrations
from sim_bullet.geometry import DEFAULT_GEOMETRY, is_free, vision_frame
from sim_bullet.placements import COLUMNS, PLACED, PLACEMENTS, place
from sim_bullet.teacher import Teacher, TeacherConfig

BEHAVIOURS = ("go", "pick", "lift")
N = 400


@pytest.fixture(scope="module")
def teacher() -> Teacher:
    return Teacher(TeacherConfig(pick_controller="scripted"))


@pytest.fixture(scope="module")
def placed(teacher) -> dict[tuple[str, str], pd.DataFrame]:
    rng = np.random.default_rng(7)
    return {(r, b): place(r, b, N, rng, teacher) for r in PLACED for b in BEHAVIOURS}


# -- placements ---------------------------------------------------------------------------
def test_every_reading_places_free_states_with_their_vision_frame(placed):
    for (reading, behaviour), frame in placed.items():
        assert list(frame.columns) == list(COLUMNS) and len(frame) == N, reading
        assert (frame["behaviour"] == behaviour).all()
        assert all(is_free(x, y, DEFAULT_GEOMETRY) for x, y in zip(frame.x, frame.y, strict=True))
        for row in frame.head(50).itertuples():
            want = vision_frame((row.x, row.y, row.phi), behaviour, DEFAULT_GEOMETRY)
            assert (row.vision_x, row.vision_y, row.vision_phi) == pytest.approx(want)


def test_the_authors_box_bounds_and_headings(placed):
    for behaviour in BEHAVIOURS:
        box = placed[("authors_box", behaviour)]
        anyh = placed[("authors_box_any_heading", behaviour)]
        for frame in (box, anyh):
            assert frame["x"].between(0.0, 16.0, inclusive="left").all()
            assert frame["y"].between(-12.0, 12.0, inclusive="left").all()
            assert frame["x"].max() > 15.0 and frame["y"].min() < -11.0 and frame["y"].max() > 11
            assert (frame["x"] >= DEFAULT_GEOMETRY.robot_radius).all()  # rejected: not free
        assert (box["phi"] == 0.0).all()
        assert anyh["phi"].between(-math.pi, math.pi, inclusive="left").all()
        assert anyh["phi"].std() > 1.5 and anyh["phi"].min() < -3.0 and anyh["phi"].max() > 3.0


def test_free_space_covers_the_arena(placed):
    g = DEFAULT_GEOMETRY
    frame = pd.concat([placed[("free_space", b)] for b in BEHAVIOURS])
    assert frame["x"].min() < 3.0 and frame["x"].max() > g.depth - 3.0
    assert frame["y"].min() < -g.half_width + 3.0 and frame["y"].max() > g.half_width - 3.0
    cells = pd.crosstab(pd.cut(frame["x"], 4), pd.cut(frame["y"], 4))
    assert (cells.to_numpy() > 0).all()  # every quarter of the arena in both axes
    assert frame["phi"].std() > 1.5


def test_episode_starts_are_the_teachers_start_distribution(placed, teacher):
    lift = placed[("episode_starts", "lift")]
    assert lift["x"].max() < teacher.config.docking.success_x and lift["phi"].abs().max() < 0.5
    go = placed[("episode_starts", "go")]
    assert go["x"].max() > 30.0  # all over the arena, unlike the box


def test_the_teacher_action_is_a_fresh_teachers(placed, teacher):
    fresh = Teacher(teacher.config)
    for frame in placed.values():
        for row in frame.head(60).itertuples():
            fresh.reset_episode(row.behaviour)
            assert row.teacher_action == fresh.action((row.x, row.y, row.phi), row.behaviour)


def test_placements_are_reproducible_from_the_generator(teacher):
    a = place("free_space", "go", 20, np.random.default_rng(3), teacher)
    b = place("free_space", "go", 20, np.random.default_rng(3), teacher)
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("teacher_visits", "go", 5), "demonstration pool"),
        (("box", "go", 5), "unknown placement reading 'box'"),
        (("free_space", "dance", 5), "unknown behaviour 'dance'"),
        (("free_space", "go", 0), "n must be an integer >= 1"),
        (("free_space", "go", 2.5), "n must be an integer >= 1"),
        (("free_space", "go", True), "n must be an integer >= 1"),
    ],
)
def test_bad_placement_input_is_refused(teacher, args, match):
    with pytest.raises(ValueError, match=match):
        place(*args, np.random.default_rng(0), teacher)


def test_a_non_generator_rng_is_refused(teacher):
    with pytest.raises(ValueError, match=r"numpy\.random\.Generator"):
        place("authors_box", "go", 3, np.random.RandomState(0), teacher)
    with pytest.raises(ValueError, match=r"numpy\.random\.Generator"):
        place("authors_box", "go", 3, 0, teacher)


def test_readings_list_the_demonstration_reading_first():
    assert PLACEMENTS[0] == "teacher_visits" and PLACED == PLACEMENTS[1:]


# -- the SOM schedule ---------------------------------------------------------------------
def test_the_literal_knots_validate_and_jump_back_to_1():
    from analyses.common import LITERAL_SIGMA_KNOTS
    from mirror_analysis.model.som import SigmaSchedule

    assert validate_knots(LITERAL_SIGMA_KNOTS) == LITERAL_SIGMA_KNOTS
    assert SOMConfig(sigma_knots=LITERAL_SIGMA_KNOTS).sigma_knots == LITERAL_SIGMA_KNOTS
    sigma = SigmaSchedule(LITERAL_SIGMA_KNOTS)(1001)
    assert sigma[0] == 12.0 and sigma[100] == pytest.approx(0.1) and sigma[-1] == 0.01
    assert sigma[101] == pytest.approx(1.0 - 0.99 * (0.001 - 1e-9) / (0.9 - 1e-9))


@pytest.fixture(scope="module")
def toy_net():
    data = toy_demonstrations(3000, np.random.default_rng(5))
    return data, MirrorNetwork(tiny_network_config()).fit(data, progress=False)


def test_fit_som_on_the_shared_hm_equals_fit_bit_for_bit(toy_net):
    data, net = toy_net
    again = MirrorNetwork.from_hm(net).fit_som(data, progress=False)
    assert again.is_fitted_ and again.config == net.config
    for a, b in ((again.hm.W_bu, net.hm.W_bu), (again.hm.W_td, net.hm.W_td)):
        assert np.array_equal(a, b)
    assert np.array_equal(again.som.W, net.som.W)
    assert np.array_equal(again.som.winners_, net.som.winners_)


def test_from_hm_trains_only_the_som_with_another_schedule(toy_net):
    from analyses.common import LITERAL_SIGMA_KNOTS

    data, net = toy_net
    cfg = net.config.replace(som=SOMConfig(n_rows=10, n_cols=10, sigma_knots=LITERAL_SIGMA_KNOTS))
    literal = MirrorNetwork.from_hm(net, cfg)
    assert not literal.is_fitted_
    with pytest.raises(NotFittedError):
        literal.perform(np.zeros((1, literal.layout.n_vision)), ["go"])
    literal.fit_som(data, progress=False)
    assert np.array_equal(literal.hm.W_bu, net.hm.W_bu)
    assert not np.array_equal(literal.som.W, net.som.W)
    assert literal.hm.W_bu is not net.hm.W_bu  # a copy, not shared memory


def test_from_hm_and_fit_som_refuse_bad_input(toy_net):
    data, net = toy_net
    with pytest.raises(ValueError, match=r"only 'som' and 'training\.som_samples'"):
        MirrorNetwork.from_hm(net, net.config.replace(seed=1))
    other = net.config.replace(training=TrainingConfig(hm_samples=10, som_samples=8000))
    with pytest.raises(ValueError, match=r"\['training'\]"):
        MirrorNetwork.from_hm(net, other)
    with pytest.raises(ValueError, match="must be a MirrorNetwork"):
        MirrorNetwork.from_hm("net")
    fresh = MirrorNetwork(net.config)
    with pytest.raises(NotFittedError, match="HM area is not trained"):
        fresh.fit_som(data, progress=False)
    with pytest.raises(NotFittedError, match="not trained"):
        MirrorNetwork.from_hm(fresh)


# -- the sensitivity section --------------------------------------------------------------
def test_the_sensitivity_section_end_to_end(tmp_path, _isolated_cache):
    from analyses import table1, table1_readings

    out = tmp_path / "report"
    summary = table1_readings.run(
        tiny_reproduce_config(), out=out, cache_dir=_isolated_cache, progress=False
    )
    table = pd.read_csv(out / "tables" / "table1_sensitivity.csv")
    print(table.to_string())
    hier = table[table["network"] == "hierarchy"]
    assert set(zip(hier["reading"], hier["behaviour"], strict=True)) == {
        (r, b) for r in PLACEMENTS for b in BEHAVIOURS
    }
    literal = table[table["network"] == "hierarchy, literal SOM schedule"]
    assert set(literal["reading"]) == {table1.PRIMARY} and set(literal["behaviour"]) == set(
        BEHAVIOURS
    )
    assert table["errors"].between(0, 1000).all() and (table["steps"] == 30).all()
    facts = pd.read_csv(out / "tables" / "table1_sensitivity_facts.csv")
    assert len(facts) == len(PLACEMENTS) + 1 and facts["facts_held"].between(0, 4).all()
    text = (out / "table1_readings.md").read_text()
    assert f"The primary reading is `{table1.PRIMARY}`" in text
    assert (out / "figures" / "table1_readings.png").stat().st_size > 1000
    assert summary["results"]["table1_sensitivity"]
    assert "hierarchy-literal-som" in summary["inputs"]["0"]
