"""``flatland experiment build | serve | export | select``: the paper's web experiment, from stimuli to a CSV."""

from __future__ import annotations

import argparse
from pathlib import Path

from flatland_ppl.cli.experiment_select import add_select
from flatland_ppl.cli.options import HelpFormatter, add_quiet, non_negative, positive
from flatland_ppl.errors import UsageError


def add_experiment(sub) -> None:
    p = sub.add_parser("experiment", help="the human experiment: build the jsPsych site, serve it, export responses, "
                                          "select stimuli", formatter_class=HelpFormatter,
                       description="The paper's web experiment. 'select' chooses stimuli from a generated pool, "
                                   "'build' makes a static jsPsych 8 site of them, 'serve' runs it and stores every "
                                   "trial in SQLite, 'export' writes the CSV that 'flatland evaluate --humans' reads.")
    steps = p.add_subparsers(dest="step", required=True, metavar="STEP")
    add_select(steps)
    _add_build(steps)
    _add_serve(steps)
    _add_export(steps)


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def _add_build(steps) -> None:
    from flatland_ppl.experiment.build import BuildOptions

    d = BuildOptions()
    p = steps.add_parser("build", formatter_class=HelpFormatter,
                         help="a static jsPsych 8 site of the experiment, from stimuli",
                         description="Build the experiment (consent, instructions, three quizzes with a loop back, "
                                     "practice, test trials with the goal / relationship / strength report, "
                                     "attention checks, completion code) as a static site in OUT, with one video "
                                     "per stimulus rendered for people (no labels, colour-blind-safe colours). "
                                     "Serve it with 'flatland experiment serve OUT', or upload it to any static "
                                     "host (then 'export' reads jsPsych's JSON data).")
    p.add_argument("stimuli", type=Path, nargs="+",
                   help="stimulus files (.npz), folders of them, or lists (.txt, e.g. the stimuli.txt of 'select')")
    p.add_argument("--out", type=Path, default=Path("experiment"), help="the site's folder")
    p.add_argument("--per-subject", type=positive(int), default=d.per_subject, help="test stimuli per subject")
    p.add_argument("--practice", type=_non_negative_int, default=d.practice,
                   help="practice stimuli, taken (by --seed) from the stimuli unless --practice-stimuli is given")
    p.add_argument("--practice-stimuli", type=Path, nargs="+", default=None,
                   help="practice stimuli of their own (files, folders or lists)")
    p.add_argument("--attention-checks", type=_non_negative_int, default=d.attention_checks,
                   help="instructed-response checks between test trials")
    p.add_argument("--max-goals", type=positive(int), default=d.max_goals, help="goals a subject may choose per agent")
    p.add_argument("--ratings", action="store_true", help="also ask for a 0-100 rating of every goal per agent")
    p.add_argument("--explanation", action="store_true", help="also ask for a free-text explanation per stimulus")
    p.add_argument("--consent", type=Path, default=None,
                   help="HTML file with your consent text (default: a generic text; use your ethics board's)")
    p.add_argument("--size", type=positive(int), default=d.size, help="video width in pixels")
    p.add_argument("--title", default=d.title, help="the page title")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of the lists and of the choice of practice stimuli")
    add_quiet(p)
    p.set_defaults(run=cmd_build)


def cmd_build(args) -> int:
    from flatland_ppl.experiment.build import BuildOptions, build_site

    if args.consent is not None and not args.consent.is_file():
        raise UsageError(f"--consent {args.consent}: no such file")
    options = BuildOptions(per_subject=args.per_subject, practice=args.practice,
                           attention_checks=args.attention_checks, max_goals=args.max_goals, ratings=args.ratings,
                           explanation=args.explanation, seed=args.seed, size=args.size, title=args.title)
    study = build_site(args.stimuli, args.out, options, practice_sources=args.practice_stimuli,
                       consent=args.consent, progress=not args.quiet)
    tests = [s for s in study["stimuli"] if s["role"] == "test"]
    print(f"wrote {args.out}: {len(tests)} test and {len(study['practice'])} practice stimuli, "
          f"{len(study['lists'])} lists of {args.per_subject} (each stimulus in "
          f"{len(study['lists']) * args.per_subject // len(tests)}), study {study['study_id']}")
    print(f"run it: flatland experiment serve {args.out} --db responses.sqlite")
    return 0


