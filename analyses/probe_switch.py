"""The F6 switch: stimulating SOM units vs HM units, switching behaviour, open and closed loop.

The paper likens the SOM area to F6, which "rather acts as a switch, facilitating or
suppressing the effects of F5 unit activations but it is itself unable to evoke reliable
and fast motor responses", and calls it "the channel through which a verbal command must
pass in order to reach the motor related HM units". Here the SOM units of one word (those
that win during that word's execution trials and never during another's) are excited
during the trials of another behaviour (their distances lowered by a dose counted in
*switch margins*: the median distance the set's best unit lacks to the winner in 'pick'
trials, so that at dose 1 half of those states could switch), and compared with
stimulating as many HM units most active in that word's trials (at step 1 and at step 2)
and with size-matched random SOM units. HM units receive current injected into their net
input, before the transfer function, at step 1, at step 2 or at both steps. The switch rate
is the fraction of states whose two instructions disagree in which the action becomes the
stimulated word's action. Every single unit is also stimulated alone in the resting network
(a microstimulation map), and 'pick' and 'go' episodes run in the PyBullet arena with the
'go' SOM units stimulated.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mirror_analysis.model.encoding import WORDS, encode_vision
from mirror_analysis.model.perturb import Perturbed
from mirror_analysis.plots.intervals import interval_note
from mirror_analysis.plots.stimulation import (
    plot_closed_loop_paths,
    plot_survey_maps,
    plot_switch_curves,
)
from mirror_analysis.probing.stimulation import (
    action_criterion,
    check_doses,
    dose_response,
    electrode_survey,
    exclusive_winners,
    performance_context,
    preferring_units,
    resting_context,
    stimulation,
    switch_margin,
    winner_margin,
)

from . import registry
from .closed_loop import max_steps, rollout
from .entry import entry_points
from .probing import cached_together, probe_config, recording
from .report import Report
from .stimulation_tables import RATE, effect
from .subjects import Subject
from .table1 import summarise_over_seeds
from .wording import over_seeds

#: This experiment's place in the report (:func:`analyses.sections.declared_sections`).
SECTION = ("probing", 50)

NAME = "probe_switch"
TITLE = "The F6 switch: SOM vs HM stimulation, in open and closed loop"
#: Size-matched random SOM sets per (trials, word) pair.
REPEATS = 3
#: The pair the paper's example names: 'go' SOM units stimulated during 'pick'.
PRIMARY = ("pick", "go")
CRITERION_QUANTILE = 0.05
#: Where the HM word units receive current: step 1, step 2, both steps (tonic).
HM_SITES = ("HM.r1", "HM.r2", "HM.both")
FRAMES = ("sets", "curves", "survey", "episodes", "trajectories")


def _vision(net, rows: pd.DataFrame) -> np.ndarray:
    return encode_vision(
        rows["vision_x"].to_numpy(float),
        rows["vision_y"].to_numpy(float),
        rows["vision_phi"].to_numpy(float),
        net.config.codes,
    )


def switch_sets(
    net, trials: pd.DataFrame, winners: np.ndarray, r2: np.ndarray, rng: np.random.Generator
) -> pd.DataFrame:
    """Per word: its SOM units, as many HM units most active in its trials, random SOM sets.

    ``winners`` and ``r2`` are the SOM winner and the step-2 HM activation of every trial
    state in execution (performed with its own instruction). Also, per pair of trial
    behaviour ``b`` and word ``w``, the SOM units the instruction ``w`` *recruits* in
    ``b``'s trial states (they win there with ``w`` but never with ``b``): kind
    ``'recruited'``, ``trials = b`` (the other kinds have ``trials = 'any'``).
    """
    behaviour = trials["behaviour"].to_numpy(object)
    vision = _vision(net, trials)
    rows = []
    for word in WORDS:
        som = exclusive_winners(winners, behaviour, word)
        if som.size == 0:
            continue
        hm = preferring_units(r2, behaviour, word, min(som.size, net.layout.n_hidden))
        rows += [("any", word, "SOM", "word", 0, u) for u in som]
        rows += [("any", word, "HM", "word", 0, u) for u in hm]
        others = np.setdiff1d(np.arange(net.som.n_units), som)
        for r in range(REPEATS):
            pick = np.sort(rng.choice(others, size=min(som.size, others.size), replace=False))
            rows += [("any", word, "SOM", "random", r, u) for u in pick]
        for b in WORDS:
            mine = behaviour == b
            if b == word or not mine.any():
                continue
            recruited = np.setdiff1d(net.perform(vision[mine], word).som_winner, winners[mine])
            rows += [(b, word, "SOM", "recruited", 0, u) for u in recruited]
    return pd.DataFrame(rows, columns=["trials", "word", "area", "kind", "repeat", "unit"])


class EitherEnd:
    """End rule of a closed-loop episode: docked, 'go''s end condition, or the time limit.

    Used for every condition alike, so a stimulated 'pick' episode can show 'go' (which
    loses sight of the target) instead of being cut off when the target leaves the view.
    """

    def __init__(self, teacher) -> None:
        self.teacher = teacher
        self.config = teacher.config

    def end_status(self, behaviour: str, state, step: int) -> str | None:
        if self.teacher.docked(state):
            return "docked"
        if self.teacher.end_status("go", state, step) == "done":
            return "go_end"
        return "timeout" if step >= max_steps(self.teacher, behaviour) else None


def closed_loop(
    subject: Subject, som_units: np.ndarray, dose: float
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """'pick' and 'go' episodes from the same starts, with and without ``som_units`` excited."""
    from sim_bullet import BulletEmbodiment

    net, teacher = subject.network, subject.teacher
    rule = EitherEnd(teacher)
    models = {False: net, True: Perturbed(net, stimulation("SOM.distance", som_units, dose))}
    rng = subject.rng("probe-switch-closed-loop")
    episodes, paths = [], []
    with BulletEmbodiment() as body:
        for behaviour in ("pick", "go"):
            body.set_behaviour(behaviour)
            for episode in range(probe_config(subject).closed_loop_episodes):
                start = teacher.sample_start_state(behaviour, rng)
                for stimulated, model in models.items():

                    def policy(b, m=model, beh=behaviour) -> str:
                        return m.act(*b.vision_frame(), beh)

                    path, status = rollout(body, rule, behaviour, start, policy)
                    lost = any(not teacher.target_visible(_state(p)) for p in path[1:])
                    episodes.append(
                        (subject.seed, behaviour, episode, stimulated, status, len(path) - 1, lost)
                    )
                    paths.extend((subject.seed, behaviour, episode, stimulated, *p) for p in path)
    ep = pd.DataFrame(
        episodes,
        columns=["seed", "behaviour", "episode", "stimulated", "status", "steps", "lost_target"],
    )
    tr = pd.DataFrame(
        paths,
        columns=["seed", "behaviour", "episode", "stimulated", "step", "x", "y", "phi", "action"],
    )
    return ep, tr


def _state(p: tuple):
    from sim_bullet.vocabulary import State

    return State(p[1], p[2], p[3])


def open_loop_frames(
    net,
    trials: pd.DataFrame,
    winners: np.ndarray,
    r2: np.ndarray,
    doses: tuple[float, ...],
    *,
    rng: np.random.Generator,
    seed: int,
) -> dict[str, pd.DataFrame]:
    """The unit sets, the switch curves and the resting-network survey of one network.

    ``trials`` are the trial states (demonstration columns), ``winners`` and ``r2`` their
    execution SOM winners and step-2 HM activations (as recorded).
    """
    doses = check_doses(doses)
    sets = switch_sets(net, trials, winners, r2, rng)
    vision = _vision(net, trials)
    behaviour = trials["behaviour"].to_numpy(object)
    contexts = {
        b: performance_context(net, vision[behaviour == b], b, b)
        for b in WORDS
        if np.any(behaviour == b)
    }
    all_trials = performance_context(net, vision, list(behaviour), "trials")
    criterion = action_criterion(all_trials, CRITERION_QUANTILE)
    rest = resting_context(net)
    units = {
        key: g["unit"].to_numpy(np.int64)
        for key, g in sets.groupby(["trials", "word", "area", "kind", "repeat"], sort=False)
    }
    primary = units.get(("any", PRIMARY[1], "SOM", "word", 0))
    if primary is None or PRIMARY[0] not in contexts:
        raise ValueError(
            f"seed {seed}: no '{PRIMARY[1]}' SOM units or no '{PRIMARY[0]}' trials; the "
            "switch cannot be tested"
        )
    margin = switch_margin(contexts[PRIMARY[0]], primary)
    som_doses = doses * margin
    parts, labels = [], []
    for word in WORDS:
        for b in [*contexts, "rest"]:
            if b == word:
                continue
            ctx = rest if b == "rest" else contexts[b]
            target = None if b == "rest" else net.perform(vision[behaviour == b], word).action
            pair = f"rest, '{word}' units" if b == "rest" else f"'{b}' trials, '{word}' units"
            for (trials_of, w, area, kind, repeat), us in units.items():
                if w != word or trials_of not in ("any", b):
                    continue
                for site in ("SOM.distance",) if area == "SOM" else HM_SITES:
                    d = som_doses if area == "SOM" else doses
                    label = f"{area} {kind} units" + ("" if area == "SOM" else f" @ {site}")
                    parts.append(
                        dose_response(net, ctx, us, d, site, target=target, criterion=criterion)
                    )
                    labels.append((pair, b, word, label, area, kind, repeat))
    front = pd.DataFrame(
        np.repeat(np.array(labels, dtype=object), doses.size, axis=0),
        columns=["pair", "trials", "word", "stimulated", "area", "kind", "repeat"],
    ).astype({"repeat": np.int64})
    curves = pd.concat([front, pd.concat(parts, ignore_index=True)], axis=1)
    curves["dose_rel"] = np.tile(doses, len(parts))
    curves["switch_margin"] = margin
    curves["winner_margin"] = winner_margin(all_trials)
    curves["criterion"] = criterion
    curves["rest_action"] = str(rest.base.action[0])
    survey = pd.concat(
        [
            electrode_survey(net, rest, site, d).assign(dose_rel=doses.repeat(size))
            for site, d, size in (
                ("HM.r2", doses, net.layout.n_hidden),
                ("HM.r1", doses, net.layout.n_hidden),
                ("HM.both", doses, net.layout.n_hidden),
                ("SOM.distance", som_doses, net.som.n_units),
            )
        ],
        ignore_index=True,
    )
    survey["taken"] = survey["max_motor"] >= criterion
    out = {"sets": sets, "curves": curves, "survey": survey}
    for frame in out.values():
        frame.insert(0, "seed", seed)
    return out


def compute(subject: Subject) -> dict[str, pd.DataFrame]:
    """:func:`open_loop_frames` of the subject's recording, then the closed loop."""
    cfg, net, rec = probe_config(subject), subject.network, recording(subject)
    out = open_loop_frames(
        net,
        rec.trials,
        rec.arrays[("execution", "SOM.winner")][:, 0].astype(np.int64),
        rec.arrays[("execution", "HM.r2")],
        cfg.doses,
        rng=subject.rng("probe-switch"),
        seed=subject.seed,
    )
    sets = out["sets"]
    primary = sets[
        (sets["trials"] == "any")
        & (sets["word"] == PRIMARY[1])
        & (sets["area"] == "SOM")
        & (sets["kind"] == "word")
    ]["unit"].to_numpy(np.int64)
    dose = float(out["curves"]["switch_margin"].iloc[0] * max(cfg.doses))
    episodes, trajectories = closed_loop(subject, primary, dose)
    episodes["dose"] = dose
    return {**out, "episodes": episodes, "trajectories": trajectories}


