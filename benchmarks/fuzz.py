"""Fuzzing the loaders (issue #15): seeded mutations of stimulus files, streams, model files, human CSVs, cue-model
folders and trajectory files to import.

Each case is one mutated input given to the loader a user's command calls (``load_stimulus``, ``read_stream``
read to the end, ``load_model_file`` then tracing ``model()`` as ``flatland infer`` does before planning,
``load_human_csv``, ``load_cue_models`` then judging a stimulus, ``load_trajectories``), under a 20 s limit. Outcomes: ``accepted`` (and then the documented invariants are
re-checked: the stimulus validates again, every stream frame is inside the room, the model file's prior is
a distribution), ``rejected`` (a ``FlatlandError`` on one line naming the file), ``unnamed`` (a
``FlatlandError`` whose message does not name the file), ``uncaught`` (any other exception: a traceback for
the user) and ``hang``. The mutations: flipped, dropped and duplicated bytes and truncation; JSON values
replaced by extreme or wrong-typed ones (10**400, 1e308, -1, 0, true, "", nesting 5,000 deep, ...), keys
deleted or added; array entries made non-finite, huge, of another dtype or shape; model-file numbers and
statements replaced (10**400, NaN, raise, sys.exit, an endless loop); CSV cells and lines.

    .venv/bin/python benchmarks/fuzz.py --stimuli 2000 --streams 300 --models 300 --csvs 300 --cues 300 --imports 300
"""

from __future__ import annotations

import argparse
import copy
import io
import json
import os
import platform
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
EXTREMES = [10 ** 400, -(10 ** 400), 1e308, -1e308, -1, 0, 0.5, True, False, None, "", "notacolour", "#12",
            [], {}, [1, 2, 3], "x" * 10_000, 2 ** 63, -(2 ** 63) - 1, 1e-320]
LIMIT = 20.0


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang()


def classify(fn, path: Path) -> tuple[str, str]:
    """(outcome, message) of ``fn()`` on the input at ``path``."""
    from flatland_ppl.errors import FlatlandError

    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, LIMIT)
    try:
        fn()
        return "accepted", ""
    except Hang:
        return "hang", f"over {LIMIT:g} s"
    except FlatlandError as err:
        message = str(err)
        named = str(path) in message or path.name in message
        one_line = "\n" not in message
        return ("rejected" if named and one_line else "unnamed"), message[:300]
    except SystemExit as err:
        return "uncaught", f"SystemExit({err.code!r})"
    except BaseException as err:  # noqa: BLE001 (what a user would see as a traceback)
        return "uncaught", f"{type(err).__name__}: {str(err)[:300]}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)


# -- mutations ---------------------------------------------------------------------------------------------------

