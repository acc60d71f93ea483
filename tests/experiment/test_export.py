"""``flatland experiment export`` on hand-built databases: each exclusion rule against a participant made to break
it, the rows of the human CSV against the answers given, and the one-line refusals of bad input."""

import sqlite3
from datetime import datetime, timedelta, timezone

import pytest

from flatland_ppl.cli import main
from flatland_ppl.evaluation.humans import load_human_csv
from flatland_ppl.experiment.database import finish_subject, open_database, record_trial, start_subject


def participant(db, study, subject, *, consent=True, quiz_rounds=1, attention=(True,), finish=True, minutes=10.0,
                goals=(["help"], ["ball → blue", "self → red"]), relationship="friendly", strength=1):
    plan = start_subject(db, study, external_id=subject, user_agent="test")
    trials = [{"kind": "consent", "consented": consent, "consent_sha256": "x"}]
    for attempt in range(1, quiz_rounds + 1):
        trials += [{"kind": "quiz", "quiz": q, "attempt": attempt, "passed": attempt == quiz_rounds}
                   for q in ("goals", "relationship", "strength")]
    trials.append({"kind": "practice", "stimulus_name": study["practice"][0], "goals_0": ["hinder"],
                   "goals_1": ["hinder"], "relationship": "adversarial", "strength_0": 0})
    for position, name in enumerate(plan["order"]):
        trials.append({"kind": "response", "stimulus_name": name, "position": position, "goals_0": list(goals[0]),
                       "goals_1": list(goals[1]), "relationship": relationship, "strength_0": strength, "rt": 900})
    trials += [{"kind": "attention", "passed": passed} for passed in attention]
    for index, data in enumerate(trials):
        record_trial(db, {"subject": subject, "session": 1, "trial_index": index, "kind": data["kind"],
                          "stimulus": data.get("stimulus_name"), "data": data})
    if finish:
        finish_subject(db, subject)
        with sqlite3.connect(db) as conn:
            start = datetime(2026, 1, 1, 10, tzinfo=timezone.utc)
            conn.execute("UPDATE subjects SET created_at = ?, finished_at = ? WHERE subject = ?",
                         (start.isoformat(), (start + timedelta(minutes=minutes)).isoformat(), subject))
    return plan


@pytest.fixture
def db(small_site, tmp_path):
    path = tmp_path / "r.sqlite"
    study = small_site["study"]
    open_database(path, study)
    participant(path, study, "good")
    participant(path, study, "slowquiz", quiz_rounds=4)
    participant(path, study, "twice_quiz", quiz_rounds=2)
    participant(path, study, "inattentive", attention=(False,))
    participant(path, study, "quick", minutes=1.5)
    participant(path, study, "slow", minutes=75)
    participant(path, study, "unfinished", finish=False)
    participant(path, study, "declined", consent=False)
    start_subject(path, study, external_id="good2", user_agent="t")
    participant(path, study, "good2")  # came back: a second session (the same subject id again)
    return path


EXPECTED = {"good": "", "slowquiz": "needed 4 rounds of the quizzes (at most 3)", "twice_quiz": "",
            "inattentive": "failed 1 attention check", "quick": "took 1.5 min (< 3)", "slow": "took 75.0 min (> 60)",
            "unfinished": "did not finish", "declined": "did not consent", "good2": "restarted (2 sessions)"}


def exclusions(path):
    import csv

    with open(path, newline="") as fh:
        return {r["subject"]: r for r in csv.DictReader(fh)}


def test_each_rule_excludes_the_participant_who_breaks_it(db, tmp_path):
    out = tmp_path / "humans.csv"
    assert main(["experiment", "export", str(db), "--out", str(out), "-q"]) == 0
    report = exclusions(tmp_path / "humans.exclusions.csv")
    assert {s: r["reasons"] for s, r in report.items()} == EXPECTED
    assert {s for s, r in report.items() if r["included"] == "1"} == {"good", "twice_quiz"}
    responses = load_human_csv(out)
    assert set(responses.subjects) == {"good", "twice_quiz"} and not responses.synthetic


def test_the_rows_say_what_the_participant_answered(db, tmp_path, small_site):
    out = tmp_path / "humans.csv"
    main(["experiment", "export", str(db), "--out", str(out), "-q"])
    lines = out.read_text().splitlines()
    assert lines[0].startswith("# responses of 2 participants exported from r.sqlite") and "/" not in lines[0]
    rows = [line.split(",") for line in lines[2:]]
    good = [r for r in rows if r[1] == "good"]
    assert len(good) == 4  # two test stimuli x two agents; the practice trial is not exported
    assert [r[2:6] for r in good[:2]] == [["0", "help", "friendly", "1"], ["1", "ball → blue;self → red", "friendly",
                                                                           "-1"]]
    with sqlite3.connect(db) as conn:
        import json
        order = json.loads(conn.execute("SELECT plan FROM subjects WHERE subject = 'good'").fetchone()[0])["order"]
    assert [r[0] for r in good[::2]] == order


def test_the_options_relax_the_rules(db, tmp_path):
    out = tmp_path / "all.csv"
    assert main(["experiment", "export", str(db), "--out", str(out), "--min-minutes", "0", "--max-minutes", "0",
                 "--max-quiz-attempts", "4", "--max-attention-failures", "1", "--keep-restarted", "-q"]) == 0
    kept = {s for s, r in exclusions(tmp_path / "all.exclusions.csv").items() if r["included"] == "1"}
    assert kept == {"good", "slowquiz", "twice_quiz", "inattentive", "quick", "slow", "good2"}


def one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_bad_sources_are_refused_and_nothing_is_written(db, tmp_path, capsys, small_site):
    out = tmp_path / "h.csv"
    out.write_text("kept\n")
    assert "no such database file" in one_line_error(
        capsys, ["experiment", "export", str(tmp_path / "none.sqlite"), "--out", str(out)])
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert "not jsPsych JSON data" in one_line_error(capsys, ["experiment", "export", str(bad), "--out", str(out)])
    bad.write_text('[{"kind": "consent"}]')
    assert "trial 0 has no 'subject'" in one_line_error(capsys, ["experiment", "export", str(bad), "--out", str(out)])
    assert "give one database (.sqlite) or one or more jsPsych data files" in one_line_error(
        capsys, ["experiment", "export", str(db), str(bad), "--out", str(out)])
    assert "no participant is left after the exclusions" in one_line_error(
        capsys, ["experiment", "export", str(db), "--out", str(out), "--min-minutes", "1000"])
    open_database(tmp_path / "empty.sqlite", small_site["study"])
    assert "no participants yet" in one_line_error(
        capsys, ["experiment", "export", str(tmp_path / "empty.sqlite"), "--out", str(out)])
    with sqlite3.connect(db) as conn:
        conn.execute("UPDATE trials SET data = json_set(data, '$.relationship', 'hostile') WHERE kind = 'response'")
    assert "relationship 'hostile' is not one of neutral, friendly, adversarial" in one_line_error(
        capsys, ["experiment", "export", str(db), "--out", str(out)])
    with sqlite3.connect(db) as conn:
        conn.execute("UPDATE subjects SET finished_at = 'yesterday' WHERE subject = 'good'")
    assert "participant good: the times" in one_line_error(capsys, ["experiment", "export", str(db), "--out", str(out)])
    assert out.read_text() == "kept\n"
