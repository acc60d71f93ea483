"""Online pruning: the table entries alive hypotheses read (against brute force), partial tables leave the
alive hypotheses' likelihood unchanged, completion is bit-identical to the offline tables, and bad margins."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.cli import main
from flatland_ppl.errors import SettingsError
from flatland_ppl.gspi.contraction import step_log_likelihoods
from flatland_ppl.gspi.online import (
    SMCSettings,
    complete_tables,
    needed_entries,
    offline_exact,
    run_online,
    stimulus_frames,
)
from flatland_ppl.gspi.tables import (
    TableSettings,
    _step_tables,
    complete_step_tables,
    compute_tables,
    objective_indices,
    objective_lists,
)
from flatland_ppl.results.summary import summarise
from flatland_ppl.settings import Execution, Observer, SearchBudget

ALPHAS = (-1.0, 0.0, 1.0)
BUDGET = SearchBudget(simulations=6, depth=2)
SETTINGS = TableSettings(budget=BUDGET)
ONE_WORKER = Execution(workers=1, progress=False)


@pytest.fixture(scope="module")
def stim(tiny_stimulus):
    return tiny_stimulus


@pytest.fixture(scope="module")
def stim_path(tiny_stimulus_path):
    return tiny_stimulus_path


def _reads(h, own, helped, hindered, own_weight):
    """Brute force: the (agent, strength, objective) queries, strength pair and plan-value goals one hypothesis
    H = (g_i, f_i, k_i, g_j, f_j, k_j) reads in the contraction (gspi.agent_action_probs)."""
    gi, fi, ki, gj, fj, kj = h
    queries, goals = set(), set()
    for agent, (g, f, k, g_other) in enumerate(((gi, fi, ki, gj), (gj, fj, kj, gi))):
        alpha = ALPHAS[k]
        weight = 1.0 if alpha == 0 else own_weight
        if weight > 0:
            queries.add((agent, f, own[agent][g]))
        if alpha > 0:
            queries.add((agent, f, helped[agent][g_other]))
        if alpha < 0:
            queries.add((agent, f, hindered[agent][g_other]))
        if alpha != 0 and weight > 0:
            goals.add((agent, "own", g))
            goals.add((agent, "other", g_other))
    return queries, (fi, fj), goals


@pytest.mark.parametrize("own_weight", [0.0, 0.5])
def test_needed_entries_are_exactly_what_the_alive_hypotheses_read(stim, own_weight):
    own, helped, hindered = objective_indices(stim.scene, objective_lists(stim.scene))
    n_obj = max(len(o) for o in objective_lists(stim.scene))
    G = own.shape[1]
    rng = np.random.default_rng(3)
    alive = rng.random((G, 3, 3, G, 3, 3)) < 0.002
    needed = needed_entries(alive, own, helped, hindered, ALPHAS, own_weight, n_obj)
    queries, pairs, goals = set(), set(), set()
    for h in map(tuple, np.argwhere(alive)):
        q, p, g = _reads(h, own, helped, hindered, own_weight)
        queries |= q
        pairs.add(p)
        goals |= g
    assert {tuple(x) for x in np.argwhere(needed.entries)} == queries
    assert {tuple(x) for x in np.argwhere(needed.pairs)} == pairs
    assert {(a, "own", g) for a, g in np.argwhere(needed.own_goals)} | {
        (a, "other", g) for a, g in np.argwhere(needed.other_goals)} == goals
    assert 0 < needed.fraction() < 1


@pytest.mark.parametrize("own_weight", [0.0, 0.5])
def test_partial_tables_leave_the_alive_hypotheses_likelihood_unchanged(stim, own_weight):
    """Entries nobody alive reads are filled (distance inf, values 0): log L_t of every alive H is unchanged."""
    own, helped, hindered = objective_indices(stim.scene, objective_lists(stim.scene))
    n_obj = max(len(o) for o in objective_lists(stim.scene))
    G = own.shape[1]
    alive = np.zeros((G, 3, 3, G, 3, 3), bool)
    rng = np.random.default_rng(5)
    alive[tuple(rng.integers(0, [G, 3, 3, G, 3, 3], size=(40, 6)).T)] = True
    needed = needed_entries(alive, own, helped, hindered, ALPHAS, own_weight, n_obj)
    policy = Observer(own_weight_when_social=own_weight)

    def ll(r):
        tables = {"distance": r[1][None], "action_values": r[2][:, None], "delta_own": r[3][:, None],
                  "delta_other": r[4][:, None], "own_objective": jnp.asarray(own), "help_objective": jnp.asarray(helped),
                  "hinder_objective": jnp.asarray(hindered)}
        return np.asarray(step_log_likelihoods(tables, ALPHAS, policy)[0])

    full, part = _step_tables((stim, 2, SETTINGS)), _step_tables((stim, 2, SETTINGS, needed))
    np.testing.assert_array_equal(ll(part)[alive], ll(full)[alive])
    assert np.isfinite(ll(full)).all()
    rest = _step_tables((stim, 2, SETTINGS, needed.complement()))
    completed = complete_step_tables(part, rest)
    for k in range(1, 5):
        np.testing.assert_array_equal(completed[k], full[k])
    with pytest.raises(ValueError, match="do not complete"):
        complete_step_tables(part, part)


def test_online_pruning_skips_queries_and_completes_to_the_offline_tables(stim):
    """A small margin prunes within 6 steps; completing gives the offline tables bit for bit, and the offline
    answer from them is the exact one."""
    run = dict(rng_key=jax.random.PRNGKey(0), budget=BUDGET, execution=ONE_WORKER)
    pruned = run_online(stim.scene, stim.params, stimulus_frames(stim),
                        settings=SMCSettings(particles=2000, prune_margin=3.0), **run)
    assert pruned.query_fraction[0] == 1.0 and pruned.query_fraction[-1] < 0.5
    assert not pruned.complete and pruned.alive_fraction[-1] < pruned.alive_fraction[0]
    completed = complete_tables(pruned)
    assert completed.complete
    offline = compute_tables(stim, SETTINGS, ONE_WORKER)
    for field in ("distance", "action_values", "delta_own", "delta_other", "steps"):
        np.testing.assert_array_equal(getattr(completed.tables, field), getattr(offline, field))
    unpruned = run_online(stim.scene, stim.params, stimulus_frames(stim),
                          settings=SMCSettings(particles=2000, prune_margin=None), **run)
    assert unpruned.complete and (unpruned.query_fraction == 1).all()
    (a, ev_a), (b, ev_b) = offline_exact(pruned), offline_exact(unpruned)
    a, b = summarise(a), summarise(b)
    np.testing.assert_array_equal(a.timeline_probs, b.timeline_probs)
    np.testing.assert_array_equal(ev_a, ev_b)


def test_bad_prune_margins(stim_path, tmp_path, capsys):
    with pytest.raises(SettingsError, match="prune_margin must be > 0 nats"):
        SMCSettings(prune_margin=0.0)
    path = stim_path
    for bad in ("0", "-3", "lots"):
        with pytest.raises(SystemExit) as err:
            main(["infer", str(path), "--method", "smc", "--out", str(tmp_path / "o"), "--prune-margin", bad])
        assert err.value.code == 2
        assert "expected a number of nats > 0 or 'none'" in capsys.readouterr().err


def test_cli_prune_margin_changes_what_is_computed_online_not_the_exact_answer(stim_path, tmp_path, capsys):
    import json

    path = stim_path
    runs = {}
    for margin in ("3", "none"):
        out = tmp_path / f"smc_{margin}"
        assert main(["infer", str(path), "--method", "smc", "--out", str(out), "--particles", "500",
                     "--simulations", "6", "--depth", "2", "--workers", "1", "--prune-margin", margin]) == 0
        assert "of the planner queries computed online" in capsys.readouterr().out
        runs[margin] = json.loads((out / "summary.json").read_text())
        assert (out / "smc_diagnostics.png").stat().st_size > 0
    assert runs["3"]["smc"]["online_query_fraction"] < 1.0 == runs["none"]["smc"]["online_query_fraction"]
    assert runs["3"]["smc"]["prune_margin"] == 3.0 and runs["none"]["smc"]["prune_margin"] is None
    assert runs["3"]["offline"]["log_evidence"] == runs["none"]["offline"]["log_evidence"]


def test_prune_keeps_what_is_within_the_margin_and_never_revives():
    from flatland_ppl.gspi.online import DEAD_PENALTY, masked_step_log_likelihood, prune

    target = np.array([0.0, -5.0, -31.0, -29.0])
    alive = prune(np.array([True, True, True, False]), target, 30.0)
    np.testing.assert_array_equal(alive, [True, True, False, False])  # -29 was dead already
    ll = np.array([-1.0, -2.0, 5.0, 7.0])
    masked = np.asarray(masked_step_log_likelihood(jnp.asarray(ll), jnp.asarray(alive)))
    np.testing.assert_array_equal(masked, [-1.0, -2.0, -1.0 - DEAD_PENALTY, -1.0 - DEAD_PENALTY])
