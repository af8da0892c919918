"""Table 1 counting, the Table 1 protocol, recognition summaries and word sensitivity."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from conftest import hand_table1_steps, table1_steps, tiny_network_config, toy_pair

from mirror_analysis import MirrorNetwork
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_vision
from mirror_analysis.reproduction.activations import activation_frames
from mirror_analysis.reproduction.recognition import (
    accuracy_by_step,
    behaviour_step,
    confusion,
    confusion_wide,
    recognition_accuracy,
    recognition_steps,
)
from mirror_analysis.reproduction.table1 import (
    PAPER_TABLE1,
    count_column,
    format_table1,
    mean_worst_unit,
    states_from_demonstrations,
    table1_counts,
    table1_long,
    table1_protocol,
)
from mirror_analysis.reproduction.word_sensitivity import word_sensitivity

TINY = tiny_network_config()


@pytest.fixture(scope="module")
def toy():
    return toy_pair(7, 600)


@pytest.fixture(scope="module")
def net(toy):
    return MirrorNetwork(TINY).fit(toy[0], progress=False)


HAND = hand_table1_steps()


def test_table1_counting_on_a_hand_made_case():
    counts = table1_counts(HAND).set_index("behaviour")
    assert list(counts.index) == ["go", "pick", "lift"]
    go, pick, lift = counts.loc["go"], counts.loc["pick"], counts.loc["lift"]
    assert (go["steps"], go["errors"]) == (6, 3)
    assert (go["minus_forward"], go["plus_forward"], go["minus_left"], go["plus_left"]) == (
        2,
        1,
        1,
        2,
    )
    assert go["minus_backward"] == go["plus_right"] == 0
    # minus_forward (2) ties with plus_left (2): ACTIONS order puts forward first
    assert (go["worst_unit"], go["worst_sign"], go["worst_count"]) == ("forward", "-", 2)
    assert (pick["steps"], pick["errors"]) == (3, 2)
    assert (pick["minus_right"], pick["minus_left"], pick["plus_backward"]) == (1, 1, 2)
    assert (pick["worst_unit"], pick["worst_sign"], pick["worst_count"]) == ("backward", "+", 2)
    assert (lift["steps"], lift["errors"], lift["worst_count"]) == (2, 0, 0)
    assert pd.isna(lift["worst_unit"]) and lift["error_rate"] == 0.0
    assert go["error_rate"] == pytest.approx(0.5)
    # every error is one '-' and one '+'
    for row in counts.itertuples():
        minus = sum(getattr(row, f"minus_{u}") for u in ACTIONS)
        plus = sum(getattr(row, f"plus_{u}") for u in ACTIONS)
        assert minus == plus == row.errors


def test_ties_between_signs_of_one_unit_go_to_minus():
    data = table1_steps([("go", "forward", "left", 1), ("go", "left", "forward", 1)])
    row = table1_counts(data).iloc[0]
    assert (row["worst_unit"], row["worst_sign"], row["worst_count"]) == ("forward", "-", 1)


def test_table1_long_and_seed_groups():
    long = table1_long(HAND)
    assert list(long.columns) == ["behaviour", "unit", "sign", "count"]
    assert len(long) == 3 * len(ACTIONS) * 2
    got = long.set_index(["behaviour", "unit", "sign"])["count"]
    assert got[("go", "left", "+")] == 2 and got[("pick", "backward", "+")] == 2
    assert got[("lift", "backward", "-")] == 0
    two = pd.concat([HAND.assign(seed=0), HAND.iloc[:6].assign(seed=1)], ignore_index=True)
    by_seed = table1_counts(two, by=["seed"])
    assert list(by_seed[["seed", "behaviour"]].itertuples(index=False, name=None)) == [
        (0, "go"),
        (0, "pick"),
        (0, "lift"),
        (1, "go"),
    ]
    assert by_seed["errors"].tolist() == [3, 2, 0, 3]


def test_format_table1_prints_the_paper_beside():
    text = format_table1(table1_counts(HAND))
    assert "242 (forward, -205)" in text and "538 (right, -218)" in text
    assert "62 (backward, +48)" in text
    assert "| 'go' | 6 | 3 (forward, -2) |" in text
    assert "| 'lift' | 2 | 0 |" in text
    assert PAPER_TABLE1["go"] == (242, "forward", "-", 205)
    seeds = table1_counts(pd.concat([HAND.assign(seed=s) for s in (0, 1)]), by=["seed"])
    assert "mean of 2" in format_table1(seeds)


def test_the_most_failing_unit_over_seeds_is_the_largest_mean_count():
    # 'forward -' is the worst unit of two seeds out of three, 'right -' has the largest mean
    rows = []
    for seed, (fwd, right) in enumerate([(10, 0), (10, 0), (0, 100)]):
        row = {"seed": seed, "behaviour": "go", "steps": 1000, "errors": fwd + right}
        row.update({count_column(u, sg): 0 for u in ACTIONS for sg in ("-", "+")})
        row.update({"minus_forward": fwd, "minus_right": right})
        row.update({"plus_backward": fwd + right // 2, "plus_left": right // 2})
        rows.append(row)
    counts = pd.DataFrame(rows)
    worst = mean_worst_unit(counts)
    assert (worst["worst_unit"], worst["worst_sign"]) == ("right", "-")
    assert worst["worst_count"] == pytest.approx(100 / 3)
    assert "| 'go' | 1000 x 3 | 40 (right, -33.3), mean of 3 |" in format_table1(counts)
    none = mean_worst_unit(counts.assign(**{c: 0 for c in counts if c.startswith(("m", "p"))}))
    assert none == {"worst_unit": None, "worst_sign": None, "worst_count": 0}


@pytest.mark.parametrize(
    ("frame", "match"),
    [
        (HAND.assign(behaviour="jump"), "unknown behaviour 'jump'"),
        (HAND.assign(student_action="fly"), "unknown student_action 'fly'"),
        (HAND.drop(columns="teacher_action"), "lacks columns"),
        (HAND.iloc[:0], "no rows"),
    ],
)
def test_table1_refuses_bad_tables(frame, match):
    with pytest.raises(ValueError, match=match):
        table1_counts(frame)


def test_table1_protocol_runs_the_network_batched(net, toy, rng):
    states = states_from_demonstrations(toy[1], 50, rng)
    assert states["behaviour"].value_counts().to_dict() == {w: 50 for w in WORDS}
    out = table1_protocol(net, states)
    assert list(out.columns) == [*states.columns, "student_action"]
    vision = encode_vision(
        states["vision_x"].to_numpy(), states["vision_y"].to_numpy(), states["vision_phi"]
    )
    expected = net.perform(vision, list(states["behaviour"])).action
    np.testing.assert_array_equal(out["student_action"].to_numpy(), expected.astype(str))
    counts = table1_counts(out)
    assert counts["steps"].tolist() == [50, 50, 50]
    assert counts["error_rate"].mean() < 0.5  # the tiny net learnt the toy teacher
    with pytest.raises(ValueError, match="unknown teacher_action"):
        table1_protocol(net, states.assign(teacher_action="jump"))


def test_recognition_tables(net, toy):
    steps = recognition_steps(net, toy[1])
    cols = ["episode", "step", "behaviour", "action", "recognised", "correct", "som_winner"]
    assert list(steps.columns) == [*cols, "d_go", "d_pick", "d_lift"]
    assert len(steps) == len(toy[1])
    nearest = np.asarray(WORDS)[steps[["d_go", "d_pick", "d_lift"]].to_numpy().argmin(axis=1)]
    np.testing.assert_array_equal(steps["recognised"].to_numpy(), nearest)
    np.testing.assert_array_equal(steps["correct"], steps["recognised"] == steps["behaviour"])
    acc = recognition_accuracy(steps)
    assert acc["behaviour"].tolist() == ["go", "pick", "lift", "all"]
    assert acc["accuracy"].iloc[-1] == pytest.approx(steps["correct"].mean())
    conf = confusion(steps)
    assert len(conf) == 9 and conf["count"].sum() == len(steps)
    np.testing.assert_allclose(conf.groupby("behaviour")["fraction"].sum(), 1.0)
    wide = confusion_wide(conf)
    diag = np.diag(wide.to_numpy())
    np.testing.assert_allclose(diag, acc["accuracy"].iloc[:3].to_numpy())


def test_accuracy_by_step_uses_the_position_within_each_behaviour_run():
    steps = pd.DataFrame(
        {
            "episode": [0, 0, 0, 0, 0, 1, 1],
            "step": [0, 1, 2, 3, 4, 0, 1],
            "behaviour": ["go", "go", "pick", "pick", "pick", "go", "go"],
            "correct": [False, True, True, False, True, False, False],
        }
    )
    np.testing.assert_array_equal(behaviour_step(steps), [0, 1, 0, 1, 2, 0, 1])
    shuffled = steps.iloc[[4, 0, 6, 2, 1, 5, 3]]
    np.testing.assert_array_equal(behaviour_step(shuffled), [2, 0, 1, 0, 1, 0, 1])
    out = accuracy_by_step(steps, max_step=1)
    assert out[["behaviour", "step_in_behaviour", "n"]].values.tolist() == [
        ["go", 0, 2],
        ["go", 1, 2],
        ["pick", 0, 1],
        ["pick", 1, 1],
    ]
    assert out["accuracy"].tolist() == [0.0, 0.5, 1.0, 0.0]
    with pytest.raises(ValueError, match="max_step"):
        accuracy_by_step(steps, max_step=-1)


class _FixedModel:
    """A stand-in model: motor output depends on the word only for the first state."""

    def perform(self, vision, words):
        n = len(vision)
        motor = np.zeros((n, 4))
        motor[:, 0] = 1.0
        if words[0] == "lift":
            motor[0] = [0.0, 2.0, 0.0, 0.0]
        return SimpleNamespace(
            motor=motor, action=np.asarray(ACTIONS, dtype=object)[motor.argmax(1)]
        )


def test_word_sensitivity_on_a_known_model():
    out = word_sensitivity(_FixedModel(), np.zeros((3, 96)))
    assert out["action_lift"].tolist() == ["backward", "forward", "forward"]
    assert out["differs"].tolist() == [True, False, False]
    assert out["n_actions"].tolist() == [2, 1, 1]
    # pairs: go-pick 0, go-lift |(1,0)-(0,2)| = sqrt 5, pick-lift sqrt 5
    assert out["motor_distance"].iloc[0] == pytest.approx(2 * np.sqrt(5) / 3)
    assert out["motor_distance"].iloc[1] == 0.0
    with pytest.raises(ValueError, match="unknown word 'jump'"):
        word_sensitivity(_FixedModel(), np.zeros((3, 96)), ["go", "jump"])
    with pytest.raises(ValueError, match="two distinct words"):
        word_sensitivity(_FixedModel(), np.zeros((3, 96)), ["go", "go"])


def test_the_hierarchy_is_word_sensitive_where_the_toy_teacher_is(net):
    # x = 5 near the wall, y = 20: the toy teacher turns left for 'go' and 'pick' and backs
    # off for 'lift'; far from the wall in the centre all three differ less
    vision = encode_vision(np.array([5.0, 5.0]), np.array([20.0, -20.0]), np.array([0.3, 0.3]))
    out = word_sensitivity(net, vision)
    assert out["differs"].all() and (out["motor_distance"] > 0).all()


def test_activation_frames_follow_the_network(net, toy):
    steps = toy[1].iloc[:10]
    frames, shapes = activation_frames(net, steps, "recognition")
    assert list(frames) == ["HM", "SOM", "language"]
    assert frames["HM"].shape == (10, 144) and shapes["SOM"] == (10, 10)
    rec = net.recognise(
        encode_vision(
            steps["vision_x"].to_numpy(), steps["vision_y"].to_numpy(), steps["vision_phi"]
        ),
        list(steps["action"]),
    )
    np.testing.assert_array_equal(frames["SOM"].argmax(axis=1), rec.som_winner)
    perf_frames, perf_shapes = activation_frames(net, steps, "performance")
    assert list(perf_frames) == ["HM step 1", "SOM", "HM step 2", "motor"]
    assert perf_frames["motor"].shape == (10, 4) and perf_shapes["motor"] == (1, 4)
    with pytest.raises(ValueError, match="unknown mode"):
        activation_frames(net, steps, "dream")


def test_experiments_refuse_bad_input(net, toy):
    with pytest.raises(ValueError, match="unknown action 'fly'"):
        recognition_steps(net, toy[1].assign(action="fly"))
    with pytest.raises(ValueError, match="lacks columns"):
        recognition_steps(net, toy[1].drop(columns="episode"))
    with pytest.raises(ValueError, match=r"shape \(n, n_vision\)"):
        word_sensitivity(net, np.zeros(96))
    with pytest.raises(ValueError, match="non-finite"):
        word_sensitivity(net, np.full((2, 96), np.nan))
    with pytest.raises(ValueError, match="n_per_behaviour"):
        states_from_demonstrations(toy[1], 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="lacks columns"):
        format_table1(table1_counts(HAND).drop(columns="minus_forward"))
    with pytest.raises(ValueError, match="unknown recognised 'jump'"):
        confusion(pd.DataFrame({"behaviour": ["go"], "recognised": ["jump"]}))
