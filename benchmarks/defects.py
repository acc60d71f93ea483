"""Issue #15's defects, each reproduced, run against the code before the fixes and against this tree.

Every defect the issue lists (1–10) has one or more cases here: an input made by this tree's own writers and then
broken the way the issue says, and a snippet that reads it the way a user's command does (the loader, the stream
reader, the renderer, a model file traced as ``flatland infer`` traces it, a resumed generator run). A snippet
reports a ``FlatlandError`` as the command line does (one line on stderr, exit status 2). Outcomes:

- ``refused``: exit status 2, one line on stderr naming the input (and the case's reason), no traceback — fixed;
- ``accepted``: exit status 0 (an impossible input taken as valid, or a model file that ended the program);
- ``traceback`` (its last line), ``hang`` (over 20 s) or ``wrong message`` (a one-line error that misses the
  reason): the defect.

``tests/test_defects.py`` runs every case against this tree (all must be ``refused``); this script runs them in
subprocesses against a checkout of the commit before the fixes (default 06d5abd, a git worktree it makes) and
against this tree, and writes both columns to ``benchmarks/results/defects.json`` (and RESULTS.md)::

    .venv/bin/python benchmarks/defects.py [--before 06d5abd]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
LIMIT = 20.0

LOAD = "from flatland_ppl.physics.stimulus import load_stimulus\nload_stimulus({path!r})"
RENDER = "from flatland_ppl.cli import main\nsys.exit(main(['render', {path!r}, '--png', {png!r}]))"
STREAM = ("from flatland_ppl.physics.stream import read_stream\nheader, frames = read_stream({path!r}, follow=False)\n"
          "for _ in frames:\n    pass")
TRACE = ("from flatland_ppl.gspi.model_file import load_model_file\nfrom flatland_ppl.gspi.prepare import prepare\n"
         "from flatland_ppl.gspi.run import prior_grid\nfrom flatland_ppl.physics import default_scene\n"
         "prior_grid(prepare(default_scene(), load_model_file({path!r})))")


def wrapped(body: str) -> str:
    """``body`` with a FlatlandError reported as the command line reports it."""
    return ("import sys\nfrom flatland_ppl.errors import FlatlandError\ntry:\n" + textwrap.indent(body, "    ")
            + "\nexcept FlatlandError as err:\n    print(str(err), file=sys.stderr)\n    sys.exit(2)\n")


@dataclass(frozen=True)
class Case:
    defect: int
    name: str
    make: Callable[[Path], tuple[str, str]]  # folder -> (snippet, a word the refusal must contain)


# -- inputs, made by this tree's writers and then broken ---------------------------------------------------------

def base_stimulus():
    from flatland_ppl.physics import DEFAULT_PARAMS, default_scene, rollout
    from flatland_ppl.physics.stimulus import Stimulus

    scene = default_scene()
    frames = rollout(scene, np.zeros((2, 2), dtype=np.int64), [20.0, 20.0])
    truth = {"strengths": [20.0, 20.0], "goals": [{"type": "on", "entity": "ball", "landmark": "red"},
                                                  {"type": "approach", "entity": "orange"}],
             "alpha": [[0.0, 0.0], [0.0, 0.0]], "seed": 0}
    return Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=frames, ground_truth=truth,
                    metadata={"name": "defect"})


def entries(stim) -> dict:
    from flatland_ppl.physics.stimulus import _meta

    out = {"meta": _meta(stim)}
    out.update({name: np.array(arr) for name, arr in zip(stim.frames._fields, stim.frames)})
    return out


def write_entries(path: Path, data: dict, *, meta_text: str | None = None, raw: dict | None = None) -> Path:
    """An .npz of ``data`` (``meta`` as JSON, or ``meta_text`` verbatim); ``raw`` {name: bytes} replaces members."""
    buf = io.BytesIO()
    arrays = {k: v for k, v in data.items() if k != "meta"}
    arrays["meta"] = np.array(meta_text if meta_text is not None else json.dumps(data["meta"]))
    np.savez(buf, **arrays)
    if raw:
        src = zipfile.ZipFile(io.BytesIO(buf.getvalue()))
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w") as dst:
            for info in src.infolist():
                name = info.filename[:-4]
                dst.writestr(info.filename, raw.get(name, src.read(info.filename)))
        path.write_bytes(out.getvalue())
    else:
        path.write_bytes(buf.getvalue())
    return path


def meta_edit(edit: Callable[[dict], object], *, snippet: str = LOAD, word: str = "") -> Callable:
    def make(folder: Path):
        data = entries(base_stimulus())
        edit(data["meta"])
        path = write_entries(folder / "bad.npz", data, meta_text=_dumps(data["meta"]))
        return snippet.format(path=str(path), png=str(folder / "out.png")), word or path.name

    return make


def array_edit(edit: Callable[[dict], None], word: str = "") -> Callable:
    def make(folder: Path):
        data = entries(base_stimulus())
        edit(data)
        path = write_entries(folder / "bad.npz", data)
        return LOAD.format(path=str(path)), word or path.name

    return make


DEEP = "__deep__"


def _dumps(obj) -> str:
    """JSON of ``obj`` with DEEP as 5,000 nested lists; integers of any length written (the writer's limit off)."""
    limit = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)
    try:
        return json.dumps(obj).replace(json.dumps(DEEP), "[" * 5000 + "]" * 5000)
    finally:
        sys.set_int_max_str_digits(limit)


