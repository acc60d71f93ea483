"""The experiment's SQLite database: one row per subject (assignment, seed, consent, times, completion code) and
one row per trial, each written in its own transaction.

The database runs in WAL mode with ``synchronous=FULL``: a trial the server has acknowledged is on disk, so
killing the server (or the machine) loses no completed trial. Trials are keyed by (subject, trial_index), so a
browser that re-sends a trial it is not sure was stored (its outbox) stores it once.

Tables::

    study     key, value            the site's study_id and build record (one study per database)
    subjects  subject, list_index, seed, plan (JSON), external_id, user_agent, consent_sha256, consented,
              sessions, created_at, finished_at, completion_code
    trials    subject, session, trial_index, kind, stimulus, data (JSON, jsPsych's record of the trial),
              received_at
"""

from __future__ import annotations

import json
import secrets
import sqlite3
from contextlib import closing
from datetime import datetime, timezone
from pathlib import Path

from flatland_ppl.errors import UsageError
from flatland_ppl.experiment.design import subject_plan, subject_seed

SCHEMA = """
CREATE TABLE IF NOT EXISTS study (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS subjects (
    subject TEXT PRIMARY KEY, list_index INTEGER NOT NULL, seed INTEGER NOT NULL, plan TEXT NOT NULL,
    external_id TEXT, user_agent TEXT, consent_sha256 TEXT, consented INTEGER,
    sessions INTEGER NOT NULL DEFAULT 1, created_at TEXT NOT NULL, finished_at TEXT, completion_code TEXT);
CREATE TABLE IF NOT EXISTS trials (
    subject TEXT NOT NULL REFERENCES subjects(subject), session INTEGER NOT NULL, trial_index INTEGER NOT NULL,
    kind TEXT NOT NULL, stimulus TEXT, data TEXT NOT NULL, received_at TEXT NOT NULL,
    PRIMARY KEY (subject, session, trial_index));
"""


class AlreadyCompleted(UsageError):
    """A participant who finished the study tries to start it again."""


def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def connect(path: Path) -> sqlite3.Connection:
    """A connection with the settings that make each committed trial durable."""
    conn = sqlite3.connect(path, timeout=30, isolation_level=None)
    conn.row_factory = sqlite3.Row
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=FULL")
    conn.execute("PRAGMA foreign_keys=ON")
    return conn


def open_database(path: Path, study: dict) -> None:
    """Create the database for ``study`` (a site's study.json), or check that an existing one belongs to it."""
    path = Path(path)
    if path.exists() and not path.is_file():
        raise UsageError(f"{path}: not a file (give the database file, e.g. responses.sqlite)")
    try:
        with closing(connect(path)) as conn:
            conn.executescript(SCHEMA)
            row = conn.execute("SELECT value FROM study WHERE key = 'study_id'").fetchone()
            if row is None:
                with conn:
                    conn.execute("BEGIN IMMEDIATE")
                    conn.execute("INSERT INTO study VALUES ('study_id', ?), ('study', ?)",
                                 (study["study_id"], json.dumps(study)))
            elif row["value"] != study["study_id"]:
                raise UsageError(f"{path}: this database holds another study ({row['value']}) than the site "
                                 f"({study['study_id']}); give a new --db for a new or rebuilt study")
    except sqlite3.DatabaseError as err:
        raise UsageError(f"{path}: not a usable SQLite database ({err})") from None


