"""``flatland evaluate``: GSPI and the cue models on held-out test stimuli, scored in the paper's terms.

Every judge (GSPI, Cue-1..3, people) gives a :class:`~flatland_ppl.evaluation.targets.Judgement` per stimulus; it is
scored against the generator's ground truth as in the paper's Table 1:

- goal r: Pearson r between the 12 goal-label probabilities and the one-hot true label, over
  stimuli x agents x labels; relation r: the same over the 3 relationships;
- strength r: Pearson r between the expected comparison P(stronger) - P(weaker) of agent 0 against agent 1
  and the sign of the true strength difference f_0 - f_1;
- the accuracy of the most probable answer (goal: per agent; a tie of k answers counts 1/k) and the
  multi-class Brier score
  (sum over classes of (p - y)^2, averaged over cases) of goal, relation and comparison;
- the mean goal entropy in bits (the paper's comparison of how certain each judge is)
(``flatland_ppl.evaluation.metrics``).

With human responses (``flatland_ppl.evaluation.humans``) each model is also correlated with people's response
frequencies (the same three measures), people are scored against the truth, and the split-half
inter-subject correlations bound what a model can reach. When the response file says it is simulated (a
``# SYNTHETIC:`` comment) every table row, axis, title and tick calls the responses "synthetic observers", never
"humans" (``responses_label``, ``judge_name``), and the table says why their correlations with the model they were
simulated from are circular. (``table1.json`` keeps the keys ``humans`` and ``against_humans`` for the data of
``--humans`` either way; ``humans.synthetic`` and ``humans.label`` say which they are.)

Output folder: ``gspi/`` and ``cue1/`` ... (one JSON result per stimulus, written as it finishes; a rerun
resumes and recomputes nothing already there), ``table1.json``, ``table1.md``, ``scatter.png`` (Figure-3
style: model vs. reference per stimulus) and ``entropy.png``.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import NamedTuple

import numpy as np

from flatland_ppl.errors import EvaluationError
from flatland_ppl.evaluation.batch import load_result, run_batch, write_json
from flatland_ppl.evaluation.metrics import (
    MEASURES,
    check_judgement,
    entropy_bits,
    measure_vectors,
    pearson,
    score,
    truth_judgement,
)
from flatland_ppl.evaluation.targets import Judgement, Targets
from flatland_ppl.physics.files import file_sha256, source_fingerprint
from flatland_ppl.settings import Execution, Observer, SearchBudget
from flatland_ppl.vocabulary import GENERIC_LABELS, RELATIONS

DISPLAY_NAMES = {"gspi": "GSPI", "cue1": "Cue-1", "cue2": "Cue-2", "cue3": "Cue-3", "humans": "Humans"}
# what a stored GSPI judgement depends on besides its model file and settings (its folder records the fingerprint)
JUDGEMENT_CODE = ("physics", "agents", "gspi", "inference", "results", "evaluation", "settings.py", "vocabulary.py")
SYNTHETIC_NAME = "Synthetic observers"  # the display name of the responses of --humans when they are simulated

CIRCULARITY_NOTE = ("Synthetic observers are simulated, not people (the response file says so in its `# SYNTHETIC:` "
                    "line): each answers by sampling a model's judgement, made noisier (the shipped file samples "
                    "GSPI's). So their correlation with that model is circular: it measures the simulation's noise, "
                    "not agreement with people, and the other models' correlations say how close each comes to that "
                    "model. Nothing in this table is evidence about people.")


def responses_label(synthetic: bool) -> str:
    """What the responses of ``--humans`` are called in axis labels and headings."""
    return "synthetic observers" if synthetic else "humans"


def judge_name(name: str, *, synthetic: bool = False) -> str:
    """A judge's display name; the responses of ``--humans`` are "Synthetic observers" when they are simulated."""
    if name == "humans" and synthetic:
        return SYNTHETIC_NAME
    return DISPLAY_NAMES.get(name, name)


class EvalStimulus(NamedTuple):
    stem: str  # "stim_00003"
    path: Path
    sha256: str
    targets: Targets
    identity: tuple | None  # (generator seed, index), when the ground truth has them


