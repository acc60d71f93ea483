"""Human responses: the CSV format and its errors, judgements by hand, correlations, simulated observers."""

import re

import numpy as np
import pytest

from flatland_ppl.evaluation.humans import (
    HumanDataError,
    human_judgements,
    inter_subject_correlations,
    load_human_csv,
    model_human_correlations,
    observer_judgement,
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


def test_simulated_observers_approach_the_source(tmp_path):
    """With n subjects each frequency's standard error is <= 0.5 / sqrt(n) (0.0079 for n = 4000): tolerance
    0.035 is > 4 standard errors. With ``max_goals`` <= 2 the expected response distribution is exactly
    ``observer_judgement`` (two draws that differ give 1/2 each: q_j^2 + q_j (1 - q_j) = q_j)."""
    n = 4000
    source = random_judgements(np.random.default_rng(7), 3)
    for settings in ({"temperature": 1.0, "lapse": 0.0, "max_goals": 1},
                     {"temperature": 0.5, "lapse": 0.2, "max_goals": 2}):
        rows = simulate_observers(source, n_subjects=n, seed=8, **settings)
        humans = human_judgements(load_human_csv(write_human_csv(tmp_path / "many.csv", rows, comment="many")))
        for stimulus, j in source.items():
            want = observer_judgement(j, temperature=settings["temperature"], lapse=settings["lapse"])
            for got, expected in zip(humans[stimulus], want):
                np.testing.assert_allclose(got, expected, atol=0.035)
        if settings["lapse"] == 0.0:  # T = 1, no lapse: the source judgement itself
            for stimulus, j in source.items():
                np.testing.assert_allclose(humans[stimulus].goal_probs, j.goal_probs, atol=0.035)
        else:
            assert any(";" in row["goals"] for row in rows)  # uncertain observers name two labels
    assert model_human_correlations(source, humans)["goals"]["r"] > 0.9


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