def per_seed(subject: Subject) -> dict[str, pd.DataFrame]:
    return cached_together(subject, NAME, FRAMES, lambda: compute(subject))


# -- the section -----------------------------------------------------------------------------
def seed_means(curves: pd.DataFrame) -> pd.DataFrame:
    """Means over repeats: one row per seed, pair, stimulated set and dose."""
    keys = ["seed", "pair", "trials", "word", "stimulated", "dose_rel"]
    cols = ["target_rate", "action_change", "winner_change", "motor_change", "action_taken"]
    return curves.groupby(keys, sort=False, observed=True)[cols].mean().reset_index()


def claim_values(means: pd.DataFrame, survey: pd.DataFrame, episodes: pd.DataFrame) -> pd.DataFrame:
    """The per-seed values of this section's registry entries (long form ``claim, seed,
    value``), at the top dose:

    - ``f6_switch_word``: the rate at which the 'go' SOM word units, excited during 'pick'
      trial states, switch the action to the 'go' instruction's (states where the two
      instructions disagree);
    - ``f6_switch_closed_loop``: the rate of 'pick' episodes ending at 'go''s end condition
      with those units excited minus without;
    - ``f6_no_fast_response``: the fraction of single SOM units that change the resting
      action when excited alone.
    """
    top = float(means["dose_rel"].max())
    seeds = sorted(int(s) for s in means["seed"].unique())
    trials, word = PRIMARY
    pair = f"'{trials}' trials, '{word}' units"
    switch = (
        means[
            (means["pair"] == pair)
            & (means["stimulated"] == "SOM word units")
            & np.isclose(means["dose_rel"], top)
        ]
        .set_index("seed")["target_rate"]
        .reindex(seeds)
    )
    ep = episodes[episodes["behaviour"] == trials]
    rate = (
        ep.assign(go=ep["status"] == "go_end")
        .pivot_table(index="seed", columns="stimulated", values="go", aggfunc="mean")
        .reindex(seeds)
    )
    nan = pd.Series(np.nan, index=rate.index)
    loop = rate.get(True, nan) - rate.get(False, nan)
    som = survey[(survey["site"] == "SOM.distance") & np.isclose(survey["dose_rel"], top)]
    frac = som.groupby("seed")["action_change"].mean().reindex(seeds)
    out = {"f6_switch_word": switch, "f6_switch_closed_loop": loop, "f6_no_fast_response": frac}
    rows = [
        {"claim": key, "seed": seed, "value": float(out[key].get(seed, np.nan))}
        for key in registry.section_keys(NAME)
        for seed in seeds
    ]
    return pd.DataFrame(rows, columns=["claim", "seed", "value"])


