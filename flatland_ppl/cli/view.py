"""``flatland view``: the results viewer of an inference run (one self-contained HTML page)."""

from __future__ import annotations

from pathlib import Path

from flatland_ppl.cli.options import HelpFormatter, add_quiet


def add_view(sub) -> None:
    p = sub.add_parser("view", help="the results viewer of an inference run: one self-contained HTML page",
                       formatter_class=HelpFormatter,
                       description="Write RUN/view.html, one HTML page with nothing external (open it in any "
                                   "browser, offline): the video with each agent's goal posterior over time under "
                                   "it and a cursor that follows the playback (click or drag a chart to seek), each "
                                   "agent's final goal labels, the relationship and the strength difference, and "
                                   "the ground truth when the stimulus has it. Prints the path written. "
                                   "'flatland infer' writes the same page unless given --no-view.")
    p.add_argument("run_dir", metavar="RUN", type=Path, help="result folder of 'flatland infer' (its --out)")
    p.add_argument("--stimulus", type=Path, default=None,
                   help="the stimulus file (.npz, or stream .jsonl) the run was computed from (default: the one "
                        "summary.json records, looked for as recorded, in RUN and beside it; checked by its sha256)")
    p.add_argument("--out", type=Path, default=None, help="the page to write (default: RUN/view.html)")
    add_quiet(p)
    p.set_defaults(run=cmd_view)


def cmd_view(args) -> int:
    from flatland_ppl.results.viewer import write_viewer

    print(write_viewer(args.run_dir, stimulus=args.stimulus, out=args.out))
    return 0


__all__ = ["add_view", "cmd_view"]
