"""The whole experiment in a real browser: headless Chromium (Debian's package, driven by Playwright) takes part as
three simulated participants — one who fails a quiz once and re-reads the instructions, one who fails the
attention check and is excluded — against ``flatland experiment serve``, which is killed (SIGKILL) and restarted
in the middle of a session. Then the database holds exactly the trials the browsers ran, none lost; the export
keeps the two included participants; and ``flatland evaluate --humans`` reads the exported CSV.

The browser is found as ``$FLATLAND_CHROMIUM`` or ``chromium`` on the PATH (``tools/ensure-chromium`` installs it;
``make test`` runs that first)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from participant import Answers, take_part  # noqa: E402

from flatland_ppl.agents.generator import GeneratorConfig, generate  # noqa: E402
from flatland_ppl.cli import main  # noqa: E402
from flatland_ppl.evaluation.humans import load_human_csv  # noqa: E402
from flatland_ppl.experiment.build import BuildOptions, build_site  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TINY = GeneratorConfig(duration=1.0, simulations=4)
NOT_SENT = ("preload", "saving")  # jsPsych trials the page keeps to itself (loading, the wait for the server)


def chromium() -> str:
    found = os.environ.get("FLATLAND_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not found:
        pytest.fail("no Chromium for the browser test: run tools/ensure-chromium (make test does), or set "
                    "FLATLAND_CHROMIUM to a Chromium executable")
    return found


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``flatland experiment serve`` in its own process, which the test may kill and start again."""

    def __init__(self, site: Path, db: Path, log: Path):
        self.site, self.db, self.log, self.port, self.process = site, db, log, free_port(), None

    def start(self) -> None:
        with open(self.log, "a") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "flatland_ppl.cli", "experiment", "serve", str(self.site), "--db",
                 str(self.db), "--port", str(self.port)], stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.2).close()
                return
            except OSError:
                assert self.process.poll() is None, self.log.read_text()
                time.sleep(0.1)
        raise TimeoutError(f"the server did not start: {self.log.read_text()}")

    def kill(self) -> None:
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(10)

    def url(self, subject: str) -> str:
        return f"http://127.0.0.1:{self.port}/?subject={subject}"


def page_trials(page) -> list[dict]:
    """jsPsych's own record of every trial the page ran."""
    return page.evaluate("() => window.flatlandJsPsych.data.get().values()")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """Three participants take part; returns what the browsers and the server saw."""
    from playwright.sync_api import sync_playwright

    root = tmp_path_factory.mktemp("experiment")
    generate(root / "stimuli", n=5, seed=31, config=TINY, workers=1, progress=False)
    site = root / "site"
    build_site([root / "stimuli"], site, BuildOptions(per_subject=2, practice=1, attention_checks=1, seed=4),
               progress=False)
    server = Server(site, root / "responses.sqlite", root / "server.log")
    server.start()
    outcome = {"root": root, "site": site, "db": server.db, "codes": {}, "trials": {}, "answers": {},
               "down_while": []}
    plan = {"alice": Answers(goals=((8,), (0, 10)), relationship="friendly", stronger="0"),
            "bob": Answers(goals=((4,), (11,)), relationship="adversarial", stronger="same", fail_quiz_rounds=1),
            "carol": Answers(goals=((9,), (1,)), relationship="neutral", stronger="1", fail_attention=True)}

    def kill_after_first_report(page, answers):
        """After alice's first test report is stored, the server is killed; her next report is given while it is
        down, and the server comes back once that report is in her outbox."""
        tests = [kind for kind, _ in answers.done if kind == "response"]
        if len(tests) == 1:
            wait_until_stored(server.db, "alice", "response", 1)
            server.kill()
            outcome["down_while"].append("response 2")
        elif len(tests) == 2:
            page.wait_for_timeout(1500)  # the page keeps retrying into a dead server
            outbox = page.evaluate("() => Object.entries(localStorage).filter(([k]) => k.endsWith(':outbox'))"
                                   ".map(([, v]) => JSON.parse(v).length)")
            outcome["outbox_while_down"] = sum(outbox)
            server.start()
        return False

    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium(), headless=True,
                                        args=["--autoplay-policy=no-user-gesture-required"])
            for subject, answers in plan.items():
                context = browser.new_context()
                page = context.new_page()
                errors = []
                page.on("pageerror", lambda e: errors.append(str(e)))
                until = kill_after_first_report if subject == "alice" else None
                outcome["codes"][subject] = take_part(page, server.url(subject), answers, until=until)
                outcome["trials"][subject] = page_trials(page)
                outcome["answers"][subject] = answers
                assert not errors, errors
                context.close()
            browser.close()
    finally:
        if server.process.poll() is None:
            server.process.terminate()
            server.process.wait(10)
    return outcome