def interpretation(means: pd.DataFrame, survey: pd.DataFrame, episodes: pd.DataFrame) -> str:
    top = float(means["dose_rel"].max())
    trials, word = PRIMARY
    pair = f"'{trials}' trials, '{word}' units"
    at = means[(means["pair"] == pair) & np.isclose(means["dose_rel"], top)]

    def rate(stimulated: str) -> str:
        return effect(at.loc[at["stimulated"] == stimulated, "target_rate"])

    first = (
        f"Rates: {over_seeds(means['seed'].nunique())}. Exciting the '{word}' SOM units by "
        f"{top:g} switch margins during '{trials}' switches the action to the '{word}' "
        f"instruction's in {rate('SOM word units')} of the states where the two instructions "
        f"disagree, and exciting the SOM units that '{word}' recruits there in "
        f"{rate('SOM recruited units')} (random SOM units: {rate('SOM random units')}). "
        f"Current ({top:g}) into as many '{word}'-preferring HM units switches "
        f"{rate('HM word units @ HM.r1')} of those states at step 1, "
        f"{rate('HM word units @ HM.r2')} at step 2 and {rate('HM word units @ HM.both')} at "
        "both steps."
    )
    sv = survey[np.isclose(survey["dose_rel"], top)]
    frac = sv.groupby(["site", "seed"])["action_change"].mean()

    def single(site: str) -> str:
        return effect(frac.get(site, pd.Series(dtype=float)))

    second = (
        f"In the resting network at the top dose, {single('SOM.distance')} of the SOM units "
        f"change the action when excited alone, and {single('HM.r2')} of the HM units "
        f"receiving current alone (step 2), {single('HM.r1')} (step 1) and "
        f"{single('HM.both')} (both steps); the F6 claims are tested in the claims table."
    )
    ep = episodes[episodes["behaviour"] == trials]
    per_seed = (
        ep.assign(go=ep["status"] == "go_end", docked=ep["status"] == "docked")
        .groupby(["stimulated", "seed"])[["go", "docked"]]
        .mean()
    )

    def ends(stimulated: bool, what: str) -> str:
        return effect(per_seed.loc[stimulated, what] if stimulated in per_seed.index else [])

    third = (
        f"In the arena, '{trials}' episodes end at '{word}''s end condition in "
        f"{ends(True, 'go')} with stimulation against {ends(False, 'go')} without (the "
        "difference is tested in the claims table as f6_switch_closed_loop), and dock in "
        f"{ends(True, 'docked')} against {ends(False, 'docked')}."
    )
    return " ".join([first, second, third])


