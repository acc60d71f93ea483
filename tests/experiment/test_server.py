"""The server's API without a browser (Flask's test client): assignment to the least-used list, one stored row per
trial however often the browser re-sends it, completion codes, and a one-line refusal of every bad request."""

import json
import sqlite3

import pytest

from flatland_ppl.cli import main
from flatland_ppl.experiment.server import create_app


@pytest.fixture
def client(small_site, tmp_path):
    app = create_app(small_site["site"], tmp_path / "r.sqlite")
    return app.test_client(), tmp_path / "r.sqlite"


def start(client, subject=None, **extra):
    return client.post("/api/start", json={"subject": subject, **extra})


def test_subjects_get_the_least_used_list_and_their_recorded_plan(client, small_site):
    c, db = client
    study = small_site["study"]
    plans = [start(c, f"p{i}").get_json() for i in range(5)]
    assert [p["list_index"] for p in plans] == [0, 1, 0, 1, 0]
    for p in plans:
        assert sorted(p["order"]) == sorted(study["lists"][p["list_index"]]) and p["session"] == 1
    again = start(c, "p1").get_json()  # a reloaded page: same plan, a new session
    assert again["order"] == plans[1]["order"] and again["session"] == 2
    anonymous = start(c).get_json()
    assert anonymous["subject"].startswith("s") and anonymous["list_index"] == 1
    with sqlite3.connect(db) as conn:
        stored = json.loads(conn.execute("SELECT plan FROM subjects WHERE subject = 'p3'").fetchone()[0])
    assert stored["order"] == plans[3]["order"]


def test_a_trial_is_stored_once_however_often_it_is_sent(client):
    c, db = client
    start(c, "p1")
    trial = {"subject": "p1", "session": 1, "trial_index": 3, "kind": "response", "stimulus": "stim_00001",
             "data": {"goals_0": ["help"]}}
    assert c.post("/api/trial", json=trial).get_json() == {"stored": True}
    assert c.post("/api/trial", json=trial).get_json() == {"stored": False}
    with sqlite3.connect(db) as conn:
        assert conn.execute("SELECT COUNT(*), stimulus FROM trials").fetchone() == (1, "stim_00001")
    code = c.post("/api/finish", json={"subject": "p1"}).get_json()["completion_code"]
    assert c.post("/api/finish", json={"subject": "p1"}).get_json()["completion_code"] == code
    refused = start(c, "p1")
    assert refused.status_code == 409 and "already completed" in refused.get_json()["error"]
    assert c.get("/api/status").get_json()["finished"] == 1


@pytest.mark.parametrize("path, body, message", [
    ("/api/trial", {"subject": "nobody", "session": 1, "trial_index": 0, "data": {}}, "unknown participant"),
    ("/api/trial", {"subject": "p1", "trial_index": "0", "data": {}}, "'trial_index' (integers)"),
    ("/api/trial", [1, 2], "must be a JSON object"),
    ("/api/start", {"subject": "p9", "study_id": "another"}, "belongs to study another"),
    ("/api/start", {"subject": "x" * 101}, "1 to 100 characters"),
    ("/api/finish", {"subject": 3}, "'subject' must be text"),
])
def test_bad_requests_get_400_and_one_line(client, path, body, message):
    c, _ = client
    start(c, "p1")
    response = c.post(path, json=body)
    assert response.status_code == 400 and message in response.get_json()["error"]
    assert "\n" not in response.get_json()["error"]


def test_the_site_is_served(client):
    c, _ = client
    page = c.get("/")
    assert page.status_code == 200 and b"experiment.js" in page.data
    assert c.get("/config.js").status_code == 200 and c.get("/lib/jspsych.js").status_code == 200
    assert c.get("/../study.json").status_code == 404


def one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_serve_refuses_what_is_not_a_site_or_another_studys_database(small_site, tmp_path, capsys):
    assert "not a built experiment (no study.json" in one_line_error(
        capsys, ["experiment", "serve", str(tmp_path), "--db", str(tmp_path / "r.sqlite")])
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as conn:
        conn.execute("CREATE TABLE study (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        conn.execute("INSERT INTO study VALUES ('study_id', '0123456789abcdef')")
    assert "holds another study (0123456789abcdef)" in one_line_error(
        capsys, ["experiment", "serve", str(small_site["site"]), "--db", str(other)])
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not a database at all" * 100)
    assert "not a usable SQLite database" in one_line_error(
        capsys, ["experiment", "serve", str(small_site["site"]), "--db", str(junk)])