def wait_until_stored(db: Path, subject: str, kind: str, count: int, timeout: float = 20) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with sqlite3.connect(db) as conn:
            n = conn.execute("SELECT COUNT(*) FROM trials WHERE subject = ? AND kind = ?", (subject, kind)).fetchone()
        if n[0] >= count:
            return
        time.sleep(0.05)
    raise TimeoutError(f"{subject}'s {kind} trial {count} never reached the database")


def stored(db: Path) -> dict[str, list[dict]]:
    with sqlite3.connect(db) as conn:
        rows = conn.execute("SELECT subject, session, trial_index, kind, stimulus, data FROM trials "
                            "ORDER BY subject, session, trial_index").fetchall()
    out: dict[str, list[dict]] = {}
    for subject, session, index, kind, stimulus, data in rows:
        out.setdefault(subject, []).append({"session": session, "trial_index": index, "kind": kind,
                                            "stimulus": stimulus, "data": json.loads(data)})
    return out


def test_every_participant_finishes_with_a_completion_code(study):
    codes = study["codes"]
    assert set(codes) == {"alice", "bob", "carol"} and len(set(codes.values())) == 3
    with sqlite3.connect(study["db"]) as conn:
        rows = dict(conn.execute("SELECT subject, completion_code FROM subjects WHERE finished_at IS NOT NULL"))
    assert rows == codes


def test_a_failed_quiz_loops_back_to_the_instructions(study):
    for subject, rounds in (("alice", 1), ("bob", 2), ("carol", 1)):
        trials = study["trials"][subject]
        instructions = [t for t in trials if t["kind"] == "instructions"]
        quizzes = [t for t in trials if t["kind"] == "quiz"]
        assert len(instructions) == rounds and len(quizzes) == 3 * rounds, subject
        assert [t["passed"] for t in quizzes[-3:]] == [True] * 3
        if rounds == 2:
            assert [t["passed"] for t in quizzes[:3]] == [False, True, True]
            assert [t["kind"] for t in trials].count("quiz_feedback") == 1


def test_the_database_holds_exactly_the_trials_the_browsers_ran(study):
    db = stored(study["db"])
    assert set(db) == {"alice", "bob", "carol"}
    for subject, trials in study["trials"].items():
        ran = [t for t in trials if t["kind"] not in NOT_SENT]
        assert [(r["trial_index"], r["kind"]) for r in db[subject]] == [(t["trial_index"], t["kind"]) for t in ran]
        assert [r["data"] for r in db[subject]] == ran  # every field as jsPsych recorded it
        assert {r["session"] for r in db[subject]} == {1}
        shown = [t["stimulus_name"] for t in trials if t["kind"] == "response"]
        with sqlite3.connect(study["db"]) as conn:
            plan = json.loads(conn.execute("SELECT plan FROM subjects WHERE subject = ?", (subject,)).fetchone()[0])
        assert shown == plan["order"] and len(shown) == 2  # the subject's own list, in the recorded order


def test_the_lists_are_balanced_across_participants(study):
    with sqlite3.connect(study["db"]) as conn:
        lists = [r[0] for r in conn.execute("SELECT list_index FROM subjects ORDER BY created_at")]
    assert lists == [0, 1, 0]  # two lists of two test stimuli: each new subject gets the least-used one


def test_killing_the_server_mid_session_loses_no_completed_trial(study):
    assert study["down_while"] == ["response 2"] and study["outbox_while_down"] >= 1
    alice = stored(study["db"])["alice"]
    responses = [r for r in alice if r["kind"] == "response"]
    assert len(responses) == 2 and all(r["data"]["goals_0"] == ["approach other"] for r in responses)
    attention = [r for r in alice if r["kind"] == "attention"]
    assert len(attention) == 1 and attention[0]["data"]["passed"]


def test_the_report_records_what_was_clicked(study):
    for subject, answers in study["answers"].items():
        for t in (t for t in study["trials"][subject] if t["kind"] == "response"):
            labels = study_labels(study)
            assert t["goals_0"] == [labels[g] for g in answers.goals[0]]
            assert t["goals_1"] == [labels[g] for g in answers.goals[1]]
            assert t["relationship"] == answers.relationship
            assert t["strength_0"] == {"0": 1, "same": 0, "1": -1}[answers.stronger]


class UniformCue:
    def predict(self, stim):
        import numpy as np

        from flatland_ppl.evaluation.targets import Judgement

        return Judgement(np.full((2, 12), 1 / 12), np.full(3, 1 / 3), np.full(3, 1 / 3))


def study_labels(study) -> list[str]:
    from flatland_ppl.vocabulary import GENERIC_LABELS

    return list(GENERIC_LABELS)


