"""Human responses: the CSV format and its errors, judgements by hand, correlations, simulated observers."""

import re

import numpy as np
import pytest

from flatland_ppl.errors import SettingsError
from flatland_ppl.evaluation.humans import (
    HumanDataError,
    human_judgements,
    inter_subject_correlations,
    load_human_csv,
    model_human_correlations,
    observer_judgement,
    response_contradiction,
    simulate_observers,
    spearman_brown,
    write_human_csv,
)
from flatland_ppl.evaluation.targets import Judgement
from flatland_ppl.vocabulary import COMPARISONS, GENERIC_LABELS, RELATIONS

HEADER = "stimulus,subject,agent,goals,relationship,strength"

TINY = """\
# a comment line, then a blank line

strength,agent,stimulus,subject,goals,relationship,note
1,0,stim_A,p1,ball → blue;help,friendly,first
-1,1,stim_A,p1,self → red,friendly,
0,0,stim_A,p2,help,Friendly,
0,1,stim_A,p2,self -> red,friendly,
  # an indented comment
-1,0,stim_B,p1,hinder,adversarial,
+1,1,stim_B,p1,approach other,adversarial,
"""


def _write(tmp_path, text, name="responses.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _label(name):
    return GENERIC_LABELS.index(name)


def random_judgements(rng, n):
    return {f"stim_{i:05d}": Judgement(rng.dirichlet(np.ones(12) * 0.5, size=2), rng.dirichlet(np.ones(3)),
                                       rng.dirichlet(np.ones(3))) for i in range(n)}


def test_judgements_by_hand(tmp_path):
    responses = load_human_csv(_write(tmp_path, TINY))
    assert responses.stimuli == ("stim_A", "stim_B") and responses.subjects == ("p1", "p2")
    assert not responses.synthetic
    assert [r.lines for r in responses.responses] == [(4, 5), (6, 7), (9, 10)]
    j = human_judgements(responses)
    a, b = j["stim_A"], j["stim_B"]
    want = np.zeros((2, 12))
    want[0, _label("ball → blue")] = 0.5 / 2  # p1 names two labels: 1/2 each, over 2 subjects
    want[0, _label("help")] = (0.5 + 1) / 2
    want[1, _label("self → red")] = 1.0  # "->" is "→"
    np.testing.assert_allclose(a.goal_probs, want)
    np.testing.assert_allclose(a.relationship_probs, np.eye(3)[RELATIONS.index("friendly")])
    np.testing.assert_allclose(a.comparison_probs, [0.5, 0.5, 0.0])  # stronger, same, weaker
    assert b.goal_probs[0, _label("hinder")] == 1 and b.goal_probs[1, _label("approach other")] == 1
    np.testing.assert_allclose(b.goal_probs.sum(axis=1), 1)
    np.testing.assert_allclose(b.relationship_probs, np.eye(3)[RELATIONS.index("adversarial")])
    np.testing.assert_allclose(b.comparison_probs, np.eye(3)[COMPARISONS.index("weaker")])


def test_round_trip_write_load(tmp_path):
    rows = [{"stimulus": "stim_00001", "subject": "s1", "agent": 0, "goals": ["ball → blue", "help"],
             "relationship": "friendly", "strength": 1, "rt": 2.5},
            {"stimulus": "stim_00001", "subject": "s1", "agent": 1, "goals": "ball → blue",
             "relationship": "friendly", "strength": -1, "rt": 2.5}]
    path = write_human_csv(tmp_path / "out.csv", rows, comment="two rows, by hand")
    text = path.read_text(encoding="utf-8")
    assert text.splitlines()[0] == "# SYNTHETIC: two rows, by hand"
    assert text.splitlines()[1] == HEADER + ",rt"
    loaded = load_human_csv(path)
    assert loaded.synthetic and loaded.comments == ("SYNTHETIC: two rows, by hand",)
    (r,) = loaded.responses
    assert (r.stimulus, r.subject) == ("stim_00001", "s1")
    assert r.goals == ((_label("ball → blue"), _label("help")), (_label("ball → blue"),))
    assert (RELATIONS[r.relationship], COMPARISONS[r.comparison]) == ("friendly", "stronger")
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]  # no temporary file left behind


def test_simulated_round_trip_is_exact(tmp_path):
    source = random_judgements(np.random.default_rng(1), 3)
    rows = simulate_observers(source, n_subjects=5, seed=2)
    assert rows == simulate_observers(source, n_subjects=5, seed=2)  # deterministic given the seed
    assert rows != simulate_observers(source, n_subjects=5, seed=3)
    loaded = load_human_csv(write_human_csv(tmp_path / "sim.csv", rows, comment="test"))
    assert len(loaded.responses) == 15 and loaded.subjects == tuple(f"sim{i:03d}" for i in range(1, 6))
    for r in loaded.responses:
        mine = [row for row in rows if (row["stimulus"], row["subject"]) == (r.stimulus, r.subject)]
        assert [row["goals"] for row in mine] == [";".join(GENERIC_LABELS[g] for g in gs) for gs in r.goals]
        assert {row["relationship"] for row in mine} == {RELATIONS[r.relationship]}
        assert [row["strength"] for row in mine] == [{0: 1, 1: 0, 2: -1}[r.comparison],
                                                     -{0: 1, 1: 0, 2: -1}[r.comparison]]