def start_subject(path: Path, study: dict, *, external_id: str | None, user_agent: str | None) -> dict:
    """Register a subject (or return the plan of one who has not finished) and give it the least-used list.

    Returns the plan the browser follows: subject, session, seed, list_index, order, attention_after,
    attention_targets. A subject who comes back before finishing (a reloaded page) starts a new session with
    the same plan; the trials of every session are kept (``flatland experiment export`` excludes restarted
    subjects unless told otherwise). A subject who already finished is refused (``UsageError``)."""
    with closing(connect(path)) as conn, conn:
        conn.execute("BEGIN IMMEDIATE")  # one assignment at a time: the counts below stay true until COMMIT
        if external_id:
            row = conn.execute("SELECT * FROM subjects WHERE subject = ?", (external_id,)).fetchone()
            if row is not None:
                if row["finished_at"]:
                    raise AlreadyCompleted(f"participant {external_id} has already completed this study")
                session = row["sessions"] + 1
                conn.execute("UPDATE subjects SET sessions = ? WHERE subject = ?", (session, external_id))
                return {"subject": row["subject"], "session": session, "list_index": row["list_index"],
                        "seed": row["seed"], **json.loads(row["plan"])}
        subject = external_id or f"s{secrets.token_hex(5)}"
        counts = dict.fromkeys(range(len(study["lists"])), 0)
        for r in conn.execute("SELECT list_index, COUNT(*) AS n FROM subjects GROUP BY list_index"):
            counts[r["list_index"]] = r["n"]
        list_index = min(counts, key=lambda i: (counts[i], i))
        seed = subject_seed(study["options"]["seed"], subject)
        plan = subject_plan(study["lists"][list_index], seed=seed,
                            attention_checks=study["options"]["attention_checks"])
        conn.execute("INSERT INTO subjects (subject, list_index, seed, plan, external_id, user_agent, created_at) "
                     "VALUES (?, ?, ?, ?, ?, ?, ?)",
                     (subject, list_index, seed, json.dumps(plan), external_id, user_agent, now()))
    return {"subject": subject, "session": 1, "list_index": list_index, "seed": seed, **plan}


def record_trial(path: Path, trial: dict) -> bool:
    """Store one trial in its own transaction; False if it was stored before (a re-sent trial)."""
    subject, session, index = trial.get("subject"), trial.get("session"), trial.get("trial_index")
    data = trial.get("data")
    if not isinstance(subject, str) or not _integer(index) or not _integer(session) or not isinstance(data, dict):
        raise UsageError("a trial needs 'subject' (text), 'session' and 'trial_index' (integers) and 'data' "
                         "(an object)")
    kind = str(trial.get("kind") or "other")
    stimulus = trial.get("stimulus")
    with closing(connect(path)) as conn, conn:
        conn.execute("BEGIN IMMEDIATE")
        known = conn.execute("SELECT 1 FROM subjects WHERE subject = ?", (subject,)).fetchone()
        if known is None:
            raise UsageError(f"unknown participant {subject!r} (start the session first)")
        cursor = conn.execute("INSERT OR IGNORE INTO trials VALUES (?, ?, ?, ?, ?, ?, ?)",
                              (subject, session, index, kind, None if stimulus is None else str(stimulus),
                               json.dumps(data), now()))
        if kind == "consent":
            conn.execute("UPDATE subjects SET consent_sha256 = ?, consented = ? WHERE subject = ?",
                         (data.get("consent_sha256"), int(bool(data.get("consented"))), subject))
        return cursor.rowcount == 1


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def finish_subject(path: Path, subject: str) -> str:
    """Mark a subject finished and return its completion code (the same code if asked again)."""
    with closing(connect(path)) as conn, conn:
        conn.execute("BEGIN IMMEDIATE")
        row = conn.execute("SELECT completion_code FROM subjects WHERE subject = ?", (subject,)).fetchone()
        if row is None:
            raise UsageError(f"unknown participant {subject!r}")
        if row["completion_code"]:
            return row["completion_code"]
        code = "FL" + secrets.token_hex(4).upper()
        conn.execute("UPDATE subjects SET finished_at = ?, completion_code = ? WHERE subject = ?",
                     (now(), code, subject))
        return code


def read_database(path: Path) -> tuple[dict, list[dict], list[dict]]:
    """(study record, subjects, trials) of a database, each row a dict, trials in (subject, trial_index) order."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{path}: no such database file")
    try:
        with closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True)) as conn:
            conn.row_factory = sqlite3.Row
            row = conn.execute("SELECT value FROM study WHERE key = 'study'").fetchone()
            if row is None:
                raise UsageError(f"{path}: no study record (not made by 'flatland experiment serve')")
            subjects = [dict(r) for r in conn.execute("SELECT * FROM subjects ORDER BY created_at, subject")]
            trials = [dict(r) for r in conn.execute("SELECT * FROM trials ORDER BY subject, session, trial_index")]
    except sqlite3.DatabaseError as err:
        raise UsageError(f"{path}: not a flatland experiment database ({err})") from None
    for s in subjects:
        s["plan"] = json.loads(s["plan"])
    for t in trials:
        t["data"] = json.loads(t["data"])
    return json.loads(row["value"]), subjects, trials


__all__ = ["SCHEMA", "AlreadyCompleted", "connect", "finish_subject", "open_database", "read_database", "record_trial",
           "start_subject"]