def huge_header(shape: str, descr: str) -> bytes:
    header = "{'descr': '%s', 'fortran_order': False, 'shape': %s, }" % (descr, shape)
    header = header + " " * (63 - (len(header) + 10) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + b"\x00" * 64


def npy_member(name: str, content: Callable[[bytes], bytes]) -> Callable:
    def make(folder: Path):
        data = entries(base_stimulus())
        buf = io.BytesIO()
        np.save(buf, data[name])
        path = write_entries(folder / "bad.npz", data, raw={name: content(buf.getvalue())})
        return LOAD.format(path=str(path)), path.name

    return make


def flip_in_header(npy: bytes) -> bytes:
    """A quote in the .npy header dictionary turned into another character (one flipped bit: ' -> &)."""
    i = npy.index(b"'descr'")
    return npy[:i] + bytes([npy[i] ^ 0x01]) + npy[i + 1:]


def many_entities(folder: Path):
    from flatland_ppl.physics.stimulus import _meta

    stim = base_stimulus()
    meta = _meta(stim)
    n = 20_000
    side = int(np.ceil(np.sqrt(n)))
    ents = [{**meta["scene"]["entities"][2], "name": f"e{k}", "kind": "object", "radius": 0.01,
             "position": [0.5 + 4.0 * (k % side) / side, 0.5 + 4.0 * (k // side) / side], "velocity": [0.0, 0.0]}
            for k in range(n)]
    meta["scene"]["entities"] = meta["scene"]["entities"][:2] + ents
    meta["n_entities"] = n + 2
    start = np.array([e["position"] for e in meta["scene"]["entities"]])
    frames = stim.frames.positions.shape[0]
    data = {"meta": meta, "positions": np.repeat(start[None], frames, 0), "velocities": np.zeros((frames, n + 2, 2)),
            "angles": np.zeros((frames, n + 2)), "angular_velocities": np.zeros((frames, n + 2)),
            "attached": np.full((frames, 2), -1, dtype=np.int64)}
    path = write_entries(folder / "bad.npz", data)
    return LOAD.format(path=str(path)), path.name


def stream_edit(edit: Callable[[list[str]], None]) -> Callable:
    def make(folder: Path):
        from flatland_ppl.physics.stream import write_stream

        path = write_stream(folder / "bad.jsonl", base_stimulus())
        lines = path.read_text().splitlines()
        edit(lines)
        path.write_bytes(("\n".join(lines) + "\n").encode("utf-8", "surrogateescape"))
        return STREAM.format(path=str(path)), path.name

    return make


def frame_edit(edit: Callable[[dict], object]) -> Callable:
    def change(lines):
        frame = json.loads(lines[2])
        out = edit(frame)
        lines[2] = out if isinstance(out, str) else json.dumps(frame)

    return stream_edit(change)


def model_edit(top: str = "", body: str = "", *, word: str = "", snippet: str = TRACE) -> Callable:
    def make(folder: Path):
        text = (ROOT / "models" / "gspi.py").read_text()
        if body:
            text = text.replace("def model(likelihood):\n", "def model(likelihood):\n" + textwrap.indent(body, "    ")
                                + "\n")
        path = folder / "broken_model.py"
        path.write_text(top + "\n" + text)
        return snippet.format(path=str(path)), word or path.name

    return make


def grid_edit(name: str, value: str) -> Callable:
    def make(folder: Path):
        import re

        text = (ROOT / "models" / "gspi.py").read_text()
        text, count = re.subn(rf"^{name} = .*$", f"{name} = {value}", text, count=1, flags=re.M)
        assert count, name
        path = folder / "broken_model.py"
        path.write_text(text)
        return TRACE.format(path=str(path)), path.name

    return make


GENERATE = ("from flatland_ppl.agents.generator import GeneratorConfig, generate\nimport csv, shutil\n"
            "config = GeneratorConfig(duration=0.3, simulations=4, depth=2)\n"
            "generate({out!r}, n=4, seed=3, config=config, workers=1, progress=False)\n")


def copied_over(folder: Path):
    out = folder / "gen"
    snippet = GENERATE.format(out=str(out)) + textwrap.dedent(f"""\
        shutil.copy({str(out / 'stim_00001.npz')!r}, {str(out / 'stim_00003.npz')!r})
        generate({str(out)!r}, n=4, seed=3, config=config, workers=1, progress=False)
        with open({str(out / 'manifest.csv')!r}) as fh:
            indexes = [int(r["index"]) for r in csv.DictReader(fh)]
        if indexes != [0, 1, 2, 3]:
            raise SystemExit(f"the manifest lists indexes {{indexes}}: the copy was not detected")
        raise FlatlandError({str(out)!r} + ": the copy was detected and generated again")""")
    return snippet, "generated again"


def truncated_settings(folder: Path):
    out = folder / "gen"
    snippet = GENERATE.format(out=str(out)).replace("n=4", "n=1") + textwrap.dedent(f"""\
        path = {str(out / 'generator.json')!r}
        text = open(path).read()
        open(path, "w").write(text[:40])
        generate({str(out)!r}, n=1, seed=3, config=config, workers=1, progress=False)""")
    return snippet, "generator.json"


def readme_says_model_files_are_code(folder: Path):
    snippet = textwrap.dedent("""\
        import flatland_ppl, pathlib, io, contextlib
        from flatland_ppl.cli import build_parser
        readme = (pathlib.Path(flatland_ppl.__file__).resolve().parent.parent / "README.md").read_text()
        text = io.StringIO()
        with contextlib.redirect_stdout(text), contextlib.suppress(SystemExit):
            build_parser().parse_args(["infer", "--help"])
        if "runs with your rights" in readme and "runs with your rights" in text.getvalue():
            raise FlatlandError("README.md and flatland infer --help: say that a model file is code")""")
    return snippet, "model file is code"


def _set(path, value):
    def edit(meta):
        obj = meta
        for key in path[:-1]:
            obj = obj[key]
        obj[path[-1]] = value
    return edit


def _frames(name, index, value):
    def edit(data):
        data[name][index] = value
    return edit


def _hold_far(data):
    data["attached"][3:, 0] = 2  # orange "holds" the ball, 4.5 room units away


def _overlap(data):
    data["meta"]["scene"]["entities"][0]["position"] = [4.6, 6.0]  # orange starts 2.4 from the ball (radii 1, 1.2)
    data["positions"][:, 0] = (6.4, 6.0)  # and moves 1.8 (no jump) to 0.6 from its centre


CASES = [
    Case(1, "fps of 10**400", meta_edit(_set(("fps",), 10 ** 400))),
    Case(1, "entity radius of 10**400", meta_edit(_set(("scene", "entities", 0, "radius"), 10 ** 400))),
    Case(1, "ground-truth strength of 10**400", meta_edit(_set(("ground_truth", "strengths", 0), 10 ** 400))),
    Case(1, "a wall coordinate of 10**400", meta_edit(_set(("scene", "walls", 0, 0, 0), 10 ** 400))),
    Case(1, "an integer of 5,000 digits", meta_edit(_set(("scene", "width"), 10 ** 5000 - 1))),
    Case(2, "npy header declaring (1e6, 1e6, 2)", npy_member("positions", lambda b: huge_header(
        "(1000000, 1000000, 2)", "<f8"))),
    Case(2, "npy header declaring dtype V1000000000", npy_member("velocities", lambda b: huge_header(
        "(6, 3)", "|V1000000000"))),
    Case(3, "metadata nested 5,000 deep", meta_edit(_set(("metadata", "deep"), DEEP))),
    Case(3, "one flipped bit in an npy header", npy_member("angles", flip_in_header)),
    Case(4, "20,000 tiny entities", many_entities),
    Case(5, "a landmark coordinate of 1e300 (rendered)", meta_edit(_set(("scene", "landmarks", 0, "upper", 1), 1e300),
                                                                   snippet=RENDER)),
    Case(5, "a landmark coordinate of 1e308 (rendered)", meta_edit(_set(("scene", "landmarks", 0, "upper", 1), 1e308),
                                                                   snippet=RENDER)),
    Case(5, "an unknown colour (rendered)", meta_edit(_set(("scene", "entities", 0, "colour"), "notacolour"),
                                                      snippet=RENDER)),
    Case(5, "a colour '#12' (rendered)", meta_edit(_set(("scene", "entities", 0, "colour"), "#12"), snippet=RENDER)),
    Case(6, "wall_radius of -0.2", meta_edit(_set(("scene", "wall_radius"), -0.2))),
    Case(6, "wall_radius of 0", meta_edit(_set(("scene", "wall_radius"), 0.0))),
    Case(6, "entities overlapping", array_edit(_overlap, "overlap")),
    Case(6, "a jump of 12 units in one frame", array_edit(_frames("positions", (3, 1), (3.0, 8.0)), "jumps")),
    Case(6, "velocities of 1e308", array_edit(_frames("velocities", (2, 0), (1e308, 0.0)), "moves at")),
    Case(6, "an agent holding an entity 4 units away", array_edit(_hold_far, "holds")),
    Case(6, "a landmark coordinate true", meta_edit(_set(("scene", "landmarks", 0, "lower", 0), True))),
    Case(6, "an unknown goal type", meta_edit(_set(("ground_truth", "goals", 0, "type"), "teleport"), word="teleport")),
    Case(7, "stream: a position inside a wall", frame_edit(lambda f: f["positions"].__setitem__(0, [10.0, 12.0]))),
    Case(7, "stream: a position at 1e308", frame_edit(lambda f: f["positions"].__setitem__(0, [1e308, 3.0]))),
    Case(7, "stream: attached 99", frame_edit(lambda f: f.__setitem__("attached", [99, -1]))),
    Case(7, "stream: attached -7", frame_edit(lambda f: f.__setitem__("attached", [-7, -1]))),
    Case(7, "stream: an agent attached to itself", frame_edit(lambda f: f.__setitem__("attached", [0, -1]))),
    Case(7, "stream: attached 1.5", frame_edit(lambda f: f.__setitem__("attached", [1.5, -1]))),
    Case(7, "stream: a line nested 5,000 deep", frame_edit(lambda f: "[" * 5000 + "]" * 5000)),
    Case(7, "stream: an integer of 5,000 digits", frame_edit(lambda f: '{"frame": 1' + "9" * 5000 + "}")),
    Case(7, "stream: a byte that is not UTF-8", stream_edit(lambda lines: lines.__setitem__(
        2, lines[2].replace("0", "\udcff", 1)))),
    Case(8, "STRENGTHS of 10**400", grid_edit("STRENGTHS", "(10**400, 20.0)")),
    Case(8, "ALPHAS of 10**400", grid_edit("ALPHAS", "(0.0, 10**400)")),
    Case(8, "LAPSE of 10**400", grid_edit("LAPSE", "10**400")),
    Case(8, "an exception inside model()", model_edit(body="x = 1 / 0", word="ZeroDivisionError")),
    Case(8, "an endless loop at import", model_edit(top="while True:\n    pass", word="took longer")),
    Case(8, "an endless loop in model()", model_edit(body="while True:\n    pass", word="took longer")),
    Case(8, "sys.exit(0) at import", model_edit(top="import sys\nsys.exit(0)", word="sys.exit(0)")),
    Case(8, "os._exit(0) at import", model_edit(top="import os\nos._exit(0)", word="os._exit(0)")),
    Case(8, "os._exit(0) in model()", model_edit(body="import os\nos._exit(0)", word="os._exit(0)")),
    Case(8, "a NaN factor", model_edit(body='numpyro.factor("nan", jnp.nan)', word="NaN")),
    Case(9, "a stimulus copied over another, resumed", copied_over),
    Case(9, "a truncated generator.json", truncated_settings),
    Case(10, "the README says a model file is code", readme_says_model_files_are_code),
]


# -- running a case -------------------------------------------------------------------------------------------

def classify(returncode: int | None, stderr: str, word: str) -> str:
    lines = [line for line in stderr.strip().splitlines() if line.strip()]
    if returncode is None:
        return f"hang (over {LIMIT:g} s)"
    if returncode == 0:
        return "accepted"
    last = lines[-1] if lines else ""
    if "Traceback" in stderr:
        return f"traceback: {last[:160]}"
    if returncode != 2:
        return f"exit status {returncode}: {last[:160]}"
    warnings = [line for line in lines if "Warning" in line]
    if not warnings and word in last:  # the error is the last line; a resumed run may say what it redoes before it
        return "refused"
    return f"wrong message: {(warnings or lines or [''])[0][:160]}"


def run_case(case: Case, tree: Path, folder: Path) -> tuple[str, str]:
    """(outcome, stderr's last line) of ``case`` run by the code in ``tree`` (a subprocess)."""
    folder.mkdir(parents=True, exist_ok=True)
    snippet, word = case.make(folder)
    env = {**os.environ, "PYTHONPATH": str(tree), "FLATLAND_MODEL_TIMEOUT": "5", "JAX_PLATFORMS": "cpu"}
    try:
        done = subprocess.run([sys.executable, "-c", wrapped(snippet)], capture_output=True, text=True, env=env,
                              cwd=folder, timeout=LIMIT)
    except subprocess.TimeoutExpired:
        return classify(None, "", word), ""
    last = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ""
    return classify(done.returncode, done.stderr, word), last[:300]


def main(argv=None):
    from tqdm import tqdm

    sys.path.insert(0, str(HERE))
    from results_io import PACKAGE, head_commit, save_result, worktree

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", default="06d5abd", help="the commit before the fixes (default 06d5abd)")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    before = worktree(args.before)
    commit = head_commit()
    rows = []
    with tempfile.TemporaryDirectory(prefix="flatland_defects_") as tmp:
        for k, case in enumerate(tqdm(CASES, desc="defects")):
            old, old_line = run_case(case, before, Path(tmp) / f"before_{k}")
            new, new_line = run_case(case, ROOT, Path(tmp) / f"after_{k}")
            rows.append({"defect": case.defect, "case": case.name, "before": old, "after": new,
                         "after_message": new_line})
    failed_before = sum(r["before"] != "refused" for r in rows)
    refused_after = sum(r["after"] == "refused" for r in rows)
    payload = {"command": "benchmarks/defects.py " + " ".join(argv if argv is not None else sys.argv[1:]),
               "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
               "before": args.before, "after": commit, "cases": rows, "failed_before": failed_before,
               "refused_after": refused_after, "n": len(rows), "seconds": time.perf_counter() - started}
    for r in rows:
        print(f"{r['defect']:>2}  {r['case']:<45} before: {r['before'][:60]:<60} after: {r['after']}")
    print(f"{failed_before} of {len(rows)} cases fail before the fixes; {refused_after} of {len(rows)} are refused "
          f"after")
    print(f"wrote {save_result('defects', payload, measures=PACKAGE)}")


if __name__ == "__main__":
    main()