def test_export_excludes_the_inattentive_and_evaluate_reads_the_csv(study, tmp_path, monkeypatch, capsys):
    out = tmp_path / "humans.csv"
    assert main(["experiment", "export", str(study["db"]), "--out", str(out), "--min-minutes", "0", "-q"]) == 0
    responses = load_human_csv(out)
    assert set(responses.subjects) == {"alice", "bob"} and not responses.synthetic
    assert len(responses.responses) == 4  # two test stimuli each; practice is not exported
    excluded = out.with_name("humans.exclusions.csv").read_text().splitlines()
    carol = next(line for line in excluded if line.startswith("carol,"))
    assert ",0,failed 1 attention check," in carol
    text = out.read_text()
    assert str(study["root"]) not in text and "/tmp" not in text  # no machine paths

    import flatland_ppl.evaluation.cues

    monkeypatch.setattr(flatland_ppl.evaluation.cues, "load_cue_models", lambda folder: {
        name: UniformCue() for name in ("cue1", "cue2", "cue3")})  # GSPI is what runs; the cue models are not
    generate(tmp_path / "train", n=2, seed=32, config=TINY, workers=1, progress=False)
    cues = tmp_path / "cues"
    cues.mkdir()
    (cues / "cues.json").write_text(json.dumps({"format": "flatland-cue-models", "version": 1, "train_dir": str(
        tmp_path / "train"), "stimuli": ["stim_00000.npz", "stim_00001.npz"]}))
    evaluation = tmp_path / "evaluation"
    code = main(["evaluate", "--test", str(study["root"] / "stimuli"), "--cues", str(cues), "--humans", str(out),
                 "--out", str(evaluation), "--simulations", "4", "--depth", "2", "--workers", "1", "-q"])
    assert code == 0, capsys.readouterr().err
    table = json.loads((evaluation / "table1.json").read_text())
    assert table["humans"]["n_subjects"] == 2 and not table["humans"]["synthetic"]
    assert table["humans"]["label"] == "humans"


def test_jspsych_data_of_a_static_host_exports_the_same_responses(study, tmp_path):
    """The same site on a plain static host saves jsPsych's own JSON ("Download my data"); exported, it gives the
    rows the database gives."""
    files = []
    for subject, trials in study["trials"].items():
        files.append(tmp_path / f"flatland_{subject}.json")
        files[-1].write_text(json.dumps(trials))
    from_db, from_json = tmp_path / "db.csv", tmp_path / "json.csv"
    assert main(["experiment", "export", str(study["db"]), "--out", str(from_db), "--min-minutes", "0", "-q"]) == 0
    assert main(["experiment", "export", *map(str, files), "--out", str(from_json), "--min-minutes", "0", "-q"]) == 0
    assert from_db.read_text().splitlines()[1:] == from_json.read_text().splitlines()[1:]
    import csv

    def included(path):
        with open(path, newline="") as fh:
            return {r["subject"]: (r["included"], r["reasons"]) for r in csv.DictReader(fh)}

    assert included(from_db.with_name("db.exclusions.csv")) == included(from_json.with_name("json.exclusions.csv"))
    assert included(from_db.with_name("db.exclusions.csv"))["carol"] == ("0", "failed 1 attention check")


def test_a_static_host_with_ratings_and_explanations(small_site, tmp_path):
    """The site on a plain static host (no api/): the page runs by itself, asks for the optional ratings and
    explanations, and offers jsPsych's data, which exports to the CSV with those as extra columns."""
    import functools
    import http.server
    import threading

    from playwright.sync_api import sync_playwright

    site = tmp_path / "site"
    build_site([small_site["stimuli"]], site, BuildOptions(per_subject=2, practice=1, attention_checks=0, seed=4,
                                                           ratings=True, explanation=True), progress=False)

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(site)))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    answers = Answers(ratings=tuple(range(0, 120, 10)), explanation='It "chased" the ball, then stopped.')
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium(), headless=True,
                                        args=["--autoplay-policy=no-user-gesture-required"])
            page = browser.new_page(accept_downloads=True)
            code = take_part(page, f"http://127.0.0.1:{httpd.server_port}/?subject=dora", answers)
            assert code.startswith("FL")
            with page.expect_download() as download:
                page.click("text=Download my data")
            saved = tmp_path / download.value.suggested_filename
            download.value.save_as(saved)
            browser.close()
    finally:
        httpd.shutdown()
    trials = json.loads(saved.read_text())
    assert saved.name == "flatland_dora.json" and {t["hosting"] for t in trials} == {"static"}
    response = next(t for t in trials if t["kind"] == "response")
    assert response["ratings"] == [[min(v, 100) for v in range(0, 120, 10)]] * 2
    assert response["explanation"] == 'It "chased" the ball, then stopped.'
    out = tmp_path / "humans.csv"
    assert main(["experiment", "export", str(saved), "--out", str(out), "--min-minutes", "0", "-q"]) == 0
    responses = load_human_csv(out)
    assert responses.subjects == ("dora",) and len(responses.responses) == 2
    import csv

    with open(out, newline="") as fh:
        rows = [r for r in csv.DictReader(line for line in fh if not line.startswith("#"))]
    assert rows[0]["explanation"] == 'It "chased" the ball, then stopped.'
    assert json.loads(rows[1]["ratings"]) == [min(v, 100) for v in range(0, 120, 10)]