# -- one stimulus per judge (batch functions) ------------------------------------------------------------------

def _record(stim_path, judgement: Judgement, seconds: float, **extra) -> dict:
    return {"stimulus": str(stim_path), "sha256": file_sha256(Path(stim_path)), **judgement.to_json(),
            "goal_entropy_bits": entropy_bits(judgement.goal_probs).tolist(), "seconds": seconds, **extra}


def gspi_judgement(stim_path, settings: dict) -> dict:
    """GSPI on one stimulus file (one process, no progress bars): its judgement as a JSON-able dict.

    ``settings``: ``model`` (model file path or None), ``observer`` (the fields of the ``Observer``),
    ``stride``, ``simulations``, ``depth``, ``seed`` and optionally ``cache_dir``. Adds
    ``strength_difference`` (E[f_0 - f_1]), ``log_evidence``, ``goal_entropy_bits`` (per agent), ``seconds``
    and the file's ``sha256``.
    """
    from flatland_ppl.evaluation.targets import judgement_from_summary
    from flatland_ppl.gspi.run import run_exact
    from flatland_ppl.gspi.tables import wait_for_cache_writes
    from flatland_ppl.physics.stimulus import load_stimulus
    from flatland_ppl.results.summary import summarise

    start = time.perf_counter()
    stim = load_stimulus(stim_path)
    cache = settings.get("cache_dir")
    budget = SearchBudget(simulations=settings["simulations"], depth=settings["depth"], stride=settings["stride"],
                          seed=settings["seed"])
    run = run_exact(stim, settings.get("model"), observer=Observer(**settings["observer"]), budget=budget,
                    execution=Execution(workers=1, cache_dir=Path(cache) if cache else None, progress=False))
    summary = summarise(run)
    wait_for_cache_writes()  # before a pool that ends may terminate this worker
    return _record(stim_path, judgement_from_summary(summary), time.perf_counter() - start,
                   strength_difference=float(summary.strength_difference_mean),
                   log_evidence=float(summary.log_evidence))


def cue_goal_labels(model) -> tuple[str, ...]:
    """The goal labels a cue model answers (the paper's 12 for one that does not say)."""
    return tuple(getattr(model, "goal_labels", GENERIC_LABELS))


def _cue_judgement(model, name: str, stim_path) -> dict:
    from flatland_ppl.physics.stimulus import load_stimulus

    start = time.perf_counter()
    judgement = check_judgement(model.predict(load_stimulus(stim_path)), f"{name} judgement of {stim_path}",
                                len(cue_goal_labels(model)))
    return _record(stim_path, judgement, time.perf_counter() - start)


# -- inputs ----------------------------------------------------------------------------------------------------

def _ground_truth_identity(truth: dict | None) -> tuple | None:
    try:
        seed, index = truth["seed"], truth["generator"]["index"]
    except (KeyError, TypeError):
        return None
    return None if seed is None or index is None else (int(seed), int(index))


def load_test_set(test_dir: Path, goal_types=None) -> list[EvalStimulus]:
    """Every ``stim_*.npz`` of ``test_dir`` (sorted) with its ground truth as indices into the label set under
    ``goal_types`` (default: the goal types each stimulus was generated with); one-line errors, and one when
    the stimuli have different label sets (other numbers of objects, other goal types)."""
    from flatland_ppl.evaluation.targets import true_targets
    from flatland_ppl.physics.stimulus import load_stimulus

    test_dir = Path(test_dir)
    if not test_dir.is_dir():
        raise EvaluationError(f"--test {test_dir}: no such folder of test stimuli")
    paths = sorted(test_dir.glob("stim_*.npz"))
    if not paths:
        raise EvaluationError(f"--test {test_dir}: no test stimuli (stim_*.npz) in this folder")
    out = []
    for path in paths:
        stim = load_stimulus(path)  # StimulusError names the file
        try:
            targets = true_targets(stim, goal_types)
        except ValueError as err:
            raise EvaluationError(f"{path}: {err}; evaluation needs generated stimuli ('flatland generate')") from None
        if out and targets.goal_labels != out[0].targets.goal_labels:
            raise EvaluationError(f"{path}: its goal labels ({len(targets.goal_labels)}) differ from those of "
                                  f"{out[0].path.name} ({len(out[0].targets.goal_labels)}): a test set holds "
                                  "stimuli of one scene family (the same objects and goal types)")
        out.append(EvalStimulus(path.stem, path, file_sha256(path), targets,
                                _ground_truth_identity(stim.ground_truth)))
    return out


