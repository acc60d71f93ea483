"""The experiment's design: balanced lists (every stimulus equally often, never twice in a list), subject plans
reproducible from the seed, and the one-line refusals of impossible designs."""

from collections import Counter

import pytest

from flatland_ppl.errors import UsageError
from flatland_ppl.experiment.design import balanced_lists, subject_plan, subject_seed


@pytest.mark.parametrize("n, per", [(30, 6), (20, 6), (7, 3), (5, 2), (6, 6), (12, 5)])
def test_lists_are_balanced_and_hold_distinct_stimuli(n, per):
    names = [f"s{i:02d}" for i in range(n)]
    lists = balanced_lists(names, per, seed=3)
    counts = Counter(name for chosen in lists for name in chosen)
    assert set(counts) == set(names) and len(set(counts.values())) == 1  # each stimulus equally often
    assert all(len(chosen) == per == len(set(chosen)) for chosen in lists)
    assert len(lists) * per == n * counts[names[0]]


def test_the_paper_design_deals_30_stimuli_into_5_lists_of_6():
    lists = balanced_lists([f"s{i}" for i in range(30)], 6, seed=0)
    assert len(lists) == 5 and sorted(sum(lists, [])) == sorted(f"s{i}" for i in range(30))


def test_lists_and_plans_are_reproducible_from_the_seed():
    names = [f"s{i}" for i in range(10)]
    assert balanced_lists(names, 4, seed=1) == balanced_lists(names, 4, seed=1) != balanced_lists(names, 4, seed=2)
    seed = subject_seed(0, "p01")
    assert seed == subject_seed(0, "p01") != subject_seed(0, "p02") and 0 <= seed < 2**31
    plan = subject_plan(names[:6], seed=seed, attention_checks=2)
    assert plan == subject_plan(names[:6], seed=seed, attention_checks=2)
    assert sorted(plan["order"]) == sorted(names[:6])
    assert len(plan["attention_after"]) == 2 and 0 not in plan["attention_after"]
    assert all(t in ("red", "green", "blue", "yellow") for t in plan["attention_targets"])


def test_impossible_designs_are_refused():
    with pytest.raises(UsageError, match="3 test stimuli cannot fill a list of 4"):
        balanced_lists(["a", "b", "c"], 4, seed=0)
    with pytest.raises(UsageError, match="need 1009 lists to balance"):
        balanced_lists([f"s{i}" for i in range(1009)], 2, seed=0)