def section(report: Report, frames: dict[str, pd.DataFrame]) -> dict[str, object]:
    curves, survey = frames[f"{NAME}_curves"], frames[f"{NAME}_survey"]
    episodes, paths = frames[f"{NAME}_episodes"], frames[f"{NAME}_trajectories"]
    means = seed_means(curves)
    top = float(means["dose_rel"].max())
    switch = means[means["trials"] != "rest"]
    at_top = switch[np.isclose(switch["dose_rel"], top)]
    table = summarise_over_seeds(at_top, "target_rate", ["pair", "stimulated"], bounds=RATE)
    margins = curves.drop_duplicates("seed")[
        ["seed", "switch_margin", "winner_margin", "criterion", "rest_action"]
    ]
    sv = survey[np.isclose(survey["dose_rel"], top)]
    survey_table = summarise_over_seeds(sv, "action_change", ["site"], bounds=RATE)
    outcome = (
        episodes.groupby(["seed", "behaviour", "stimulated"])["status"]
        .value_counts(normalize=True)
        .rename("rate")
        .reset_index()
    )
    outcome_table = (
        outcome.groupby(["behaviour", "stimulated", "status"])["rate"]
        .sum()
        .div(episodes["seed"].nunique())
        .rename("mean_rate")
        .reset_index()
    )
    first_seed = int(paths["seed"].min())
    values = claim_values(means, survey, episodes)
    fig_switch = plot_switch_curves(switch)
    shapes = {site: _sheet(survey, site) for site in ("HM.r2", "HM.both", "SOM.distance")}
    fig_survey = plot_survey_maps(survey[survey["seed"] == first_seed], shapes, dose="dose_rel")
    fig_paths = plot_closed_loop_paths(paths[paths["seed"] == first_seed])
    body = "\n\n".join(
        [
            (__doc__ or "").split("\n\n", 1)[1].strip(),
            "Dose units per seed: the switch margin (SOM dose 1) next to the ordinary "
            "winner margin (median distance from the winner to the runner-up), and the "
            "action criterion (5th percentile of the largest motor activation in normal "
            "performance):",
            report.table("probe_switch_margins", margins),
            report.figure(
                "probe_switch_curves",
                fig_switch,
                "Switch rate against dose, one panel per pair of trial behaviour and "
                "stimulated word: among the trial states whose two instructions (the trial's "
                "behaviour and the stimulated word) give different actions, the share whose "
                "action becomes the stimulated word's. SOM sets: the word's units (they win "
                "in its execution trials and in no other's), the units the word recruits in "
                "these trials (they win there with the word's instruction, never with the "
                "trial's) and size-matched random SOM units, dosed in switch margins (their "
                "distances lowered; see the text above). HM sets: as many HM units most "
                "active in the word's trials, dosed as current into their net input at step "
                "1, step 2 or both ("
                + interval_note(
                    curves["seed"].nunique(),
                    "lines: mean over seeds; bands: 95 % interval over seeds on the logit "
                    "scale of [0, 1]",
                )
                + ")",
            ),
            report.table("probe_switch_top_dose", table),
            report.figure(
                "probe_switch_survey",
                fig_survey,
                f"Single-unit stimulation of the resting network (zero vision and language; "
                f"seed {first_seed}): on each sheet, the smallest dose at which the unit "
                "stimulated alone changes the action (colour; HM: current into its net input "
                "at step 2 only and at both steps; SOM: its distance lowered by that many "
                "switch margins); white: no change up to the largest dose.",
            ),
            report.table("probe_switch_survey", survey_table),
            report.figure(
                "probe_switch_closed_loop",
                fig_paths,
                f"Closed-loop trajectories in the PyBullet arena (seed {first_seed}): 'pick' "
                "and 'go' episodes (columns) from the same starts without (top) and with "
                f"(bottom) the '{PRIMARY[1]}' SOM units excited by the top dose throughout; "
                "each start has its own colour in both rows (dot: start; open square: end). "
                "An episode ends when the robot docks, at 'go''s end condition or at the "
                "time limit. Axes as in the arena figures: x, the distance from the front "
                "wall (top), downward; y across; 1 unit = 3 cm.",
            ),
            report.table("probe_switch_closed_loop", outcome_table),
            interpretation(means, survey, episodes),
        ]
    )
    report.section(NAME, TITLE, body)
    return {
        f"claim_values_{NAME}": registry.section_values(NAME, values),
        "probe_switch_top_dose": table.to_dict(orient="records"),
        "probe_switch_closed_loop": outcome_table.to_dict(orient="records"),
    }


def _sheet(survey: pd.DataFrame, site: str) -> tuple[int, int]:
    rows = survey[survey["site"] == site]
    return int(rows["row"].max()) + 1, int(rows["col"].max()) + 1


run, main = entry_points(NAME)


if __name__ == "__main__":
    raise SystemExit(main())
