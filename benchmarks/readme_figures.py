"""The README's measured figures, written from the results files in benchmarks/results/ (none typed by hand).

Each figure stands in README.md between ``<!-- figure:NAME -->`` and ``<!-- /figure -->``; NAME is one of ``FIGURES``
below, whose function writes the region's text from its results file, with the commit and date of the
measurement (or the note that the file was saved before results recorded them). Whether a result is still fresh
is in benchmarks/RESULTS.md (``benchmarks/report.py``, which also runs this), not in the README.

    .venv/bin/python benchmarks/readme_figures.py           rewrite the README's figure regions
    .venv/bin/python benchmarks/readme_figures.py --check   exit status 1 when a region differs from its results
"""

import argparse
import re
import statistics
import sys
from pathlib import Path

import results_io
from results_io import load_result

README = Path(__file__).resolve().parent.parent / "README.md"
REGION = re.compile(r"<!-- figure:(?P<name>[\w-]+) -->(?P<text>.*?)<!-- /figure -->", re.DOTALL)
SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def measured(r: dict) -> str:
    """When ``r`` was measured: its commit and date, or that it was saved before results recorded them."""
    p = r.get("provenance") or {}
    if not p.get("commit"):
        return "commit not recorded: measured before results recorded it"
    dirty = " with uncommitted changes" if p.get("dirty") else ""
    return f"measured at `{p['commit'][:7]}`{dirty}, {p['date'][:10]}"


def cores(r: dict) -> int | None:
    p = (r.get("provenance") or {}).get("machine") or {}
    if p.get("cores"):
        return p["cores"]
    m = re.search(r"(\d+) cores", r.get("machine", ""))
    return int(m.group(1)) if m else None


def duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{int(seconds // 60)} min {round(seconds % 60)} s"


def r2(x: float) -> str:
    """A rate or correlation as the README writes it: .78."""
    return f"{x:.2f}".replace("0.", ".", 1) if 0 <= x < 1 else f"{x:.2f}"


def sci(x: float) -> str:
    """5 × 10⁻⁸."""
    mantissa, exponent = f"{x:.0e}".split("e")
    return f"{mantissa} × 10{str(int(exponent)).translate(SUPERSCRIPT)}"


def missing(script: str) -> str:
    return f"not measured yet: `.venv/bin/python benchmarks/{script}`"


def fresh_clone(r):
    if r is None:
        return (f"Its time from a fresh clone, and `make test`'s, are {missing('fresh_clone.py')} measures "
                "them.")
    cache = "warm" if r.get("pip_cache_warm") else "empty"
    text = (f"On a fresh clone of {r['commit']} it took {duration(r['demo_seconds'])} on {cores(r)} cores, set-up "
            f"and the C build included (pip's cache {cache})")
    if "test_seconds" in r:
        t = r.get("tests", {})
        counts = ", ".join(f"{t[k]} {k}" for k in ("passed", "failed", "errors", "skipped") if t.get(k))
        text += f"; `make test` took {duration(r['test_seconds'])} there ({counts or 'no tests counted'})"
    return text + f" (`benchmarks/fresh_clone.py`, {measured(r)})."


def _smc_runs(r):
    fast = next(x for x in r["runs"] if not x.get("video_speed"))
    live = next((x for x in r["runs"] if x.get("video_speed") and x["prune_margin"] == fast["prune_margin"]
                 and x["simulations"] == fast["simulations"]), None)
    return fast, live


def _model(r):
    return "the default model file" if r.get("model") == "models/gspi_robust.py" else f"`{r.get('model')}`"


def smc_keeps_up(r):
    if r is None:
        return f"Its speed is {missing('bench_smc.py')}"
    fast, live = _smc_runs(r)
    video = r["video_steps_per_second"]
    lead = "It keeps up with the video" if fast["steps_per_second"] >= video else "It does not keep up with the video"
    text = (f"{lead}: on {cores(r)} cores, with {_model(r)}, it processes the default stimulus's decision steps at "
            f"{fast['steps_per_second']:.0f} per second (the video plays {video:.0f}")
    if live:
        text += f"; fed at video speed it finishes {live['final_latency_seconds']:.1f} s after the last frame"
    return text + f"; {measured(r)}"


def smc_queries(r):
    if r is None:
        return "some of them"
    fast, _ = _smc_runs(r)
    return f"{100 * fast['online_query_fraction']:.0f} % of them on the demo ({measured(r)})"


def pruning(r):
    if r is None:
        return f"What this changes is {missing('pruning.py')}."
    m = r["margins"][next(k for k in r["margins"] if float(k) == r["default_margin"])]
    change = max(m["max_abs_timeline_change"], m["max_abs_final_marginal_change"])
    pruned, full = r["smc_pruned_max_abs_error"], r["smc_full_max_abs_error"]
    return (f"On {r['n']} held-out test stimuli, with `{r.get('model', 'models/gspi.py')}` (`benchmarks/pruning.py`), "
            f"the exact posterior with this pruning stays within {sci(m['median_abs_timeline_change'])} of the "
            f"unpruned one at every step on the median stimulus, but pruning is not safe everywhere: a dropped "
            f"hypothesis never comes back, and on {m['map_lost']} of the {r['n']} stimuli the final MAP hypothesis "
            f"was among those dropped (the largest change of a marginal: {change:.2f}). SMC with 1000 particles "
            f"stays within {pruned['median']:.3f} of the exact goal posterior at every step on the median stimulus "
            f"({pruned['max']:.2f} on the worst; {full['median']:.3f} and {full['max']:.2f} without pruning), "
            f"{measured(r)}.")


def scene_families(r):
    if r is None:
        return missing("scene_families.py")
    one, two = (r["objects"][k]["judges"]["gspi"] for k in ("1", "2"))
    text = (f"on {r['objects']['2']['n_test']} two-object stimuli GSPI's goal accuracy is {r2(two['goal_accuracy'])} "
            f"and relation {r2(two['relation_accuracy'])}, beside {r2(one['goal_accuracy'])} and "
            f"{r2(one['relation_accuracy'])} on one object")
    if r.get("chase"):
        text += (f"; the avoiding agent of {r['chase']['n']} chases is recognised on "
                 f"{r2(r['chase']['avoider_accuracy'])}")
    return text + f"; `benchmarks/scene_families.py`, {measured(r)}"


def fuzz(r):
    if r is None:
        return missing("fuzz.py")
    kinds = r["kinds"].values()
    return (f"{sum(t['uncaught'] for t in kinds)} tracebacks and {sum(t['hang'] for t in kinds)} hangs in "
            f"{sum(t['n'] for t in kinds):,} mutated inputs; {measured(r)}")


def defects(r):
    if r is None:
        return missing("defects.py")
    return (f"{r['failed_before']} of {r['n']} cases fail on the code before the fixes ({r['before']}), "
            f"{r['refused_after']} of {r['n']} are refused at {r['after']}; {measured(r)}")


def speed(r):
    if r is None:
        return f"the compiled inner loop's speed is {missing('bench_speed.py')}"
    inf, smc, gen = r["infer_seconds"], r["smc_no_pruning"], r["generator_seconds"]
    warm = inf["after_warm_compile_cache"]
    rounds = r.get("rounds", 1)  # results from before the rounds: one run of each, the generator's mean
    middle = statistics.median if rounds > 1 else (lambda v: sum(v) / len(v))
    g_before, g_after = (middle(gen[k]) for k in ("before", "after"))
    after = smc["after"]["steps_per_second"]
    return (f"`flatland infer` on the demo takes {warm:.0f} s instead of {inf['before']:.0f} s on {r['workers']} "
            f"cores ({inf['after_cold_compile_cache']:.0f} s with a cold compilation cache; the target of 5 s is "
            f"{'met' if warm <= 5 else 'not met'}), online SMC without pruning does {after:.0f} decision steps per "
            f"second instead of {smc['before']['steps_per_second']:.0f} ({after / 10:.1f}× the video), the "
            f"generator is {g_before / g_after:.1f} times faster (`benchmarks/bench_speed.py`: {r['before']} against "
            f"{r['after']}{f', medians of {rounds} rounds' if rounds > 1 else ''}, {measured(r)})")


def grid_speed(r):
    if r is None:
        return missing("bench_grid.py")
    target = r.get("target_ratio")  # not in results saved before the target was recorded
    verdict = "" if target is None else (f", against a target of at most {target:g} ×: "
                                         f"{'met' if r['ratio'] <= target else 'not met'}")
    return (f"{r['ratio']:.2f} × the paper's `flatland infer` on the demo{verdict}; `benchmarks/bench_grid.py`, "
            f"{measured(r)}")


def smc_status(r):
    if r is None:
        return f"its speed is {missing('bench_smc.py')}"
    fast, _ = _smc_runs(r)
    video = r["video_steps_per_second"]
    verb = "keeps up with" if fast["steps_per_second"] >= video else "falls behind"
    return (f"{verb} the video with {_model(r)} and planner ({fast['steps_per_second']:.0f} decision steps per "
            f"second on {cores(r)} cores against the video's {video:.0f}; `benchmarks/bench_smc.py`, {measured(r)})")


def smc_unpruned(r):
    if r is None:
        return f"its speed without pruning is {missing('bench_speed.py')}"
    smc = r["smc_no_pruning"]
    return (f"without pruning it did {smc['before']['steps_per_second']:.0f} steps per second at {r['before']} and "
            f"does {smc['after']['steps_per_second']:.0f} at {r['after']} (`benchmarks/bench_speed.py`, {measured(r)})")


FIGURES = {  # region name -> (results file, the function writing the region's text from it, None if missing)
    "fresh_clone": ("fresh_clone", fresh_clone),
    "smc_keeps_up": ("smc_speed", smc_keeps_up),
    "smc_queries": ("smc_speed", smc_queries),
    "pruning": ("pruning", pruning),
    "scene_families": ("scene_families", scene_families),
    "fuzz": ("fuzz", fuzz),
    "defects": ("defects", defects),
    "speed": ("speed", speed),
    "grid_speed": ("grid_speed", grid_speed),
    "smc_status": ("smc_speed", smc_status),
    "smc_unpruned": ("speed", smc_unpruned),
}


def region_text(name: str) -> str:
    result, write = FIGURES[name]
    return write(load_result(result))


def render(text: str) -> str:
    """``text`` (the README) with every figure region rewritten from its results file."""
    def one(m):
        if m.group("name") not in FIGURES:
            raise SystemExit(f"README.md: unknown figure region {m.group('name')!r} (known: {', '.join(FIGURES)})")
        return f"<!-- figure:{m.group('name')} -->{region_text(m.group('name'))}<!-- /figure -->"
    return REGION.sub(one, text)


def regions(text: str) -> dict[str, str]:
    return {m.group("name"): m.group("text") for m in REGION.finditer(text)}


def write(readme: Path = README) -> bool:
    """Rewrite the figure regions of ``readme``; True when something changed."""
    text = readme.read_text()
    new = render(text)
    if new != text:
        readme.write_text(new)
    return new != text


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 when a region is not as written")
    args = parser.parse_args(argv)
    text = README.read_text()
    differ = [name for name, now in regions(text).items() if now != region_text(name)]
    absent = sorted(set(FIGURES) - set(regions(text)))
    if args.check:
        for name in differ:
            print(f"README.md: figure {name} differs from benchmarks/results/{FIGURES[name][0]}.json")
        for name in absent:
            print(f"README.md: figure {name} has no region")
        return 1 if differ or absent else 0
    if write():
        print(f"rewrote README.md figures: {', '.join(differ)}")
    for name in absent:
        print(f"README.md: figure {name} has no region")
    for name in sorted({FIGURES[n][0] for n in regions(text)}):
        s = results_io.state(name)
        if s.state != "fresh":
            print(f"note: the README's figures from {name}.json are {s.state}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
