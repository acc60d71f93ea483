"""``flatland experiment serve``: the built site, and an API that assigns subjects and stores every trial.

A Flask application served by waitress (a production WSGI server, pure Python). Routes::

    GET  /, /<file>       the static site (index.html, experiment.js, config.js, lib/, videos/)
    POST /api/start       {subject?, study_id, user_agent} -> the subject's plan (list, seed, order, checks);
                          409 if that subject already completed the study, 400 if the site is another study's
    POST /api/trial       {subject, session, trial_index, kind, stimulus, data} -> stored in one transaction
    POST /api/finish      {subject} -> {completion_code}
    GET  /api/status      counts of subjects (started, finished) and trials, for the experimenter

Each request opens the database, writes in one transaction (``flatland_ppl.experiment.database``) and closes it;
nothing is held in memory, so the server can be killed and restarted at any time.
"""

from __future__ import annotations

from contextlib import closing
from pathlib import Path

from flatland_ppl.errors import FlatlandError, UsageError
from flatland_ppl.experiment.build import load_study
from flatland_ppl.experiment.database import (
    AlreadyCompleted,
    connect,
    finish_subject,
    open_database,
    record_trial,
    start_subject,
)

MAX_REQUEST_BYTES = 1_000_000


def create_app(site: Path, db: Path):
    """The Flask application serving ``site`` and writing to ``db`` (created for the site's study if new)."""
    from flask import Flask, jsonify, request, send_from_directory

    site, db = Path(site).resolve(), Path(db)
    study = load_study(site)
    open_database(db, study)
    app = Flask("flatland_experiment", static_folder=None)
    app.config["MAX_CONTENT_LENGTH"] = MAX_REQUEST_BYTES

    def body() -> dict:
        data = request.get_json(silent=True)
        if not isinstance(data, dict):
            raise UsageError("the request body must be a JSON object")
        return data

    @app.errorhandler(FlatlandError)
    def refused(err):
        status = 409 if isinstance(err, AlreadyCompleted) else 400
        return jsonify(error=str(err)), status

    @app.post("/api/start")
    def start():
        data = body()
        if data.get("study_id") not in (None, study["study_id"]):
            raise UsageError(f"this page belongs to study {data.get('study_id')}, the server runs study "
                             f"{study['study_id']}; reload the page")
        external = data.get("subject")
        if external is not None and (not isinstance(external, str) or not external.strip() or len(external) > 100):
            raise UsageError("the participant id must be 1 to 100 characters of text")
        plan = start_subject(db, study, external_id=external.strip() if external else None,
                             user_agent=str(data.get("user_agent", ""))[:500])
        return jsonify(plan)

    @app.post("/api/trial")
    def trial():
        stored = record_trial(db, body())
        return jsonify(stored=stored)

    @app.post("/api/finish")
    def finish():
        subject = body().get("subject")
        if not isinstance(subject, str):
            raise UsageError("'subject' must be text")
        return jsonify(completion_code=finish_subject(db, subject))

    @app.get("/api/status")
    def status():
        with closing(connect(db)) as conn:
            started = conn.execute("SELECT COUNT(*) FROM subjects").fetchone()[0]
            finished = conn.execute("SELECT COUNT(*) FROM subjects WHERE finished_at IS NOT NULL").fetchone()[0]
            trials = conn.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
        return jsonify(study_id=study["study_id"], started=started, finished=finished, trials=trials)

    @app.get("/")
    def index():
        return send_from_directory(site, "index.html", max_age=0)

    @app.get("/<path:name>")
    def static_file(name: str):
        return send_from_directory(site, name, max_age=0)

    @app.after_request
    def no_cache(response):
        if request.path.startswith("/api/"):
            response.headers["Cache-Control"] = "no-store"
        return response

    return app


def serve(site: Path, db: Path, *, host: str = "127.0.0.1", port: int = 8000, threads: int = 8) -> None:
    """Serve until interrupted (waitress)."""
    import waitress

    app = create_app(site, db)
    print(f"serving {site} on http://{host}:{port}/ (responses in {db}; Ctrl-C stops)", flush=True)
    waitress.serve(app, host=host, port=port, threads=threads, ident="flatland", _quiet=True)


__all__ = ["MAX_REQUEST_BYTES", "create_app", "serve"]