def test_write_refuses_invalid_rows_and_keeps_the_old_file(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("old\n")
    bad = [{"stimulus": "s", "subject": "x", "agent": 0, "goals": "fly", "relationship": "friendly",
            "strength": 0}]
    with pytest.raises(HumanDataError, match=re.escape(f"{path}:3: column 'goals': unknown goal label 'fly'")):
        write_human_csv(path, bad, comment="c")
    with pytest.raises(ValueError, match="the comment must be one non-empty line"):
        write_human_csv(path, bad, comment="two\nlines")
    with pytest.raises(ValueError, match="row 0 has no 'strength'"):
        write_human_csv(path, [{k: v for k, v in bad[0].items() if k != "strength"}], comment="c")
    assert path.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["out.csv"]


def test_correlation_is_one_when_model_equals_humans():
    rng = np.random.default_rng(0)
    judgements = random_judgements(rng, 6)
    out = model_human_correlations(judgements, judgements)
    for measure, n in (("goals", 6 * 2 * 12), ("relationship", 6 * 3), ("strength", 6)):
        assert out[measure]["r"] == pytest.approx(1.0, abs=1e-12) and out[measure]["n"] == n
    # only the shared stimuli count; the strength measure is P(stronger) - P(weaker)
    humans = dict(list(judgements.items())[:4]) | {"stim_other": judgements["stim_00000"]}
    model = {s: j._replace(comparison_probs=j.comparison_probs[::-1]) for s, j in judgements.items()}
    out = model_human_correlations(model, humans)
    assert (out["n_stimuli"], out["n_model_only"], out["n_human_only"]) == (4, 2, 1)
    assert out["goals"]["r"] == pytest.approx(1.0) and out["strength"]["r"] == pytest.approx(-1.0)
    assert out["goals"]["n"] == 4 * 24


def test_correlation_errors():
    j = random_judgements(np.random.default_rng(0), 2)
    with pytest.raises(ValueError, match=r"no stimulus is judged by both the model and the humans \(model: 2 "
                                         r"stimuli, e\.g\. stim_00000, stim_00001; humans: 1 stimuli, e\.g\. x\)"):
        model_human_correlations(j, {"x": j["stim_00000"]})
    bad = {"stim_00000": j["stim_00000"]._replace(goal_probs=np.ones(12) / 12)}
    with pytest.raises(ValueError, match=re.escape("model judgement of 'stim_00000': goal_probs must have "
                                                   "shape (2, 12), got (12,)")):
        model_human_correlations(bad, j)


def _agreeing_rows(n_subjects, n_stimuli=6):
    """Every subject gives the same answers; the answers differ between stimuli."""
    rows = []
    for s in range(n_stimuli):
        strength = (s % 3) - 1
        for p in range(n_subjects):
            for agent in range(2):
                rows.append({"stimulus": f"stim_{s}", "subject": f"p{p}", "agent": agent,
                             "goals": GENERIC_LABELS[(s + 5 * agent) % 12], "relationship": RELATIONS[s % 3],
                             "strength": strength if agent == 0 else -strength})
    return rows


def test_inter_subject_correlations(tmp_path):
    agree = load_human_csv(write_human_csv(tmp_path / "agree.csv", _agreeing_rows(8), comment="agree"))
    out = inter_subject_correlations(agree, n_boot=50, seed=0)
    for measure in ("goals", "relationship", "strength"):
        assert out[measure]["n_valid"] == 50
        assert out[measure]["mean"] == pytest.approx(1.0) and out[measure]["low"] == pytest.approx(1.0)
    assert (out["n_boot"], out["n_subjects"]) == (50, 8)

    source = random_judgements(np.random.default_rng(4), 12)
    noisy_rows = simulate_observers(source, n_subjects=8, seed=5, temperature=2.0, lapse=0.5)
    noisy = load_human_csv(write_human_csv(tmp_path / "noisy.csv", noisy_rows, comment="noisy"))
    out = inter_subject_correlations(noisy, n_boot=200, seed=1)
    for measure in ("goals", "relationship", "strength"):
        m = out[measure]
        assert m["low"] <= m["mean"] <= m["high"] and m["mean"] < 0.9, (measure, m)
    assert out == inter_subject_correlations(noisy, n_boot=200, seed=1)  # deterministic given the seed
    assert out != inter_subject_correlations(noisy, n_boot=200, seed=2)
    with pytest.raises(ValueError, match="at least 2 subjects, got 1"):
        inter_subject_correlations(load_human_csv(write_human_csv(tmp_path / "one.csv", _agreeing_rows(1),
                                                                  comment="one")))
    assert spearman_brown(0.5) == pytest.approx(2 / 3) and spearman_brown(1.0) == 1.0


def _social_free(rng, n):
    """Judgements with no probability on "help" or "hinder": no answer drawn from them can contradict itself."""
    out = {}
    for stimulus, j in random_judgements(rng, n).items():
        goals = j.goal_probs.copy()
        goals[:, [_label("help"), _label("hinder")]] = 0.0
        out[stimulus] = j._replace(goal_probs=goals / goals.sum(axis=1, keepdims=True))
    return out


def test_simulated_observers_approach_the_source_where_nothing_conflicts(tmp_path):
    """With n subjects each frequency's standard error is <= 0.5 / sqrt(n) (0.0079 for n = 4000): tolerance
    0.035 is > 4 standard errors. Without lapses and with no probability on social goals no answer can
    contradict itself, and with ``max_goals`` <= 2 the expected response distribution is exactly
    ``observer_judgement`` (two draws that differ give 1/2 each: q_j^2 + q_j (1 - q_j) = q_j)."""
    n = 4000
    source = _social_free(np.random.default_rng(7), 3)
    for settings in ({"temperature": 1.0, "lapse": 0.0, "max_goals": 1},
                     {"temperature": 0.5, "lapse": 0.0, "max_goals": 2}):
        rows = simulate_observers(source, n_subjects=n, seed=8, **settings)
        humans = human_judgements(load_human_csv(write_human_csv(tmp_path / "many.csv", rows, comment="many")))
        for stimulus, j in source.items():
            want = observer_judgement(j, temperature=settings["temperature"], lapse=settings["lapse"])
            for got, expected in zip(humans[stimulus], want):
                np.testing.assert_allclose(got, expected, atol=0.035)
        if settings["temperature"] == 1.0:  # T = 1, no lapse: the source judgement itself
            for stimulus, j in source.items():
                np.testing.assert_allclose(humans[stimulus].goal_probs, j.goal_probs, atol=0.035)
        else:
            assert any(";" in row["goals"] for row in rows)  # uncertain observers name two labels
    assert model_human_correlations(source, humans)["goals"]["r"] > 0.9


def _contradicts(goals0: set, goals1: set, relationship: str) -> bool:
    """The rule by hand: help and hinder for one agent; any hinder needs adversarial; else any help friendly."""
    if {"help", "hinder"} <= goals0 or {"help", "hinder"} <= goals1:
        return True
    if "hinder" in goals0 | goals1:
        return relationship != "adversarial"
    if "help" in goals0 | goals1:
        return relationship != "friendly"
    return False


def _answers(tmp_path, rows):
    """(agent 0's labels, agent 1's labels, relationship) per simulated response."""
    loaded = load_human_csv(write_human_csv(tmp_path / "sim.csv", rows, comment="test"))
    return [({GENERIC_LABELS[g] for g in r.goals[0]}, {GENERIC_LABELS[g] for g in r.goals[1]},
             RELATIONS[r.relationship]) for r in loaded.responses]


def test_simulated_observers_never_contradict_themselves(tmp_path):
    rng = np.random.default_rng(3)
    source = random_judgements(rng, 6)
    # and three that pull hard towards contradictions: hinder but friendly, help but neutral, help and hinder
    g = np.full((2, 12), 0.01)
    g[0, _label("hinder")] = g[1, _label("help")] = 0.9
    source["stim_hinder_friendly"] = Judgement(g / g.sum(1, keepdims=True), np.array([0.05, 0.9, 0.05]),
                                               np.ones(3) / 3)
    source["stim_help_neutral"] = Judgement(np.roll(g, 1, axis=0) / g.sum(1, keepdims=True)[::-1],
                                            np.array([0.9, 0.05, 0.05]), np.ones(3) / 3)
    h = np.full((2, 12), 0.01)
    h[:, [_label("help"), _label("hinder")]] = 0.45
    source["stim_help_and_hinder"] = Judgement(h / h.sum(1, keepdims=True), np.ones(3) / 3, np.ones(3) / 3)
    rows = simulate_observers(source, n_subjects=300, seed=4, temperature=3.0, lapse=0.15, max_goals=3)
    answers = _answers(tmp_path, rows)
    assert len(answers) == 300 * len(source)
    assert not [a for a in answers if _contradicts(*a)]
    assert all(response_contradiction([g0, g1], rel) is None for g0, g1, rel in answers)
    seen = {(frozenset(g0) & {"help", "hinder"}, frozenset(g1) & {"help", "hinder"}, rel) for g0, g1, rel in answers}
    assert (frozenset({"hinder"}), frozenset(), "adversarial") in seen  # the consistent answers are all reachable
    assert (frozenset(), frozenset({"help"}), "friendly") in seen
    assert (frozenset({"help"}), frozenset({"hinder"}), "adversarial") in seen  # pair_relationship: either hinders


def test_simulated_observers_by_hand():
    """One label per agent, no tempering or lapse: agent 0 hinders (0.9) or goes to red (0.1), agent 1 goes to blue,
    the pair is friendly (0.9). The consistent answers and their weights: hinder + adversarial 0.9 x 0.05, red +
    any relationship 0.1; so P(hinder) = 0.045 / 0.145, P(friendly) = 0.09 / 0.145, P(adversarial) = 0.05 / 0.145."""
    goals = np.zeros((2, 12))
    goals[0, _label("hinder")], goals[0, _label("self → red")], goals[1, _label("self → blue")] = 0.9, 0.1, 1.0
    j = Judgement(goals, np.array([0.05, 0.9, 0.05]), np.array([1.0, 0.0, 0.0]))
    n = 20000
    rows = simulate_observers({"s": j}, n_subjects=n, seed=0, temperature=1.0, lapse=0.0, max_goals=1)
    agent0 = [r for r in rows if r["agent"] == 0]
    freq = {rel: sum(r["relationship"] == rel for r in agent0) / n for rel in RELATIONS}
    hinder = sum(r["goals"] == "hinder" for r in agent0) / n
    tol = 4 * 0.5 / np.sqrt(n)
    assert hinder == pytest.approx(0.045 / 0.145, abs=tol)
    assert freq["friendly"] == pytest.approx(0.09 / 0.145, abs=tol)
    assert freq["adversarial"] == pytest.approx(0.05 / 0.145, abs=tol)
    assert freq["neutral"] == pytest.approx(0.005 / 0.145, abs=tol)
    assert all(r["goals"] == "self → blue" for r in rows if r["agent"] == 1)
    assert not any(r["goals"] == "hinder" and r["relationship"] != "adversarial" for r in agent0)


def test_simulated_observers_follow_the_consistent_part_of_the_judgement(tmp_path):
    """The response frequencies equal the judgement's own sampling restricted to consistent answers, computed here
    by enumerating every (relationship, agent 0's two draws, agent 1's two draws) with its probability."""
    source = random_judgements(np.random.default_rng(11), 2)
    settings = {"temperature": 2.0, "lapse": 0.2, "max_goals": 2}
    n = 6000
    got = human_judgements(load_human_csv(write_human_csv(
        tmp_path / "sim.csv", simulate_observers(source, n_subjects=n, seed=12, **settings), comment="test")))
    pairs = [(a, b) for a in range(12) for b in range(12)]
    for stimulus, j in source.items():
        q = observer_judgement(j, temperature=settings["temperature"], lapse=settings["lapse"])
        goal_w = np.zeros((2, 12))
        rel_w = np.zeros(3)
        total = 0.0
        for r, rel in enumerate(RELATIONS):
            for a0 in pairs:
                p0 = q.relationship_probs[r] * q.goal_probs[0, a0[0]] * q.goal_probs[0, a0[1]]
                g0 = {GENERIC_LABELS[g] for g in a0}
                for a1 in pairs:
                    g1 = {GENERIC_LABELS[g] for g in a1}
                    if _contradicts(g0, g1, rel):
                        continue
                    w = p0 * q.goal_probs[1, a1[0]] * q.goal_probs[1, a1[1]]
                    total += w
                    rel_w[r] += w
                    for agent, chosen in enumerate((set(a0), set(a1))):
                        for g in chosen:
                            goal_w[agent, g] += w / len(chosen)
        np.testing.assert_allclose(got[stimulus].relationship_probs, rel_w / total, atol=0.03)
        np.testing.assert_allclose(got[stimulus].goal_probs, goal_w / total, atol=0.03)
        np.testing.assert_allclose(got[stimulus].comparison_probs, q.comparison_probs, atol=0.03)  # independent


def test_response_contradiction_by_hand():
    assert response_contradiction([["ball → blue", "help"], ["self → red"]], "friendly") is None
    assert response_contradiction([["help"], ["hinder"]], "adversarial") is None  # as the generator's truth can be
    assert response_contradiction([["self → red"], ["approach other"]], "adversarial") is None  # personal goals
    assert response_contradiction([["hinder"], ["self → red"]], "friendly") == (
        "agent 0 hinders, which makes the pair adversarial, not friendly")
    assert response_contradiction([["self → red"], ["help"]], "Neutral") == (
        "agent 1 helps, which makes the pair friendly, not neutral")
    assert response_contradiction([["help"], ["self → red"]], "adversarial") is not None
    assert response_contradiction([["self → red"], ["help", "hinder"]], "adversarial") == (
        "agent 1 is said both to help and to hinder")


def test_observer_judgement_tempers_and_lapses():
    j = Judgement(np.tile([0.5, 0.5] + [0.0] * 10, (2, 1)), np.array([0.8, 0.2, 0.0]), np.array([1.0, 0, 0]))
    q = observer_judgement(j, temperature=0.5, lapse=0.3)
    np.testing.assert_allclose(q.relationship_probs, 0.7 * np.array([16, 1, 0]) / 17 + 0.1)
    np.testing.assert_allclose(q.goal_probs[0], 0.7 * np.array([0.5, 0.5] + [0] * 10) + 0.3 / 12)
    sharp = observer_judgement(j, temperature=1e-6, lapse=0.0)  # no underflow at a tiny temperature
    np.testing.assert_allclose(sharp.relationship_probs, [1, 0, 0])


def test_simulate_observers_errors():
    j = random_judgements(np.random.default_rng(0), 1)
    for kwargs, message in (({"n_subjects": 0}, "n_subjects must be >= 1, got 0"),
                            ({"temperature": 0.0}, "temperature must be > 0, got 0.0"),
                            ({"lapse": 1.5}, r"lapse must be in \[0, 1\], got 1.5"),
                            ({"max_goals": 0}, "max_goals must be in 1..12, got 0")):
        with pytest.raises(ValueError, match=message):
            simulate_observers(j, **({"n_subjects": 2, "seed": 0} | kwargs))
    bad = {"s": j["stim_00000"]._replace(relationship_probs=np.array([0.5, -0.1, 0.6]))}
    with pytest.raises(ValueError, match="source judgement of 's': relationship_probs must be finite, non-neg"):
        simulate_observers(bad, n_subjects=2, seed=0)
    with pytest.raises(ValueError, match="no judgements"):
        simulate_observers({}, n_subjects=2, seed=0)
    goals = np.zeros((2, 12))
    goals[:, GENERIC_LABELS.index("hinder")] = 1.0
    hostile_friends = {"s": Judgement(goals, np.array([0.0, 1.0, 0.0]), np.ones(3) / 3)}
    with pytest.raises(ValueError, match="source judgement of 's': every answer it allows contradicts itself"):
        simulate_observers(hostile_friends, n_subjects=2, seed=0, lapse=0.0)
    assert len(simulate_observers(hostile_friends, n_subjects=2, seed=0, lapse=0.1)) == 4  # a lapse makes it possible


GOOD0 = "stim_1,p1,0,help,friendly,1"
GOOD1 = "stim_1,p1,1,ball → red,friendly,-1"

BAD_FILES = [
    ("", ("{path}: empty file: expected a header row naming the columns stimulus, subject, agent, goals, "
          "relationship, strength")),
    ("# only a comment\n\n", "{path}: empty file"),
    ("stimulus,subject,agent,goals,relationship\n", "{path}:1: header: missing column 'strength' (required: "),
    ("# c\n" + HEADER + ",agent\n", "{path}:2: header: column 'agent' appears twice"),
    (HEADER + "\n", "{path}:1: no response rows after the header"),
    (HEADER + "\nstim_1,p1,0,help,friendly\n", "{path}:2: expected 6 fields as in the header (line 1), got 5"),
    (HEADER + '\nstim_1,p1,0,"help,friendly,1\n', "{path}:2: not a valid CSV line"),
    (HEADER + "\nstim_1,p1,0,ball → purple,friendly,1\n",
     "{path}:2: column 'goals': unknown goal label 'ball → purple' (expected one of: self → red, "),
    (HEADER + "\nstim_1,p1,0,Help,friendly,1\n", "{path}:2: column 'goals': unknown goal label 'Help'"),
    (HEADER + "\nstim_1,p1,0,help;,friendly,1\n", "{path}:2: column 'goals': empty label in 'help;'"),
    (HEADER + "\nstim_1,p1,0,,friendly,1\n", "{path}:2: column 'goals': no goal label"),
    (HEADER + "\nstim_1,p1,0,help;help,friendly,1\n", "{path}:2: column 'goals': goal label 'help' is given twice"),
    (HEADER + "\nstim_1,p1,2,help,friendly,1\n", "{path}:2: column 'agent': agent must be 0 or 1, got '2'"),
    (HEADER + "\nstim_1,p1,a,help,friendly,1\n", "{path}:2: column 'agent': agent must be 0 or 1, got 'a'"),
    (HEADER + "\nstim_1,p1,0,help,friendly,2\n", ("{path}:2: column 'strength': strength must be -1, 0 or 1 "
                                                 "(this agent weaker / equal / stronger), got '2'")),
    (HEADER + "\nstim_1,p1,0,help,friendly,0.5\n", "{path}:2: column 'strength': strength must be -1, 0 or 1"),
    (HEADER + "\nstim_1,p1,0,help,hostile,1\n", ("{path}:2: column 'relationship': unknown relationship 'hostile' "
                                                "(expected one of: neutral, friendly, adversarial)")),
    (HEADER + "\n" + GOOD0 + "\nstim_1,p1,1,ball → red,neutral,-1\n",
     ("{path}:3: column 'relationship': subject 'p1' gives 'neutral' for stimulus 'stim_1' on agent 1's row but "
      "'friendly' on agent 0's row (line 2)")),
    (HEADER + "\n" + GOOD0 + "\nstim_1,p1,1,ball → red,friendly,1\n",
     ("{path}:3: column 'strength': subject 'p1' gives strength 1 for agent 1 of stimulus 'stim_1' but 1 for "
      "agent 0 (line 2); the two rows must be opposite")),
    (HEADER + "\nstim_1,p1,1,help,friendly,0\n" + "stim_1,p1,0,help,friendly,-1\n",
     ("{path}:3: column 'strength': subject 'p1' gives strength -1 for agent 0 of stimulus 'stim_1' but 0 for "
      "agent 1 (line 2)")),
    (HEADER + "\n" + GOOD0 + "\n" + GOOD1 + "\n" + GOOD0 + "\n",
     ("{path}:4: columns 'stimulus', 'subject', 'agent': duplicate row for subject 'p1', stimulus 'stim_1', "
      "agent 0 (first on line 2)")),
    (HEADER + "\n" + GOOD0 + "\n" + GOOD1 + "\nstim_2,p1,1,help,friendly,0\n",
     "{path}:4: column 'agent': subject 'p1' has a row for agent 1 of stimulus 'stim_2' but none for agent 0"),
    (HEADER + "\nstim_1.npz,p1,0,help,friendly,1\n",
     ("{path}:2: column 'stimulus': give the stimulus file's stem (e.g. stim_00003), not a path or file name: "
      "'stim_1.npz'")),
    (HEADER + "\n,p1,0,help,friendly,1\n", "{path}:2: column 'stimulus': empty stimulus name"),
    (HEADER + "\nstim_1, ,0,help,friendly,1\n", "{path}:2: column 'subject': empty subject id"),
]


@pytest.mark.parametrize("text, message", BAD_FILES)
def test_bad_files(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(HumanDataError, match=re.escape(message.format(path=path))) as info:
        load_human_csv(path)
    assert "\n" not in str(info.value)


def test_bad_paths_and_encoding(tmp_path):
    with pytest.raises(HumanDataError, match=re.escape(f"{tmp_path / 'nope.csv'}: no such file")):
        load_human_csv(tmp_path / "nope.csv")
    with pytest.raises(HumanDataError, match=re.escape(f"{tmp_path}: not a file")):
        load_human_csv(tmp_path)
    path = tmp_path / "latin1.csv"
    path.write_bytes((HEADER + "\n").encode() + "stim_1,Jos\xe9,0,help,friendly,1\n".encode("latin-1"))
    with pytest.raises(HumanDataError, match=re.escape(f"{path}:2: not UTF-8 text")):
        load_human_csv(path)
    assert issubclass(HumanDataError, ValueError)


def test_example_script_writes_no_machine_path(tmp_path):
    """examples/synthetic_humans.py names the GSPI folder without the machine's path, and its observers agree
    with themselves."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    gspi = tmp_path / "evaluation" / "gspi"
    gspi.mkdir(parents=True)
    for stimulus, j in random_judgements(np.random.default_rng(5), 3).items():
        (gspi / f"{stimulus}.json").write_text(json.dumps(j.to_json()))
    out = tmp_path / "synthetic.csv"
    subprocess.run([sys.executable, str(root / "examples" / "synthetic_humans.py"), "--gspi", str(gspi), "--out",
                    str(out), "--subjects", "20"], check=True, capture_output=True, cwd=tmp_path)
    text = out.read_text(encoding="utf-8")
    header = text.splitlines()[0]
    assert header.startswith("# SYNTHETIC: simulated observers (not people): 20 subjects")
    assert "from evaluation/gspi with" in header and str(tmp_path) not in text
    assert not re.search(r"(^|[\s'\"(=])/(work|tmp|root|home|Users)/", text)
    loaded = load_human_csv(out)
    assert loaded.synthetic and len(loaded.responses) == 60
    assert all(response_contradiction([[GENERIC_LABELS[g] for g in gs] for gs in r.goals], RELATIONS[r.relationship])
               is None for r in loaded.responses)


def test_model_human_correlations_are_pearsons_r_of_the_judgements():
    """Against scipy on independent random judgements (probabilities: positive means, where an uncentred cosine
    is far from r); the strength measure is P(stronger) - P(weaker) of agent 0."""
    from scipy import stats

    rng = np.random.default_rng(11)
    model, humans = random_judgements(rng, 8), random_judgements(rng, 8)
    out = model_human_correlations(model, humans)
    pairs = {"goals": lambda j: j.goal_probs.ravel(), "relationship": lambda j: j.relationship_probs,
             "strength": lambda j: [j.comparison_probs[0] - j.comparison_probs[2]]}
    for measure, vector in pairs.items():
        m = np.concatenate([vector(model[s]) for s in humans])
        h = np.concatenate([vector(humans[s]) for s in humans])
        assert out[measure]["r"] == pytest.approx(stats.pearsonr(m, h).statistic, abs=1e-12), measure
    m = np.concatenate([model[s].goal_probs.ravel() for s in humans])
    h = np.concatenate([humans[s].goal_probs.ravel() for s in humans])
    assert abs(out["goals"]["r"] - m @ h / np.sqrt((m @ m) * (h @ h))) > 0.3  # r, not the cosine


# (agent 0's goal, agent 1's goal, relationship, agent 0's strength) per stimulus, for two subjects
TWO_SUBJECTS = {
    "p1": [("ball → blue", "hinder", "adversarial", -1), ("self → red", "help", "friendly", 1),
           ("approach ball", "self → green", "neutral", 0), ("ball → red", "ball → red", "neutral", 1),
           ("hinder", "approach other", "adversarial", -1)],
    "p2": [("ball → blue", "hinder", "adversarial", -1), ("self → red", "self → blue", "neutral", 1),
           ("approach ball", "self → green", "neutral", -1), ("ball → green", "ball → red", "friendly", 1),
           ("hinder", "approach other", "adversarial", 0)],
}


def test_split_halves_of_two_subjects_correlate_one_subject_with_the_other(tmp_path):
    """With two subjects every split puts one in each half: each measure's split-half value is the Spearman-Brown
    corrected Pearson r (scipy) of the two subjects' answers, built here by hand as one-hot vectors."""
    from scipy import stats

    rows = [{"stimulus": f"stim_{s}", "subject": p, "agent": agent, "goals": answer[agent],
             "relationship": answer[2], "strength": answer[3] if agent == 0 else -answer[3]}
            for p, answers in TWO_SUBJECTS.items() for s, answer in enumerate(answers) for agent in range(2)]
    responses = load_human_csv(write_human_csv(tmp_path / "two.csv", rows, comment="two subjects by hand"))
    out = inter_subject_correlations(responses, n_boot=30, seed=0)
    vectors = {}
    for p, answers in TWO_SUBJECTS.items():
        goals = np.array([[np.eye(12)[GENERIC_LABELS.index(a[k])] for k in range(2)] for a in answers])
        relationship = np.array([np.eye(3)[["neutral", "friendly", "adversarial"].index(a[2])] for a in answers])
        vectors[p] = {"goals": goals.ravel(), "relationship": relationship.ravel(),
                      "strength": np.array([a[3] for a in answers], dtype=float)}
    for measure in ("goals", "relationship", "strength"):
        r = stats.pearsonr(vectors["p1"][measure], vectors["p2"][measure]).statistic
        want = 2 * r / (1 + r)
        got = out[measure]
        assert (got["mean"], got["low"], got["high"]) == pytest.approx((want, want, want)), measure
        assert got["n_valid"] == 30
    judged = human_judgements(responses)
    assert dict(zip(COMPARISONS, judged["stim_1"].comparison_probs)) == {"stronger": 1.0, "same": 0.0, "weaker": 0.0}
    assert dict(zip(COMPARISONS, judged["stim_0"].comparison_probs)) == {"stronger": 0.0, "same": 0.0, "weaker": 1.0}
    assert dict(zip(RELATIONS, judged["stim_1"].relationship_probs)) == {"neutral": 0.5, "friendly": 0.5,
                                                                         "adversarial": 0.0}


def test_spearman_brown_is_two_r_over_one_plus_r():
    r = np.array([-0.2, 0.0, 0.3, 0.6, 1.0])
    np.testing.assert_allclose(spearman_brown(r), [2 * x / (1 + x) for x in r])
    assert spearman_brown(0.6) == pytest.approx(0.75)


# -- split halves at their edges ------------------------------------------------------------------------------

def _rows_of(answers: dict) -> list[dict]:
    """CSV rows from {subject: {stimulus: (goal of agent 0, goal of agent 1, relationship, strength of 0)}}."""
    return [{"stimulus": s, "subject": p, "agent": agent, "goals": a[agent], "relationship": a[2],
             "strength": a[3] if agent == 0 else -a[3]}
            for p, by_stimulus in answers.items() for s, a in by_stimulus.items() for agent in range(2)]


def test_spearman_brown_of_minus_one_is_minus_infinity_without_a_warning():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert spearman_brown(-1.0) == -np.inf
        np.testing.assert_array_equal(spearman_brown(np.array([-1.0, 1.0])), [-np.inf, 1.0])


def test_split_halves_use_only_the_stimuli_both_halves_answered(tmp_path):
    """p1 and p2 agree on stim_A and stim_C, and only p1 answered stim_B: every split compares the two subjects
    on A and C alone, where they agree, so each measure's split-half value is 1 (Spearman-Brown of r = 1)."""
    a = ("self → red", "ball → blue", "friendly", 1)
    c = ("approach ball", "hinder", "adversarial", -1)
    b = ("self → green", "self → green", "neutral", 0)
    rows = _rows_of({"p1": {"stim_A": a, "stim_B": b, "stim_C": c}, "p2": {"stim_A": a, "stim_C": c}})
    out = inter_subject_correlations(load_human_csv(write_human_csv(tmp_path / "r.csv", rows, comment="t")), n_boot=4)
    for measure in ("goals", "relationship", "strength"):
        assert out[measure] == {"mean": pytest.approx(1.0), "low": pytest.approx(1.0), "high": pytest.approx(1.0),
                                "n_valid": 4}, measure


def test_a_measure_no_split_can_correlate_is_nan_with_no_valid_split(tmp_path):
    """Everyone says the agents are as strong as each other: the strength vectors are constant, no split
    correlates them."""
    rows = _rows_of({p: {"stim_A": ("help", "self → red", "friendly", 0), "stim_B": ("hinder", "help",
                                                                                     "adversarial", 0)}
                     for p in ("p1", "p2", "p3")})
    out = inter_subject_correlations(load_human_csv(write_human_csv(tmp_path / "r.csv", rows, comment="t")),
                                     n_boot=3, seed=7)
    assert set(out["strength"]) == {"mean", "low", "high", "n_valid"}
    assert out["strength"]["n_valid"] == 0
    assert all(np.isnan(out["strength"][k]) for k in ("mean", "low", "high"))
    assert out["goals"]["n_valid"] == 3 and (out["n_boot"], out["n_subjects"], out["seed"]) == (3, 3, 7)


def test_the_split_half_interval_is_the_2_5_and_97_5_percentiles_of_the_splits(tmp_path):
    """Three subjects: a split is one subject against the other two, so there are three split values, each
    computed here from the halves' judgements; two bootstrap splits give an interval interpolated between two."""
    rng = np.random.default_rng(3)
    answers = {p: {f"stim_{s}": (GENERIC_LABELS[rng.integers(12)], GENERIC_LABELS[rng.integers(12)],
                                 RELATIONS[rng.integers(3)], int(rng.integers(3)) - 1) for s in range(6)}
               for p in ("p1", "p2", "p3")}
    responses = load_human_csv(write_human_csv(tmp_path / "r.csv", _rows_of(answers), comment="t"))
    split_values = []
    for alone in answers:
        one = human_judgements(load_human_csv(write_human_csv(tmp_path / "one.csv", _rows_of(
            {alone: answers[alone]}), comment="t")))
        rest = human_judgements(load_human_csv(write_human_csv(tmp_path / "rest.csv", _rows_of(
            {p: v for p, v in answers.items() if p != alone}), comment="t")))
        split_values.append(spearman_brown(model_human_correlations(one, rest)["goals"]["r"]))
    got = inter_subject_correlations(responses, n_boot=2, seed=5)["goals"]
    pairs = [(x, y) for x in split_values for y in split_values if x <= y and got["mean"] == pytest.approx((x + y) / 2)]
    assert pairs, (got, split_values)
    x, y = pairs[0]
    assert x < y, (got, split_values)  # the seed draws two different splits
    assert got["low"] == pytest.approx(x + 0.025 * (y - x)) and got["high"] == pytest.approx(x + 0.975 * (y - x))


def test_inter_subject_correlations_defaults_and_the_number_of_splits(tmp_path):
    agree = load_human_csv(write_human_csv(tmp_path / "agree.csv", _agreeing_rows(2, 3), comment="agree"))
    out = inter_subject_correlations(agree)
    assert (out["n_boot"], out["seed"], out["goals"]["n_valid"]) == (1000, 0, 1000)
    assert inter_subject_correlations(agree, n_boot=1)["goals"]["n_valid"] == 1
    with pytest.raises(SettingsError, match=r"^n_boot must be >= 1, got 0$"):
        inter_subject_correlations(agree, n_boot=0)


def test_two_social_agents_are_both_named_in_the_contradiction():
    assert response_contradiction([["help"], ["help"]], "neutral") == (
        "agent 0 helps; agent 1 helps, which makes the pair friendly, not neutral")
    assert response_contradiction([["hinder"], ["ball -> red", "help"]], "friendly") == (
        "agent 0 hinders; agent 1 helps, which makes the pair adversarial, not friendly")


def test_write_human_csv_writes_exactly_the_documented_text(tmp_path):
    rows = [{"stimulus": "stim_1", "subject": "s1", "agent": 0, "goals": ["help", "self → red"],
             "relationship": "friendly", "strength": 1},
            {"stimulus": "stim_1", "subject": "s1", "agent": 1, "goals": "ball → blue", "relationship": "friendly",
             "strength": -1, "note": "x"}]
    path = write_human_csv(tmp_path / "w.csv", rows, comment="by hand")
    assert path.read_bytes().decode("utf-8") == (
        "# SYNTHETIC: by hand\n"
        "stimulus,subject,agent,goals,relationship,strength,note\n"
        "stim_1,s1,0,help;self → red,friendly,1,\n"
        "stim_1,s1,1,ball → blue,friendly,-1,x\n")


@pytest.mark.parametrize("comment", ["", "  ", "two\nlines", "two\rlines"])
def test_write_human_csv_refuses_a_comment_that_is_not_one_line(tmp_path, comment):
    with pytest.raises(SettingsError, match="write_human_csv: the comment must be one non-empty line"):
        write_human_csv(tmp_path / "w.csv", [], comment=comment)


def test_comments_crlf_line_ends_and_a_strict_csv_line(tmp_path):
    responses = load_human_csv(_write(tmp_path, TINY))
    assert responses.comments == ("a comment line, then a blank line", "an indented comment")
    crlf = load_human_csv(_write(tmp_path, TINY.replace("\n", "\r\n"), "crlf.csv"))
    assert crlf.responses == responses.responses and crlf.comments == responses.comments
    quoted = TINY.replace("+1,1,stim_B,p1,approach other,adversarial,",
                          '+1,1,stim_B,p1,approach other,adversarial,"x"  ')  # spaces after the closing quote
    with pytest.raises(HumanDataError, match=r"responses.csv:10: not a valid CSV line"):
        load_human_csv(_write(tmp_path, quoted))


def test_a_missing_column_is_named_with_the_required_and_the_given_ones(tmp_path):
    with pytest.raises(HumanDataError, match=re.escape(
            "h.csv:1: header: missing column 'strength' (required: stimulus, subject, agent, goals, relationship, "
            "strength; got: stimulus, subject, agent, goals, relationship)")):
        load_human_csv(_write(tmp_path, "stimulus,subject,agent,goals,relationship\n", "h.csv"))


def test_judgements_of_stimuli_given_out_of_alphabetical_order(tmp_path):
    """stim_Z first, then stim_A, then stim_Z again: each stimulus's judgement is its own subjects' answers."""
    rows = _rows_of({"p1": {"stim_Z": ("help", "self → red", "friendly", 1)},
                     "p2": {"stim_A": ("hinder", "ball → blue", "adversarial", -1),
                            "stim_Z": ("self → red", "self → red", "neutral", 0)}})
    judged = human_judgements(load_human_csv(write_human_csv(tmp_path / "z.csv", rows, comment="t")))
    assert list(judged) == ["stim_Z", "stim_A"]
    np.testing.assert_allclose(judged["stim_Z"].relationship_probs, [0.5, 0.5, 0.0])
    np.testing.assert_allclose(judged["stim_Z"].comparison_probs, [0.5, 0.5, 0.0])
    np.testing.assert_allclose(judged["stim_A"].relationship_probs, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(judged["stim_A"].comparison_probs, [0.0, 0.0, 1.0])
    assert judged["stim_A"].goal_probs[0, _label("hinder")] == 1.0
    assert judged["stim_Z"].goal_probs[0, _label("help")] == 0.5


def test_split_halves_skip_a_stimulus_one_half_did_not_answer_silently(tmp_path):
    import warnings

    a = ("self → red", "ball → blue", "friendly", 1)
    c = ("approach ball", "hinder", "adversarial", -1)
    rows = _rows_of({"p1": {"stim_A": a, "stim_B": a, "stim_C": c}, "p2": {"stim_A": a, "stim_C": c}})
    responses = load_human_csv(write_human_csv(tmp_path / "r.csv", rows, comment="t"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert inter_subject_correlations(responses, n_boot=2)["goals"]["mean"] == pytest.approx(1.0)


def test_no_shared_stimulus_names_a_few_of_each_side():
    j = Judgement(np.full((2, 12), 1 / 12), np.full(3, 1 / 3), np.full(3, 1 / 3))
    with pytest.raises(SettingsError, match=re.escape(
            "no stimulus is judged by both the model and the humans (model: 4 stimuli, e.g. a, b, c, ...; humans: "
            "0 stimuli, e.g. none)")):
        model_human_correlations({s: j for s in "abcd"}, {})
    with pytest.raises(SettingsError, match=re.escape("(model: 3 stimuli, e.g. a, b, c; humans: 1 stimuli, e.g. z)")):
        model_human_correlations({s: j for s in "abc"}, {"z": j})


def test_a_human_judgement_of_the_wrong_shape_is_named_as_the_humans():
    j = Judgement(np.full((2, 12), 1 / 12), np.full(3, 1 / 3), np.full(3, 1 / 3))
    with pytest.raises(SettingsError, match=re.escape("human judgement of 's': goal_probs must have shape (2, 12), "
                                                      "got (12,)")):
        model_human_correlations({"s": j}, {"s": j._replace(goal_probs=np.full(12, 1 / 12))})
