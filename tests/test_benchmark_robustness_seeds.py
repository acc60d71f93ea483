"""benchmarks/robustness_seeds.py on hand-built results: the best observer of a condition is the one told its
truth (else the default), it is scored against the default's matched accuracy, and each target counts the seeds
on which it is met; the report's section says which targets no observer met."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
robustness_seeds = pytest.importorskip("robustness_seeds")
report = pytest.importorskip("report")


def measured(goal, relation, confident=0.0):
    return {"goal_accuracy": goal, "relation_accuracy": relation, "strength_accuracy": 1.0,
            "confident_errors": confident}


def robustness_result(matched_goal, noisy_default, noisy_told, physics_default, physics_told):
    """What ``robustness.main`` returns for the default alone: three conditions, two with a told observer."""
    return {"conditions": {"matched": {"default": measured(matched_goal, 0.95)},
                           "noisy agents": {"default": measured(*noisy_default)},
                           "physics": {"default": measured(*physics_default)}},
            "ideal": {"noisy agents": {"ideal observer": measured(*noisy_told)},
                      "physics": {"told the physics": measured(*physics_told)}}}


def by_check(checks):
    return {c["check"]: c for c in checks}


def test_the_told_observer_is_scored_against_the_defaults_matched_accuracy():
    result = robustness_result(0.95, (0.70, 0.70), (0.80, 0.74), (0.80, 0.80), (0.90, 0.80, 0.2))
    told = by_check(robustness_seeds.told_checks(result))
    goal = told["noisy agents: goal accuracy within .10 of matched"]
    assert (goal["observer"], goal["value"], goal["met"]) == ("ideal observer", 0.80, False)  # .80 < .95 - .10
    assert told["physics: goal accuracy within .10 of matched"]["met"]  # .90 >= .85
    assert told["physics: goal accuracy within .10 of matched"]["observer"] == "told the physics"
    assert not told["noisy agents: relation accuracy >= .75"]["met"]  # .74
    assert not told["physics: confident errors <= 5 %"]["met"]  # .2
    matched = told["matched: goal accuracy >= .85"]
    assert (matched["observer"], matched["value"]) == ("default", 0.95)  # no told observer: the default itself


def test_each_target_counts_the_seeds_that_meet_it_and_the_report_names_what_no_observer_met():
    seeds = {}
    for seed, physics_told_goal in (("1", 0.90), ("2", 0.80)):
        result = robustness_result(0.95, (0.70, 0.80), (0.90, 0.80), (0.80, 0.80), (physics_told_goal, 0.80))
        seeds[seed] = {"conditions": {c: m["default"] for c, m in result["conditions"].items()},
                       "told": {c: {"observer": name, **m} for c, d in result["ideal"].items()
                                for name, m in d.items()},
                       "checks": robustness_seeds.robustness.checks(result["conditions"]),
                       "checks_told": robustness_seeds.told_checks(result)}
    targets = {t["check"]: t for t in robustness_seeds.summarise_targets(seeds)}
    physics_goal = targets["physics: goal accuracy within .10 of matched"]
    assert (physics_goal["default_met"], physics_goal["told_met"]) == (0, 1)
    assert physics_goal["told_values"] == [0.90, 0.80]
    noisy_goal = targets["noisy agents: goal accuracy within .10 of matched"]
    assert (noisy_goal["default_met"], noisy_goal["told_met"]) == (0, 2)
    text = "\n".join(report.section_robustness_seeds(
        {"seeds": seeds, "targets": list(targets.values()), "n": 3, "seed_list": [1, 2], "machine": "m",
         "command": "c"}))
    assert "| physics: goal accuracy within .10 of matched | 0 of 2 | 0.800, 0.800 | told the physics | 1 of 2 |" in text
    assert ("Missed on some seed by the observer told the truth, so by any observer there: physics: goal accuracy "
            "within .10 of matched.") in text
    assert "without a told observer" not in text  # the matched targets are met on both seeds
    assert "| 2 | physics | 0.80 | 0.80 |" in text
    assert "| physics | 0.80 | 0.85 | 0.80 | 0.80 | 1.00 | 1.00 |" in text  # pooled: the told goal (.90 + .80) / 2
    assert "| matched | 0.95 | — |" in text


def test_the_bar_drawn_for_each_condition_is_the_issues():
    seed = {"conditions": {"matched": measured(0.93, 0.95)}}
    assert robustness_seeds.bar(seed, "matched", "goal_accuracy") == 0.85
    assert robustness_seeds.bar(seed, "matched", "relation_accuracy") == 0.90
    assert robustness_seeds.bar(seed, "physics", "goal_accuracy") == pytest.approx(0.83)
    assert robustness_seeds.bar(seed, "physics", "relation_accuracy") == 0.75


def test_a_target_missed_where_no_observer_is_told_is_not_called_out_of_reach():
    result = robustness_result(0.80, (0.75, 0.80), (0.75, 0.80), (0.80, 0.80), (0.80, 0.80))
    seed = {"conditions": {c: m["default"] for c, m in result["conditions"].items()},
            "told": {c: {"observer": name, **m} for c, d in result["ideal"].items() for name, m in d.items()},
            "checks": robustness_seeds.robustness.checks(result["conditions"]),
            "checks_told": robustness_seeds.told_checks(result)}
    seeds = {"1": seed}
    text = "\n".join(report.section_robustness_seeds(
        {"seeds": seeds, "targets": robustness_seeds.summarise_targets(seeds), "n": 3, "seed_list": [1],
         "machine": "m", "command": "c"}))
    assert ("Missed on some seed by the default, in a condition without a told observer (what another observer "
            "could reach there is not measured): matched: goal accuracy >= .85.") in text
    assert "so by any observer there" not in text
