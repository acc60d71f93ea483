"""``flatland experiment export``: the human-response CSV that ``flatland evaluate --humans`` reads, from the
server's database or from jsPsych's own JSON data (a study hosted elsewhere from the same static site).

Exclusions (each documented option; every subject and the reasons are written to the exclusions CSV):

* did not consent, or did not finish (no completion: the server's ``finished_at``; in JSON, no completion code);
* restarted the study (a reloaded page: more than one session), unless ``keep_restarted``;
* needed more than ``max_quiz_attempts`` rounds of the instructions and the three quizzes;
* failed any attention check (``max_attention_failures``, default 0);
* took less than ``min_minutes`` or more than ``max_minutes`` (first to last trial).

Practice trials are never exported. A subject's rows follow ``flatland_ppl.evaluation.humans``: two rows per
stimulus (agent 0 and agent 1), the same relationship, opposite strengths; the ratings and explanations (when the
study asked for them) ride along as extra columns.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from flatland_ppl.errors import UsageError
from flatland_ppl.evaluation.humans import COLUMNS, parse_human_csv
from flatland_ppl.experiment.database import read_database
from flatland_ppl.physics.files import atomic_open
from flatland_ppl.vocabulary import GENERIC_LABELS, RELATIONS

EXTRA_COLUMNS = ("position", "rt_ms", "ratings", "explanation")
EXCLUSION_COLUMNS = ("subject", "included", "reasons", "minutes", "quiz_attempts", "attention_failures",
                     "responses", "sessions", "list_index", "completion_code")


@dataclass(frozen=True)
class Exclusions:
    """The rules of exclusion (see the module docstring)."""

    max_quiz_attempts: int = 3
    max_attention_failures: int = 0
    min_minutes: float = 3.0
    max_minutes: float | None = 60.0
    keep_restarted: bool = False


@dataclass
class Session:
    """One subject's trials as the export sees them, from either source."""

    subject: str
    trials: list[dict]
    finished: bool
    sessions: int
    minutes: float | None
    list_index: int | None = None
    completion_code: str | None = None


# ------------------------------------------------------------------------------------------------ sources


def _minutes(start: str | None, end: str | None, where: str) -> float | None:
    if not start or not end:
        return None
    try:
        return (datetime.fromisoformat(end) - datetime.fromisoformat(start)).total_seconds() / 60
    except (TypeError, ValueError):
        raise UsageError(f"{where}: the times {start!r} and {end!r} are not ISO 8601 timestamps") from None


def sessions_from_database(path: Path) -> list[Session]:
    _, subjects, trials = read_database(path)
    out = []
    for s in subjects:
        mine = [t for t in trials if t["subject"] == s["subject"]]
        last = max((t["session"] for t in mine), default=1)
        chosen = [t["data"] for t in mine if t["session"] == last]
        out.append(Session(s["subject"], chosen, bool(s["finished_at"]), int(s["sessions"]),
                           _minutes(s["created_at"], s["finished_at"], f"{path}: participant {s['subject']}"),
                           s["list_index"], s["completion_code"]))
    return out


def sessions_from_jspsych(paths: Sequence[Path]) -> list[Session]:
    """jsPsych's JSON data (``jsPsych.data.get().json()``, as the site's "Download my data" saves it): one array of
    trials per file, or several subjects' trials in one array; trials carry ``subject`` and ``session``."""
    by_subject: dict[str, dict[int, list[dict]]] = {}
    for path in paths:
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise UsageError(f"{path}: no such file") from None
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            raise UsageError(f"{path}: not jsPsych JSON data ({err})") from None
        if not isinstance(data, list) or not all(isinstance(t, dict) for t in data):
            raise UsageError(f"{path}: jsPsych data must be a JSON array of trial objects")
        for number, t in enumerate(data):
            if not isinstance(t.get("subject"), str):
                raise UsageError(f"{path}: trial {number} has no 'subject' (not data of a flatland experiment)")
            session = t.get("session", 1)
            by_subject.setdefault(t["subject"], {}).setdefault(session, []).append(t)
    out = []
    for subject, sessions in by_subject.items():
        last = max(sessions)
        trials = sorted(sessions[last], key=lambda t: t.get("trial_index", 0))
        saving = [t for t in trials if t.get("kind") == "saving"]
        elapsed = max((t.get("time_elapsed", 0) for t in trials), default=0)
        out.append(Session(subject, trials, bool(saving), len(sessions), elapsed / 60000,
                           trials[0].get("list_index"), saving[0].get("completion_code") if saving else None))
    return out


def read_sessions(sources: Sequence[Path]) -> list[Session]:
    """Sessions from one database (``.sqlite``/``.db``) or from jsPsych JSON files (``.json``)."""
    sources = [Path(s) for s in sources]
    if not sources:
        raise UsageError("give a database or jsPsych JSON files to export")
    kinds = {s.suffix.lower() for s in sources}
    if kinds <= {".json"}:
        return sessions_from_jspsych(sources)
    if len(sources) == 1 and kinds <= {".sqlite", ".db", ".sqlite3"}:
        return sessions_from_database(sources[0])
    raise UsageError("give one database (.sqlite) or one or more jsPsych data files (.json), not "
                     + ", ".join(str(s) for s in sources))


# ------------------------------------------------------------------------------------------- exclusions