def _training_files(cues_dir: Path, index: dict) -> tuple[list[Path], list[str]]:
    """(the training stimuli listed in cues.json that can be found, the entries that cannot)."""
    entries = index.get("stimuli") or []
    train_dir = index.get("train_dir")
    found, missing = [], []
    for entry in entries:
        name = (entry.get("path") or entry.get("file")) if isinstance(entry, dict) else entry
        if not isinstance(name, str):
            continue
        if Path(name).is_absolute():
            candidates = [Path(name)]
        else:  # a name in the training folder, or a path relative to the working or the cue-model folder
            candidates = ([Path(train_dir) / name] if train_dir else []) + [Path(name), cues_dir / name]
        hit = next((c for c in candidates if c.is_file()), None)
        if hit is None:
            missing.append(name)
        else:
            found.append(hit)
    return found, missing


def _identity_of_file(path: Path) -> tuple | None:
    """(seed, index) from a stimulus file's meta, without validating the whole file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
    except Exception:  # noqa: BLE001 - an unreadable training file is only checked by path and content
        return None
    return _ground_truth_identity(meta.get("ground_truth"))


def check_held_out(test: Sequence[EvalStimulus], cues_dir: Path) -> list[str]:
    """Refuse test stimuli the cue models were trained on (same path, same content, or same generator seed
    and index); returns warnings about training stimuli that could not be found to check."""
    index_path = Path(cues_dir) / "cues.json"
    try:
        index = json.loads(index_path.read_text())
    except (OSError, ValueError) as err:
        raise EvaluationError(f"{index_path}: cannot read the cue models' index ({err})") from None
    found, missing = _training_files(Path(cues_dir), index if isinstance(index, dict) else {})
    by_path = {p.resolve(): p for p in found}
    by_hash = {file_sha256(p): p for p in found}
    by_identity = {}
    for p in found:
        ident = _identity_of_file(p)
        if ident is not None:
            by_identity.setdefault(ident, p)
    for t in test:
        if t.path.resolve() in by_path:
            why = "it is listed as a training stimulus"
        elif t.sha256 in by_hash:
            why = f"it has the same content as training stimulus {by_hash[t.sha256]}"
        elif t.identity is not None and t.identity in by_identity:
            why = (f"it was generated with the same seed {t.identity[0]} and index {t.identity[1]} as training "
                   f"stimulus {by_identity[t.identity]}")
        else:
            continue
        raise EvaluationError(f"test stimulus {t.path} was used to train the cue models in {cues_dir} ({why}); "
                              f"evaluate on held-out stimuli (e.g. 'flatland generate' with another --seed)")
    if missing:
        return [(f"warning: {len(missing)} of {len(missing) + len(found)} training stimuli listed in {index_path} "
                 f"were not found (e.g. {missing[0]}); the test set was checked for overlap against the others only")]
    return []


def _load_cue_models(cues_dir: Path) -> dict:
    from flatland_ppl.evaluation.cues import load_cue_models

    cues_dir = Path(cues_dir)
    if not cues_dir.is_dir():
        raise EvaluationError(f"--cues {cues_dir}: no such folder of cue models (run 'flatland train-cues')")
    models = load_cue_models(cues_dir)
    if not models:
        raise EvaluationError(f"--cues {cues_dir}: no cue models in this folder (run 'flatland train-cues')")
    return models


def _refuse_other_stimuli(folder: Path, test: Sequence[EvalStimulus]) -> None:
    """Stored results must belong to these very stimulus files (same content), or the folder is refused."""
    for t in test:
        stored = load_result(folder, t.stem)
        if stored is not None and stored.get("sha256") != t.sha256:
            raise EvaluationError(f"{folder / (t.stem + '.json')} was computed for another stimulus than {t.path} "
                                  f"(the file contents differ); use another --out")


# -- figures ---------------------------------------------------------------------------------------------------

def _save_figure(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


def scatter_figure(models: dict[str, list[Judgement]], reference: list[Judgement], *, reference_name: str):
    """Figure-3 style: one row per model, columns goal / relation / strength; x = reference, y = model. The
    reference is called ``reference_name`` ("ground truth", "humans" or "synthetic observers"). Returns the
    matplotlib Figure (the caller closes it)."""
    import matplotlib.pyplot as plt

    ref = measure_vectors(reference)
    rng = np.random.default_rng(0)
    discrete = reference_name == "ground truth"
    fig, axes = plt.subplots(len(models), 3, figsize=(10, 3.1 * len(models)), squeeze=False)
    titles = {"goal": "goal labels", "relation": "relationship", "strength": "strength: P(stronger) - P(weaker)"}
    for row, (name, judged) in enumerate(models.items()):
        vec = measure_vectors(judged)
        for col, m in enumerate(MEASURES):
            ax = axes[row, col]
            x = ref[m] + (rng.uniform(-0.04, 0.04, len(ref[m])) if discrete else 0.0)  # jitter 0/1 truth only
            ax.scatter(x, vec[m], s=14, alpha=0.6, color=f"C{row}", edgecolors="none")
            lo = -1.05 if m == "strength" else -0.05
            ax.plot([lo, 1.05], [lo, 1.05], color="0.7", lw=0.8, zorder=0)
            ax.set_xlim(lo, 1.05)
            ax.set_ylim(lo, 1.05)
            r = pearson(ref[m], vec[m])
            ax.text(0.04, 0.93, f"r = {_fmt(r)}", transform=ax.transAxes, va="top")
            ax.set_title(f"{DISPLAY_NAMES.get(name, name)}: {titles[m]}", fontsize=10)
            ax.set_xlabel(reference_name)
            if col == 0:
                ax.set_ylabel("model")
    fig.tight_layout()
    return fig


def plot_scatter(models: dict[str, list[Judgement]], reference: list[Judgement], path: Path, *,
                 reference_name: str) -> Path:
    """:func:`scatter_figure`, written to ``path`` (atomically)."""
    import matplotlib.pyplot as plt

    fig = scatter_figure(models, reference, reference_name=reference_name)
    _save_figure(fig, path)
    plt.close(fig)
    return path


def entropy_figure(entropies: dict[str, np.ndarray], n_labels: int = len(GENERIC_LABELS), *,
                   synthetic: bool = False):
    """The distribution of per-agent goal entropies (bits) per judge, with its mean; the judge ``humans`` is
    called "Synthetic observers" when ``synthetic``. Returns the matplotlib Figure (the caller closes it)."""
    import matplotlib.pyplot as plt

    names = list(entropies)
    fig, ax = plt.subplots(figsize=(1.6 * len(names) + 2, 4))
    data = [np.asarray(entropies[n], dtype=float) for n in names]
    ax.boxplot(data, showfliers=False, widths=0.5)
    ax.set_xticks(range(1, len(names) + 1), [judge_name(n, synthetic=synthetic) for n in names])
    rng = np.random.default_rng(0)
    for i, d in enumerate(data, start=1):
        ax.scatter(i + rng.uniform(-0.12, 0.12, len(d)), d, s=12, alpha=0.6, color=f"C{i - 1}", edgecolors="none")
        ax.plot([i - 0.3, i + 0.3], [d.mean()] * 2, color="k", lw=1.5)
    ax.axhline(math.log2(n_labels), color="0.6", ls="--", lw=0.8)
    ax.text(0.6, math.log2(n_labels), "uniform", va="bottom", fontsize=8, color="0.4")
    ax.set_ylim(-0.1, math.log2(n_labels) + 0.3)
    ax.set_ylabel("goal entropy per agent (bits)")
    ax.set_title("How certain each judge is about the goals (black: mean)")
    fig.tight_layout()
    return fig


def plot_entropy(entropies: dict[str, np.ndarray], path: Path, n_labels: int = len(GENERIC_LABELS), *,
                 synthetic: bool = False) -> Path:
    """:func:`entropy_figure`, written to ``path`` (atomically)."""
    import matplotlib.pyplot as plt

    fig = entropy_figure(entropies, n_labels, synthetic=synthetic)
    _save_figure(fig, path)
    plt.close(fig)
    return path


# -- the table -------------------------------------------------------------------------------------------------

def _fmt(x) -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.3f}"


def _finite(obj):
    """A JSON-able copy with NaN / inf as null."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