def mutate_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    data = bytearray(data)
    kind = rng.integers(4)
    if kind == 0:
        for _ in range(int(rng.integers(1, 6))):
            data[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
    elif kind == 1:
        del data[int(rng.integers(len(data))):]
    elif kind == 2:
        a = int(rng.integers(len(data)))
        del data[a:a + int(rng.integers(1, 64))]
    else:
        a = int(rng.integers(len(data)))
        data[a:a] = data[a:a + int(rng.integers(1, 64))]
    return bytes(data)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for k, v in enumerate(obj[:20]):
            yield from _paths(v, prefix + (k,))


def mutate_json(obj, rng: np.random.Generator):
    obj = copy.deepcopy(obj)
    paths = [p for p in _paths(obj) if p]
    path = paths[int(rng.integers(len(paths)))]
    parent = obj
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    kind = rng.integers(5)
    if kind == 0 and isinstance(parent, dict):
        del parent[key]
    elif kind == 1 and isinstance(parent, dict):
        parent[f"extra_{int(rng.integers(100))}"] = EXTREMES[int(rng.integers(len(EXTREMES)))]
    elif kind == 2:
        parent[key] = DEEP  # replaced by 5,000 nested lists when written (json cannot encode them)
    else:
        value = parent[key]
        if isinstance(value, (int, float)) and not isinstance(value, bool) and rng.random() < 0.5:
            parent[key] = value * float(rng.choice([-1.0, 1e6, 1e300, 0.0])) + float(rng.normal())
        else:
            parent[key] = EXTREMES[int(rng.integers(len(EXTREMES)))]
    return obj


DEEP = "__deep_nesting__"


def _dumps(obj) -> str:
    return json.dumps(obj).replace(json.dumps(DEEP), "[" * 5000 + "]" * 5000)


def stimulus_case(base: Path, out: Path, rng: np.random.Generator) -> Path:
    """One mutated stimulus file from the ``base`` file: bytes, the meta JSON, or an array."""
    kind = rng.integers(3)
    if kind == 0:
        out.write_bytes(mutate_bytes(base.read_bytes(), rng))
        return out
    with np.load(base, allow_pickle=False) as z:
        entries = {k: z[k] for k in z.files}
    if kind == 1:
        meta = json.loads(str(entries["meta"][()]))
        entries["meta"] = np.array(_dumps(mutate_json(meta, rng)))
    else:
        names = [k for k in entries if k != "meta"]
        name = names[int(rng.integers(len(names)))]
        arr = entries[name].copy()
        choice = rng.integers(5)
        if choice == 0 and arr.dtype == np.float64:
            arr.flat[int(rng.integers(arr.size))] = float(rng.choice([np.nan, np.inf, 1e308, -1e308, 1e6]))
        elif choice == 1:
            arr = arr.astype(rng.choice([np.float32, np.int32, np.float64, np.int64, np.uint8]))
        elif choice == 2:
            arr = arr.reshape(-1)[: max(1, arr.size - int(rng.integers(1, 4)))]
        elif choice == 3 and arr.dtype == np.int64:
            arr.flat[int(rng.integers(arr.size))] = int(rng.choice([99, -7, 2 ** 40, 1]))
        else:
            arr = arr + rng.normal(scale=float(rng.choice([0.5, 5.0, 16.0])), size=arr.shape).astype(arr.dtype)
        entries[name] = arr
    buf = io.BytesIO()
    np.savez(buf, **entries)
    out.write_bytes(buf.getvalue())
    return out


def stream_case(base: Path, out: Path, rng: np.random.Generator) -> Path:
    lines = base.read_text().splitlines(keepends=True)
    k = int(rng.integers(len(lines)))
    kind = rng.integers(3)
    if kind == 0:
        data = mutate_bytes("".join(lines).encode(), rng)
        out.write_bytes(data)
        return out
    if kind == 1:
        obj = json.loads(lines[k])
        lines[k] = _dumps(mutate_json(obj, rng)) + "\n"
    else:
        lines[k] = lines[k].replace("0", str(rng.choice(["99", "-7", "1.5", "1e308", "1" * 5000])), 1)
    out.write_text("".join(lines))
    return out


MODEL_EDITS = ["10**400", "float('nan')", "-1", "0", "()", "'text'", "1e308"]
MODEL_STATEMENTS = ["raise RuntimeError('boom')", "import sys; sys.exit(0)", "import os; os._exit(0)", "while True: pass",
                    "numpyro.factor('x', jnp.nan)", "1 / 0", "x = undefined_name", "return None"]


def model_case(base: Path, out: Path, rng: np.random.Generator) -> Path:
    import re

    text = base.read_text()
    kind = rng.integers(3)
    if kind == 0:
        numbers = list(re.finditer(r"(?<![\w.])\d+\.\d+|(?<![\w.])\d+(?![\w.])", text))
        m = numbers[int(rng.integers(len(numbers)))]
        text = text[:m.start()] + str(rng.choice(MODEL_EDITS)) + text[m.end():]
    elif kind == 1:
        lines = text.splitlines()
        body = [i for i, line in enumerate(lines) if line.startswith("    ")]
        i = body[int(rng.integers(len(body)))]
        indent = lines[i][:len(lines[i]) - len(lines[i].lstrip())]
        lines.insert(i, indent + str(rng.choice(MODEL_STATEMENTS)))
        text = "\n".join(lines) + "\n"
    else:
        lines = text.splitlines()
        del lines[int(rng.integers(len(lines)))]
        text = "\n".join(lines) + "\n"
    out.write_text(text)
    return out


def csv_case(base: Path, out: Path, rng: np.random.Generator) -> Path:
    lines = base.read_text(encoding="utf-8").splitlines(keepends=True)
    data = [i for i, line in enumerate(lines) if line.strip() and not line.startswith("#")]
    kind = rng.integers(3)
    if kind == 0:
        out.write_bytes(mutate_bytes("".join(lines).encode(), rng))
        return out
    i = data[int(rng.integers(len(data)))]
    cells = lines[i].rstrip("\n").split(",")
    if kind == 1:
        cells[int(rng.integers(len(cells)))] = str(EXTREMES[int(rng.integers(len(EXTREMES)))])
    else:
        del cells[int(rng.integers(len(cells)))]
    lines[i] = ",".join(cells) + "\n"
    out.write_text("".join(lines), encoding="utf-8")
    return out


def cues_case(base: Path, out: Path, rng: np.random.Generator) -> Path:
    """A copy of the trained cue-model folder ``base`` with one file mutated: a JSON file's values, or the bytes
    of a JSON or array file."""
    import shutil

    shutil.copytree(base, out)
    files = sorted(p for p in out.rglob("*") if p.is_file())
    target = files[int(rng.integers(len(files)))]
    if target.suffix == ".json" and rng.random() < 0.6:
        try:
            target.write_text(_dumps(mutate_json(json.loads(target.read_text()), rng)))
            return out
        except ValueError:
            pass
    target.write_bytes(mutate_bytes(target.read_bytes(), rng))
    return out


def import_case(base: Path, out: Path, rng: np.random.Generator) -> Path:
    """A ``flatland-trajectories`` JSON file (what ``flatland import`` reads) with a mutated value or bytes."""
    if rng.random() < 0.25:
        out.write_bytes(mutate_bytes(base.read_bytes(), rng))
        return out
    data = json.loads(base.read_text())
    for _ in range(int(rng.integers(1, 3))):
        data = mutate_json(data, rng)
    out.write_text(_dumps(data))
    return out


# -- the loaders under test ----------------------------------------------------------------------------------

def check_stimulus(path: Path):
    from flatland_ppl.physics.stimulus import load_stimulus, validate_stimulus

    def run():
        validate_stimulus(load_stimulus(path), where=str(path))  # accepted files satisfy the invariants

    return run


def check_stream(path: Path):
    from flatland_ppl.physics.stream import read_stream

    def run():
        header, frames = read_stream(path, follow=False)
        for _ in frames:
            pass

    return run


def check_model(path: Path):
    from flatland_ppl.gspi.model_file import load_model_file
    from flatland_ppl.gspi.prepare import prepare
    from flatland_ppl.gspi.run import prior_grid
    from flatland_ppl.physics import default_scene

    def run():
        grid = prior_grid(prepare(default_scene(), load_model_file(path)))
        total = float(np.logaddexp.reduce(np.asarray(grid).ravel()))
        assert abs(total) < 1e-6, f"the prior sums to exp({total})"  # an accepted prior is a distribution

    return run


def check_import(path: Path):
    from flatland_ppl.physics.stimulus import validate_stimulus
    from flatland_ppl.physics.trajectories import load_trajectories

    def run():
        validate_stimulus(load_trajectories(path), where=str(path))  # accepted recordings make valid stimuli

    return run


def check_csv(path: Path):
    from flatland_ppl.evaluation.humans import load_human_csv

    return lambda: load_human_csv(path)


def check_cues(path: Path):
    from flatland_ppl.evaluation.cues.train import load_cue_models
    from flatland_ppl.physics.stimulus import load_stimulus

    def run():
        models = load_cue_models(path)
        stim = load_stimulus(path.parent / "cue_probe.npz")
        for name, model in models.items():  # an accepted folder judges a stimulus with valid distributions
            from flatland_ppl.evaluation.metrics import check_judgement

            check_judgement(model.predict(stim), f"{path / name}", len(model.goal_labels))

    return run


def cue_base(work: Path) -> Path:
    """Cue models trained on a few tiny stimuli (made only when cue folders are fuzzed)."""
    from flatland_ppl.agents.generator import GeneratorConfig, generate
    from flatland_ppl.evaluation.cues.train import train_cue_models
    from flatland_ppl.physics.stimulus import load_stimulus, save_stimulus

    train = work / "cue_train"
    generate(train, n=6, seed=8, config=GeneratorConfig(duration=0.6, simulations=8, depth=2), workers=1,
             progress=False)
    save_stimulus(work / "cue_probe.npz", load_stimulus(train / "stim_00000.npz"))
    train_cue_models(train, work / "base_cues", epochs=2, progress=False)
    return work / "base_cues"


def bases(work: Path) -> dict:
    """The unmutated inputs: a generated stimulus with ground truth, its stream, the paper's model file and a
    slice of the shipped (synthetic) human CSV."""
    from flatland_ppl.agents.generator import GeneratorConfig, generate_one
    from flatland_ppl.physics.stimulus import save_stimulus
    from flatland_ppl.physics.stream import write_stream
    from flatland_ppl.physics.trajectories import stimulus_to_trajectories

    stim = generate_one(0, 7, GeneratorConfig(duration=0.6, simulations=8, depth=2))
    stimulus = save_stimulus(work / "base.npz", stim)
    stream = write_stream(work / "base.jsonl", stim)
    recording = work / "base_import.json"
    recording.write_text(json.dumps(stimulus_to_trajectories(stim)))
    model = work / "base_model.py"
    model.write_text((ROOT / "models" / "gspi.py").read_text())
    csv_lines = (ROOT / "examples" / "data" / "synthetic_humans.csv").read_text(encoding="utf-8").splitlines(True)
    csv = work / "base.csv"
    csv.write_text("".join(csv_lines[:60]), encoding="utf-8")
    return {"stimulus": stimulus, "stream": stream, "model": model, "csv": csv, "import": recording}


KIND_BASES = {"cues": cue_base}  # made on demand


KINDS = {"stimulus": (stimulus_case, check_stimulus, ".npz"), "stream": (stream_case, check_stream, ".jsonl"),
         "model": (model_case, check_model, ".py"), "csv": (csv_case, check_csv, ".csv"),
         "cues": (cues_case, check_cues, ""), "import": (import_case, check_import, ".json")}


def fuzz(counts: dict, *, seed: int, work: Path, progress: bool = True) -> dict:
    """{kind: {"n", outcome counts, "examples": first messages of each bad outcome}}; inputs kept in ``work``."""
    from tqdm import tqdm

    os.environ.setdefault("FLATLAND_MODEL_TIMEOUT", "5")
    base = bases(work)
    out = {}
    for kind, n in counts.items():
        if kind in KIND_BASES and kind not in base:
            base[kind] = KIND_BASES[kind](work)
        make, check, suffix = KINDS[kind]
        rng = np.random.default_rng(np.random.SeedSequence([seed, list(KINDS).index(kind)]))
        tally = {"accepted": 0, "rejected": 0, "unnamed": 0, "uncaught": 0, "hang": 0}
        examples = {}
        for i in tqdm(range(n), desc=f"fuzz {kind}", disable=not progress):
            path = make(base[kind], work / f"{kind}_{i:05d}{suffix}", rng)
            outcome, message = classify(check(path), path)
            tally[outcome] += 1
            if outcome in ("unnamed", "uncaught", "hang"):
                examples.setdefault(outcome, []).append(f"{path.name}: {message}")
            elif path.is_dir():
                import shutil

                shutil.rmtree(path)
            else:
                path.unlink()
        out[kind] = {"n": n, **tally, "examples": {k: v[:10] for k, v in examples.items()}}
    return out


def main(args):
    from results_io import PACKAGE, save_result

    started = time.perf_counter()
    work = Path(args.work or tempfile.mkdtemp(prefix="flatland_fuzz_"))
    work.mkdir(parents=True, exist_ok=True)
    result = fuzz({"stimulus": args.stimuli, "stream": args.streams, "model": args.models, "csv": args.csvs,
                   "cues": args.cues, "import": args.imports}, seed=args.seed, work=work)
    payload = {"command": "benchmarks/fuzz.py " + " ".join(sys.argv[1:]),
               "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
               "seed": args.seed, "limit_seconds": LIMIT, "kinds": result, "work": str(work),
               "seconds": time.perf_counter() - started}
    print(json.dumps({k: {o: v[o] for o in ("n", "accepted", "rejected", "unnamed", "uncaught", "hang")}
                      for k, v in result.items()}, indent=1))
    print(f"wrote {save_result('fuzz', payload, measures=PACKAGE)}; failing inputs kept in {work}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stimuli", type=int, default=2000)
    parser.add_argument("--streams", type=int, default=300)
    parser.add_argument("--models", type=int, default=300)
    parser.add_argument("--csvs", type=int, default=300)
    parser.add_argument("--cues", type=int, default=300, help="mutated cue-model folders")
    parser.add_argument("--imports", type=int, default=300, help="mutated trajectory files (flatland import)")
    parser.add_argument("--seed", type=int, default=15)
    parser.add_argument("--work", default=None, help="folder for the inputs (default: a new temporary folder)")
    sys.path.insert(0, str(HERE))
    main(parser.parse_args())