def _reasons(session: Session, rules: Exclusions) -> tuple[list[str], dict]:
    trials = session.trials
    consent = [t for t in trials if t.get("kind") == "consent"]
    quizzes = [t for t in trials if t.get("kind") == "quiz"]
    attempts = max((t.get("attempt", 1) for t in quizzes), default=0)
    attention = [t for t in trials if t.get("kind") == "attention"]
    failures = sum(1 for t in attention if not t.get("passed"))
    responses = [t for t in trials if t.get("kind") == "response"]
    facts = {"minutes": None if session.minutes is None else round(session.minutes, 2), "quiz_attempts": attempts,
             "attention_failures": failures, "responses": len(responses)}
    reasons = []
    if not consent or not consent[-1].get("consented"):
        reasons.append("did not consent")
    if not session.finished:
        reasons.append("did not finish")
    if session.sessions > 1 and not rules.keep_restarted:
        reasons.append(f"restarted ({session.sessions} sessions)")
    if attempts > rules.max_quiz_attempts:
        reasons.append(f"needed {attempts} rounds of the quizzes (at most {rules.max_quiz_attempts})")
    if failures > rules.max_attention_failures:
        reasons.append(f"failed {failures} attention check{'s' if failures != 1 else ''}")
    if session.minutes is not None:
        if session.minutes < rules.min_minutes:
            reasons.append(f"took {session.minutes:.1f} min (< {rules.min_minutes:g})")
        if rules.max_minutes is not None and session.minutes > rules.max_minutes:
            reasons.append(f"took {session.minutes:.1f} min (> {rules.max_minutes:g})")
    return reasons, facts


def _rows(session: Session) -> list[dict]:
    rows = []
    for t in session.trials:
        if t.get("kind") != "response":
            continue
        where = f"participant {session.subject}, trial {t.get('trial_index')}"
        goals = (t.get("goals_0"), t.get("goals_1"))
        for agent, chosen in enumerate(goals):
            if not isinstance(chosen, list) or not chosen or any(g not in GENERIC_LABELS for g in chosen):
                raise UsageError(f"{where}: goals of agent {agent} are not 1 or more of the 12 labels: {chosen!r}")
        if t.get("relationship") not in RELATIONS:
            raise UsageError(f"{where}: relationship {t.get('relationship')!r} is not one of {', '.join(RELATIONS)}")
        strength = t.get("strength_0")
        if strength not in (-1, 0, 1):
            raise UsageError(f"{where}: strength {strength!r} is not -1, 0 or 1")
        for agent in (0, 1):
            ratings = t.get("ratings")
            rows.append({"stimulus": t.get("stimulus_name"), "subject": session.subject, "agent": agent,
                         "goals": ";".join(goals[agent]), "relationship": t["relationship"],
                         "strength": strength if agent == 0 else -strength, "position": t.get("position"),
                         "rt_ms": t.get("rt"), "ratings": json.dumps(ratings[agent]) if ratings else "",
                         "explanation": t.get("explanation") or ""})
    return rows


def export_responses(sources: Sequence[Path], out: Path, *, rules: Exclusions = Exclusions(),
                     exclusions_path: Path | None = None) -> dict:
    """Write the human CSV (``out``) and the exclusions CSV; returns counts. Nothing is written if no subject is
    left (the message names the reasons)."""
    out = Path(out)
    exclusions_path = Path(exclusions_path) if exclusions_path else out.with_name(f"{out.stem}.exclusions.csv")
    sessions = read_sessions(sources)
    if not sessions:
        raise UsageError(f"{', '.join(map(str, sources))}: no participants yet")
    rows, report = [], []
    for session in sessions:
        reasons, facts = _reasons(session, rules)
        report.append({"subject": session.subject, "included": int(not reasons), "reasons": "; ".join(reasons),
                       **facts, "sessions": session.sessions, "list_index": session.list_index,
                       "completion_code": session.completion_code or ""})
        if not reasons:
            rows.extend(_rows(session))
    included = sum(r["included"] for r in report)
    if not rows:
        why = "; ".join(f"{r['subject']}: {r['reasons']}" for r in report[:5])
        raise UsageError(f"no participant is left after the exclusions ({why})")
    names = ", ".join(Path(s).name for s in sources)
    buffer = io.StringIO()
    buffer.write(f"# responses of {included} participants exported from {names} by flatland experiment export "
                 f"({len(report) - included} excluded: see {exclusions_path.name})\n")
    writer = csv.DictWriter(buffer, fieldnames=[*COLUMNS, *EXTRA_COLUMNS], lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    parse_human_csv(buffer.getvalue(), str(out))  # what flatland evaluate --humans would refuse is never written
    with atomic_open(out, "w", encoding="utf-8", newline="") as fh:
        fh.write(buffer.getvalue())
    table = io.StringIO()
    report_writer = csv.DictWriter(table, fieldnames=EXCLUSION_COLUMNS, lineterminator="\n")
    report_writer.writeheader()
    report_writer.writerows(report)
    with atomic_open(exclusions_path, "w", encoding="utf-8", newline="") as fh:
        fh.write(table.getvalue())
    return {"participants": len(report), "included": included, "excluded": len(report) - included,
            "rows": len(rows), "csv": out, "exclusions": exclusions_path, "report": report}


__all__ = ["EXCLUSION_COLUMNS", "EXTRA_COLUMNS", "Exclusions", "Session", "export_responses", "read_sessions",
           "sessions_from_database", "sessions_from_jspsych"]