TRUTH_COLUMNS = (("goal_r", "goal r"), ("relation_r", "relation r"), ("strength_r", "strength r"),
                 ("goal_accuracy", "goal acc"), ("relation_accuracy", "relation acc"),
                 ("strength_accuracy", "strength acc"), ("goal_brier", "goal Brier"),
                 ("relation_brier", "relation Brier"), ("strength_brier", "strength Brier"),
                 ("goal_entropy_bits", "goal entropy (bits)"))


def table_markdown(table: dict) -> str:
    """Table 1 as Markdown: against ground truth, and against the responses of ``--humans`` when there are any
    (called humans, or synthetic observers when the file says it is simulated, with the note on circularity)."""
    truth = table["against_truth"]
    h = table.get("humans") or {}
    synthetic = bool(h.get("synthetic"))
    lines = [f"## Against ground truth ({table['n_stimuli']} test stimuli)", "",
             "| model | " + " | ".join(label for _, label in TRUTH_COLUMNS) + " |",
             "|---|" + "---:|" * len(TRUTH_COLUMNS)]
    for name, s in truth.items():
        lines.append(f"| {judge_name(name, synthetic=synthetic)} | "
                     + " | ".join(_fmt(s[k]) for k, _ in TRUTH_COLUMNS) + " |")
    lines += ["", ("r: Pearson correlation with the one-hot truth (goal: stimuli x agents x 12 labels; relation: x 3; "
                   "strength: P(stronger) - P(weaker) vs the sign of f_0 - f_1); acc: the most probable answer "
                   "(a tie of k answers within 0.001 counts 1/k); Brier: multi-class (0 is perfect).")]
    against = table.get("against_humans")
    if against:
        if synthetic:
            heading = (f"## Against synthetic observers ({h['n_stimuli']} stimuli, {h['n_subjects']} simulated "
                       "subjects) — SYNTHETIC responses, not people")
        else:
            heading = f"## Against humans ({h['n_stimuli']} stimuli, {h['n_subjects']} subjects)"
        lines += ["", heading, "", "| model | goal r | relation r | strength r |", "|---|---:|---:|---:|"]
        for name, c in against.items():
            lines.append(f"| {judge_name(name, synthetic=synthetic)} | " + " | ".join(_fmt(c[m]) for m in MEASURES)
                         + " |")
        inter = table["inter_subject"]
        cells = [f"{_fmt(inter[m]['mean'])} [{_fmt(inter[m]['low'])}, {_fmt(inter[m]['high'])}]" for m in MEASURES]
        lines += ["| inter-subject | " + " | ".join(cells) + " |", "",
                  (f"inter-subject: split-half correlation{' between the simulated subjects' if synthetic else ''}, "
                   f"Spearman–Brown corrected, mean [95% interval] over {inter['n_boot']} random splits.")]
        if h.get("n_contradictory"):
            lines += ["", (f"{h['n_contradictory']} of {h['n_responses']} responses contradict themselves (help with "
                           "hinder, or a relationship the help / hinder answers rule out: "
                           "`flatland_ppl.evaluation.humans.response_contradiction`).")]
        if synthetic:
            lines += ["", CIRCULARITY_NOTE]
    return "\n".join(lines) + "\n"