def _add_serve(steps) -> None:
    p = steps.add_parser("serve", formatter_class=HelpFormatter,
                         help="serve a built experiment and store every trial in a SQLite database",
                         description="Serve the site and its API: subjects are assigned the least-used list, "
                                     "each trial is written to the database in its own transaction as it finishes "
                                     "(kill the server at any time: no completed trial is lost; the browser "
                                     "re-sends what was not acknowledged). Ctrl-C stops.")
    p.add_argument("site", type=Path, help="the folder 'flatland experiment build' wrote")
    p.add_argument("--db", type=Path, default=Path("responses.sqlite"), help="SQLite database (created if new)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0: every interface)")
    p.add_argument("--port", type=positive(int), default=8000, help="port")
    add_quiet(p)
    p.set_defaults(run=cmd_serve)


def cmd_serve(args) -> int:
    from flatland_ppl.experiment.server import serve

    serve(args.site, args.db, host=args.host, port=args.port)
    return 0


def _add_export(steps) -> None:
    from flatland_ppl.experiment.export import Exclusions

    d = Exclusions()
    p = steps.add_parser("export", formatter_class=HelpFormatter,
                         help="the human CSV for 'flatland evaluate --humans', from the database or jsPsych JSON",
                         description="Write the responses of the included participants as the human CSV "
                                     "(flatland_ppl/evaluation/humans.py) and every participant with the reasons "
                                     "of exclusion to OUT's .exclusions.csv. Exclusions: no consent, not finished, "
                                     "restarted, too many rounds of the quizzes, failed attention checks, duration.")
    p.add_argument("sources", type=Path, nargs="+",
                   help="the server's database (.sqlite), or jsPsych JSON data files (.json) of a static host")
    p.add_argument("--out", type=Path, default=Path("humans.csv"), help="CSV to write")
    p.add_argument("--exclusions", type=Path, default=None,
                   help="exclusions CSV to write (default: OUT with .exclusions.csv)")
    p.add_argument("--max-quiz-attempts", type=positive(int), default=d.max_quiz_attempts,
                   help="rounds of instructions and quizzes allowed")
    p.add_argument("--max-attention-failures", type=_non_negative_int, default=d.max_attention_failures,
                   help="failed attention checks allowed")
    p.add_argument("--min-minutes", type=non_negative, default=d.min_minutes, help="shortest duration kept")
    p.add_argument("--max-minutes", type=non_negative, default=d.max_minutes, help="longest duration kept (0: any)")
    p.add_argument("--keep-restarted", action="store_true",
                   help="keep participants who reloaded the page (their last session)")
    add_quiet(p)
    p.set_defaults(run=cmd_export)


def cmd_export(args) -> int:
    from flatland_ppl.experiment.export import Exclusions, export_responses

    rules = Exclusions(max_quiz_attempts=args.max_quiz_attempts, max_attention_failures=args.max_attention_failures,
                       min_minutes=args.min_minutes, max_minutes=args.max_minutes or None,
                       keep_restarted=args.keep_restarted)
    result = export_responses(args.sources, args.out, rules=rules, exclusions_path=args.exclusions)
    print(f"wrote {result['csv']}: {result['included']} of {result['participants']} participants, "
          f"{result['rows']} rows; exclusions in {result['exclusions']}")
    for r in result["report"]:
        if not r["included"]:
            print(f"  excluded {r['subject']}: {r['reasons']}")
    return 0


__all__ = ["add_experiment", "cmd_build", "cmd_export", "cmd_serve"]