# -- the command -----------------------------------------------------------------------------------------------

_HUMAN_MEASURES = {"goals": "goal", "relationship": "relation", "strength": "strength"}


def _rename(result: dict, *, pick: str | None = None) -> dict:
    """A ``flatland_ppl.evaluation.humans`` result with this module's measure names (goal, relation, strength)."""
    out = {_HUMAN_MEASURES.get(k, k): v for k, v in result.items()}
    return {m: out[m][pick] for m in MEASURES} if pick else out


def _load_humans(path: Path, test: Sequence[EvalStimulus]):
    """(responses restricted to the test stimuli, their judgements by stem)."""
    from flatland_ppl.evaluation.humans import HumanResponses, human_judgements, load_human_csv

    responses = load_human_csv(path)
    stems = {t.stem for t in test}
    kept = tuple(r for r in responses.responses if r.stimulus in stems)
    if not kept:
        named = ", ".join(responses.stimuli[:3]) + (", ..." if len(responses.stimuli) > 3 else "")
        raise EvaluationError(f"--humans {path}: the responses rate none of the {len(stems)} test stimuli "
                              f"(they name {named})")
    responses = HumanResponses(responses.path, kept, responses.comments)
    return responses, human_judgements(responses)


def evaluate(test_dir, cues_dir, out_dir, *, model=None, humans=None, observer: Observer | Mapping | None = None,
             budget: SearchBudget = SearchBudget(), execution: Execution = Execution(), scheduler=None,
             n_boot: int = 1000) -> dict:
    """Run GSPI and the cue models on every test stimulus, score them, write the table and figures.

    Everything is checked before any inference runs. GSPI runs through :func:`~flatland_ppl.evaluation.batch.run_batch`
    (``execution.workers`` processes, or the Dask cluster at ``scheduler``); stored results are reused. The
    observer is the model file's, or ``observer`` (an ``Observer``, or a mapping of fields to override);
    ``budget`` is the planner's search, ``budget.seed`` also seeds the bootstrap. Returns the content of
    ``table1.json``.
    """
    from flatland_ppl.gspi.model_file import load_model_file
    from flatland_ppl.gspi.prepare import settle_observer

    progress, workers, cache_dir, seed = execution.progress, execution.workers, execution.cache_dir, budget.seed
    test_dir, cues_dir, out_dir = Path(test_dir), Path(cues_dir), Path(out_dir)
    mf = load_model_file(model)  # fail early, before any planning
    test = load_test_set(test_dir, mf.goal_types)
    labels = test[0].targets.goal_labels
    cue_models = _load_cue_models(cues_dir)
    for name, cue in cue_models.items():
        if cue_goal_labels(cue) != labels:
            raise EvaluationError(f"{cues_dir / name}: the cue model answers {len(cue_goal_labels(cue))} goal "
                                  f"labels, the test stimuli have {len(labels)} under the model file's goal types "
                                  f"({', '.join(mf.goal_types)}): train cue models on stimuli like the test set")
    warnings = check_held_out(test, cues_dir)
    resolved = settle_observer(mf, observer)
    if humans is not None and labels != GENERIC_LABELS:
        raise EvaluationError(f"--humans: human responses use the paper's 12 goal labels; these stimuli have "
                              f"{len(labels)}")
    human_data = _load_humans(Path(humans), test) if humans is not None else None
    if n_boot < 1:
        raise EvaluationError(f"--bootstrap must be >= 1, got {n_boot}")
    out_dir.mkdir(parents=True, exist_ok=True)
    folders = {"gspi": out_dir / "gspi", **{name: out_dir / name for name in cue_models}}
    for folder in folders.values():
        _refuse_other_stimuli(folder, test)

    # what the GSPI results depend on (the model file by content, so a moved or copied file is the same; the
    # observer by its beta, and by any other field set apart from the model file's; the code by its fingerprint)
    settings = {"model_sha256": file_sha256(Path(mf.path)), "beta": resolved.beta, "stride": budget.stride,
                "simulations": budget.simulations, "depth": budget.depth, "seed": seed, "gspi_code": source_fingerprint(JUDGEMENT_CODE)}
    settings.update({f"observer_{k}": v for k, v in resolved.to_dict().items()
                     if k != "beta" and v != getattr(mf.observer, k)})
    run = partial(gspi_judgement, settings={**settings, "model": str(Path(mf.path).resolve()),
                                            "observer": resolved.to_dict(),
                                            "cache_dir": str(cache_dir) if cache_dir else None})
    items = [(t.stem, str(t.path)) for t in test]
    records = {"gspi": run_batch(run, items, folders["gspi"], workers=workers, scheduler=scheduler,
                                 progress=progress, settings=settings, desc="GSPI")}
    cue_source = {"cues_sha256": file_sha256(cues_dir / "cues.json")}  # cues.json changes with every training
    for name, cue in cue_models.items():
        records[name] = run_batch(partial(_cue_judgement, cue, name), items, folders[name], workers=1,
                                  progress=progress, settings={**cue_source, "model": name}, desc=name)

    stems = [t.stem for t in test]
    judged = {name: [check_judgement(Judgement.from_json(r[s]), f"{folders[name] / s}.json", len(labels))
                     for s in stems] for name, r in records.items()}
    targets = [t.targets for t in test]
    against_truth = {name: score(j, targets) for name, j in judged.items()}
    against_truth["gspi"]["strength_difference_r"] = pearson([records["gspi"][s]["strength_difference"] for s in stems],
                                                             [t.strength_difference for t in targets])
    entropies = {name: np.array([r[s]["goal_entropy_bits"] for s in stems]).ravel() for name, r in records.items()}
    table = {"schema": "flatland-table1/1", "n_stimuli": len(test), "stimuli": stems, "goal_labels": list(labels),
             "against_truth": against_truth, "against_humans": None, "humans": None, "inter_subject": None,
             "gspi_settings": {**settings, "model": str(mf.path)},
             "gspi_seconds_mean": float(np.mean([r["seconds"] for r in records["gspi"].values()])),
             "test_dir": str(test_dir), "cues_dir": str(cues_dir), "warnings": warnings}
    if human_data is None:
        reference, reference_name = [truth_judgement(t) for t in targets], "ground truth"
    else:
        from flatland_ppl.evaluation.humans import (
            inter_subject_correlations,
            model_human_correlations,
            response_contradiction,
        )

        responses, hj = human_data
        rated = [s for s in stems if s in hj]
        target_of, by_stem = dict(zip(stems, targets)), {name: dict(zip(stems, j)) for name, j in judged.items()}
        table["against_humans"] = {name: _rename(model_human_correlations(j, hj), pick="r")
                                   for name, j in by_stem.items()}
        against_truth["humans"] = score([hj[s] for s in rated], [target_of[s] for s in rated])
        table["inter_subject"] = _rename(inter_subject_correlations(responses, n_boot=n_boot, seed=seed))
        contradictory = sum(
            response_contradiction([[GENERIC_LABELS[g] for g in chosen] for chosen in r.goals],
                                   RELATIONS[r.relationship]) is not None for r in responses.responses)
        table["humans"] = {"file": str(humans), "n_stimuli": len(rated), "n_subjects": len(responses.subjects),
                           "synthetic": bool(responses.synthetic), "label": responses_label(responses.synthetic),
                           "n_responses": len(responses.responses), "n_contradictory": contradictory}
        entropies["humans"] = np.array([entropy_bits(hj[s].goal_probs) for s in rated]).ravel()
        reference, reference_name = [hj[s] for s in rated], responses_label(responses.synthetic)
        judged = {name: [by_stem[name][s] for s in rated] for name in by_stem}

    table = _finite(table)
    write_json(out_dir / "table1.json", table)
    markdown = table_markdown(table)
    tmp = out_dir / f".table1.md.{os.getpid()}.tmp"
    tmp.write_text(markdown)
    os.replace(tmp, out_dir / "table1.md")
    plot_scatter(judged, reference, out_dir / "scatter.png", reference_name=reference_name)
    plot_entropy(entropies, out_dir / "entropy.png", len(labels),
                 synthetic=bool(human_data is not None and human_data[0].synthetic))
    return table


__all__ = ["CIRCULARITY_NOTE", "DISPLAY_NAMES", "SYNTHETIC_NAME", "EvalStimulus", "check_held_out", "entropy_figure",
           "evaluate", "gspi_judgement", "judge_name", "load_test_set", "plot_entropy", "plot_scatter",
           "responses_label", "scatter_figure", "table_markdown"]
