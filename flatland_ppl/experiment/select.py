"""``flatland experiment select``: choose N stimuli for the human experiment from a generated pool.

The paper's 30 animations were picked by hand from a large generated set "for variety and for ambiguity, so
that responses spread over interpretations". This module makes that choice a reproducible computation: a
greedy maximisation of

    F(S) = C(S) + w_a * sum_{s in S} a(s) + w_s * sum_{s in S} d(s)

over sets S of N pool stimuli, where

- **C, variety**: the coverage of the ground truth's strata (``FEATURES``: each agent's goal type, the
  relationship, which agent is stronger, the size of the strength difference, the layout's family, the
  layout, each object's mass against the agents'). For feature k with weight w_k, C adds
  ``w_k / W * sqrt(c_v) / r_k`` over its values v, where c_v counts the chosen stimuli (agents, objects) in
  stratum v, W is the sum of the weights and r_k the most values one stimulus has for k (2 for a per-agent
  feature). The square root is concave, so a stratum's second stimulus gains less than its first
  (1, then 0.41, 0.32, ...) and the counts are spread as evenly as the pool allows; a stimulus whose every
  stratum is new gains 1 (a little less when both agents share a new goal type).
- **a, ambiguity** (weight ``ambiguity_weight``, from GSPI's judgement of the stimulus, ``flatland evaluate``'s
  ``gspi/``): the mean of the normalised entropies (entropy / log K, in [0, 1]) of GSPI's posterior over the
  goals (the mean over the two agents), the relationship and the strength comparison. 1 is a uniform
  posterior, 0 a certain one.
- **d, separation** (weight ``separation_weight``, from GSPI's and the cue models' judgements, ``cue1/`` ...):
  the expected disagreement between GSPI and the cue models, the Jensen-Shannon divergence in bits (in
  [0, 1]) between GSPI's and a cue model's goal (mean over the agents), relationship and comparison
  judgements, averaged over the three and over the cue models. Stimuli where the models disagree are those
  where people's answers tell the models apart.

C is monotone submodular and the other two terms are modular, so the greedy choice (each step adds the
stimulus of the largest marginal gain) is within 1 - 1/e of the best set. Ties (within 1e-9) go to the
stimulus first in a permutation of the pool drawn from ``seed``, so the choice is a function of the pool,
the judgements, the weights and the seed.

Outputs (``write_selection``): ``selection.json`` (everything below), ``selection.csv`` (one row per chosen
stimulus, in the order picked), ``stimuli.txt`` (the chosen stimulus files, one per line, relative to the
folder of stimuli.txt: ``flatland experiment build OUT/stimuli.txt`` reads it), ``report.md`` (what was chosen and why: each pick's strata, the strata that were new when it was
picked, its ambiguity and separation and the gain of each term; pool-vs-chosen coverage) and
``selection.png`` (ambiguity against separation, pool and chosen; the share of each stratum in both).
"""

from __future__ import annotations

import csv
import io
import json
import math
import numbers
import os
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from flatland_ppl.agents.goals import Goal
from flatland_ppl.errors import EvaluationError, SettingsError, UsageError
from flatland_ppl.evaluation.batch import load_result
from flatland_ppl.evaluation.metrics import check_judgement
from flatland_ppl.evaluation.targets import Judgement
from flatland_ppl.physics.files import atomic_open, file_sha256
from flatland_ppl.vocabulary import RELATIONS

SCHEMA = "flatland-selection/1"
TIE = 1e-9  # marginal gains closer than this are a tie, broken by the seeded permutation
MAX_EXACT_GAPS = 8  # more distinct strength differences than this in a pool are binned into terciles
AMBIGUOUS = 0.05  # the report counts the stimuli at least this ambiguous
OUTPUTS = ("selection.json", "selection.csv", "stimuli.txt", "report.md", "selection.png")


class Feature(NamedTuple):
    key: str
    title: str
    weight: float


#: The strata of a stimulus's ground truth that the selection covers, with their weights in C.
FEATURES = (
    Feature("goal_type", "goal type (each agent)", 1.0),
    Feature("relationship", "relationship", 1.0),
    Feature("stronger", "stronger agent", 1.0),
    Feature("strength_gap", "strength difference (absolute)", 1.0),
    Feature("layout_family", "layout family", 1.0),
    Feature("layout", "layout", 0.5),
    Feature("object_mass", "object mass (against the agents')", 1.0),
)
FEATURE_WEIGHTS = {f.key: f.weight for f in FEATURES}
TITLES = {f.key: f.title for f in FEATURES}


class PoolStimulus(NamedTuple):
    stem: str  # "stim_00003"
    path: Path  # the file, under the pool folder as it was given
    sha256: str
    agents: tuple[str, str]  # the agents' names
    goal_labels: tuple[str, str]  # the true 12-way labels ("ball → red", "help", ...)
    relationship: str
    strengths: tuple[float, float]
    layout: str
    strata: dict[str, tuple[str, ...]]  # feature key -> this stimulus's values


class Pick(NamedTuple):
    """One greedy step: the pool index chosen and its marginal gains (the weighted terms; total = their sum)."""

    index: int
    coverage: float
    ambiguity: float
    separation: float
    total: float
    new_strata: tuple[tuple[str, str], ...]  # (feature key, value) with no chosen stimulus before this one


# -- scores of one stimulus (pure) -----------------------------------------------------------------------------

def normalised_entropy(p) -> float:
    """Entropy of the distribution ``p`` over its last axis divided by log K: 0 certain, 1 uniform."""
    p = np.asarray(p, dtype=float)
    k = p.shape[-1]
    if k < 2:
        return 0.0
    h = -(p * np.log(np.clip(p, 1e-300, 1.0))).sum(axis=-1)
    return float(np.clip(np.mean(h) / math.log(k), 0.0, 1.0))


def ambiguity(j: Judgement) -> float:
    """The mean normalised entropy of the goal (mean over the agents), relationship and comparison posteriors."""
    return float(np.mean([normalised_entropy(j.goal_probs), normalised_entropy(j.relationship_probs),
                          normalised_entropy(j.comparison_probs)]))


def js_bits(p, q) -> float:
    """Jensen-Shannon divergence in bits of two distributions over their last axis, the mean over leading
    axes: 0 when they agree, 1 when their supports are disjoint."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    m = (p + q) / 2

    def kl(a):
        return (a * (np.log2(np.clip(a, 1e-300, 1.0)) - np.log2(np.clip(m, 1e-300, 1.0)))).sum(axis=-1)

    return float(np.clip(np.mean((kl(p) + kl(q)) / 2), 0.0, 1.0))


def separation(gspi: Judgement, cue: Judgement) -> float:
    """The mean Jensen-Shannon divergence (bits) between two judgements' goal (mean over the agents),
    relationship and comparison distributions."""
    return float(np.mean([js_bits(gspi.goal_probs, cue.goal_probs),
                          js_bits(gspi.relationship_probs, cue.relationship_probs),
                          js_bits(gspi.comparison_probs, cue.comparison_probs)]))


# -- the greedy choice (pure) ----------------------------------------------------------------------------------

def _scales(strata: Sequence[Mapping[str, Sequence[str]]], weights: Mapping[str, float]) -> dict[str, float]:
    """w_k / (W r_k) per feature: a stimulus whose strata are all new (and distinct) gains 1."""
    total = sum(weights.values())
    if total <= 0:
        return {k: 0.0 for k in weights}
    return {k: w / total / max(1, max((len(s[k]) for s in strata), default=1)) for k, w in weights.items()}


def coverage_value(strata: Sequence[Mapping[str, Sequence[str]]], chosen: Sequence[int],
                   weights: Mapping[str, float] = FEATURE_WEIGHTS) -> float:
    """C(S) of the stimuli ``chosen`` (indices into ``strata``)."""
    scales = _scales(strata, weights)
    value = 0.0
    for key, scale in scales.items():
        counts = Counter(v for i in chosen for v in strata[i][key])
        value += scale * sum(math.sqrt(c) for c in counts.values())
    return value


def greedy(strata: Sequence[Mapping[str, Sequence[str]]], n: int, *, weights: Mapping[str, float] = FEATURE_WEIGHTS,
           ambiguity: Sequence[float] | None = None, separation: Sequence[float] | None = None,
           ambiguity_weight: float = 0.0, separation_weight: float = 0.0, seed: int = 0) -> list[Pick]:
    """Pick ``n`` of the stimuli whose strata are ``strata`` (per stimulus: feature key -> values) greedily by
    F(S) = C(S) + w_a sum a + w_s sum d (module docstring); ``ambiguity`` / ``separation`` are per stimulus
    (None: that term is off). Ties go to the earlier stimulus in ``permutation(seed)`` of the pool."""
    size = len(strata)
    if not 1 <= n <= size:
        raise SettingsError(f"greedy: n must be 1..{size} (the pool), got {n}")
    scales = _scales(strata, weights)
    a = np.zeros(size) if ambiguity is None else np.asarray(ambiguity, dtype=float) * ambiguity_weight
    d = np.zeros(size) if separation is None else np.asarray(separation, dtype=float) * separation_weight
    order = np.random.default_rng(seed).permutation(size)
    counts = {k: Counter() for k in scales}
    left, picks = [int(i) for i in order], []
    for _ in range(n):
        best = None
        for i in left:  # in permutation order: a later stimulus replaces the best only if it gains more
            gain = 0.0
            for key, scale in scales.items():
                mine = Counter(strata[i][key])
                gain += scale * sum(math.sqrt(counts[key][v] + m) - math.sqrt(counts[key][v]) for v, m in mine.items())
            total = gain + a[i] + d[i]
            if best is None or total > best[0] + TIE:
                best = (total, i, gain)
        total, i, gain = best
        new = tuple((key, v) for key in scales for v in dict.fromkeys(strata[i][key]) if counts[key][v] == 0)
        for key in scales:
            counts[key].update(strata[i][key])
        picks.append(Pick(i, gain, float(a[i]), float(d[i]), float(total), new))
        left.remove(i)
    return picks


# -- the pool --------------------------------------------------------------------------------------------------

def layout_family(layout: str) -> str:
    """The family of a layout name: empty, split, corner, tee, cross or stub (split-v and split-h are mirrors)."""
    return layout.split("-")[0]


def _goal_type(scene, agent: int, truth_goal: dict, label: str) -> str:
    """The goal's kind from the agent's viewpoint, landmark colours left out: "self → landmark", "ball →
    landmark", "approach other", "approach ball", "avoid other", "help", "hinder", ..."""
    if label in ("help", "hinder"):
        return label
    goal = Goal.from_dict(scene, truth_goal)
    generic = goal.generic_label(scene, agent)
    if goal.kind == "on":
        return generic.split(" → ")[0] + " → landmark"
    return generic


def _mass_class(scene, obj: int) -> str:
    masses = [scene.entities[a].mass for a in scene.agent_indices]
    m = scene.entities[obj].mass
    if m < min(masses):
        return "lighter than both agents"
    if m > max(masses):
        return "heavier than both agents"
    return "between the agents"


def _gap_labels(gaps: Sequence[float]) -> list[str]:
    """The strength difference's stratum: its value when the pool has few distinct ones, else a tercile."""
    distinct = sorted(set(gaps))
    if len(distinct) <= MAX_EXACT_GAPS:
        return [f"{g:g}" for g in gaps]
    nonzero = np.array([g for g in gaps if g > 0])
    cuts = np.quantile(nonzero, [1 / 3, 2 / 3]) if len(nonzero) else np.array([0.0, 0.0])
    names = (f"small (< {cuts[0]:.3g})", f"medium ({cuts[0]:.3g}-{cuts[1]:.3g})", f"large (> {cuts[1]:.3g})")
    return ["0" if g == 0 else names[int(np.searchsorted(cuts, g, side="right"))] for g in gaps]


def load_pool(pool: Path) -> list[PoolStimulus]:
    """Every ``stim_*.npz`` of ``pool`` (sorted) with its strata; a one-line error for a missing or empty
    folder and for a file that is not a generated two-agent stimulus."""
    from flatland_ppl.physics.stimulus import load_stimulus

    pool = Path(pool)
    if not pool.is_dir():
        raise UsageError(f"--pool {pool}: no such folder of generated stimuli")
    paths = sorted(pool.glob("stim_*.npz"))
    if not paths:
        raise UsageError(f"--pool {pool}: no generated stimuli (stim_*.npz) in this folder ('flatland generate' "
                         "writes them)")
    out, gaps = [], []
    for path in paths:
        stim = load_stimulus(path)  # StimulusError names the file
        truth = stim.ground_truth or {}
        labels = (truth.get("outcomes") or {}).get("goal_labels")
        scene = stim.scene
        agents = scene.agent_indices
        if not labels or "relationship" not in truth or "generator" not in truth:
            raise UsageError(f"--pool: {path} has no generator ground truth (goal labels, relationship); select "
                             "from stimuli made by 'flatland generate'")
        if len(agents) != 2 or len(labels) != 2:
            raise UsageError(f"--pool: {path} has {len(agents)} agents; the experiment's stimuli have 2")
        f0, f1 = (float(f) for f in truth["strengths"])
        names = tuple(scene.entities[a].name for a in agents)
        stronger = f"{names[0]} stronger" if f0 > f1 else f"{names[1]} stronger" if f1 > f0 else "equal"
        strata = {
            "goal_type": tuple(_goal_type(scene, a, g, lab) for a, g, lab in zip(agents, truth["goals"], labels)),
            "relationship": (truth["relationship"],),
            "stronger": (stronger,),
            "strength_gap": (),  # filled in below, from the whole pool's differences
            "layout_family": (layout_family(scene.layout),),
            "layout": (scene.layout,),
            "object_mass": tuple(_mass_class(scene, o) for o in scene.object_indices),
        }
        gaps.append(abs(f0 - f1))
        out.append(PoolStimulus(path.stem, path, file_sha256(path), names, tuple(labels), truth["relationship"],
                                (f0, f1), scene.layout, strata))
    for stim, gap in zip(out, _gap_labels(gaps)):
        stim.strata["strength_gap"] = (gap,)
    return out


# -- the judgements --------------------------------------------------------------------------------------------

@dataclass
class Judgements:
    """GSPI's and the cue models' judgements of the pool, from a ``flatland evaluate --out`` folder."""

    folder: Path
    gspi: dict[str, Judgement]  # stem -> judgement
    cues: dict[str, dict[str, Judgement]]  # cue model -> stem -> judgement (complete models only)
    incomplete: dict[str, int] = field(default_factory=dict)  # cue model -> how many pool stimuli it lacks


def _read_judgements(folder: Path, pool: Sequence[PoolStimulus], who: str) -> tuple[dict[str, Judgement], list[str]]:
    """(the judgements in ``folder`` of the pool's stimuli, the stems that have none); a judgement computed
    for another file than the pool's (its SHA-256 differs) is an error."""
    found, missing = {}, []
    for s in pool:
        record = load_result(folder, s.stem)
        if record is None:
            missing.append(s.stem)
            continue
        where = folder / f"{s.stem}.json"
        if record.get("sha256") != s.sha256:
            raise EvaluationError(f"--judgements: {where} was computed for another stimulus than {s.path} (the "
                                  "file contents differ): evaluate this pool ('flatland evaluate --test POOL')")
        try:
            j = Judgement.from_json(record)
        except (KeyError, TypeError, ValueError):
            raise EvaluationError(f"--judgements: {where} holds no {who} judgement (goal_probs, relationship_probs, "
                                  "comparison_probs)") from None
        found[s.stem] = check_judgement(j, f"--judgements: {where}", np.shape(j.goal_probs)[-1])
    return found, missing


def _lacking(folder: Path, missing: Sequence[str], pool: Sequence[PoolStimulus], who: str) -> str:
    return (f"{len(missing)} of {len(pool)} pool stimuli have no {who} judgement in {folder} (e.g. {missing[0]}); "
            f"run 'flatland evaluate --test POOL --out {folder.parent}' on this pool (it resumes)")


def load_judgements(folder: Path, pool: Sequence[PoolStimulus], *, need_cues: bool) -> Judgements:
    """GSPI's judgement of every pool stimulus (``folder/gspi``) and the cue models' (every other sub-folder
    holding ``stim_*.json``); one-line errors when GSPI's, or with ``need_cues`` a cue model's, are missing."""
    folder = Path(folder)
    if not folder.is_dir():
        raise UsageError(f"--judgements {folder}: no such folder (give a 'flatland evaluate --out' folder)")
    if not (folder / "gspi").is_dir():
        raise UsageError(f"--judgements {folder}: no gspi/ folder in it (a 'flatland evaluate --out' folder holds "
                         "gspi/, cue1/, ...)")
    gspi, missing = _read_judgements(folder / "gspi", pool, "GSPI")
    if missing:
        raise EvaluationError(f"--judgements: {_lacking(folder / 'gspi', missing, pool, 'GSPI')}")
    names = sorted(p.name for p in folder.iterdir() if p.is_dir() and p.name != "gspi" and any(p.glob("stim_*.json")))
    cues, incomplete = {}, {}
    for name in names:
        judged, missing = _read_judgements(folder / name, pool, name)
        if missing and need_cues:
            raise EvaluationError(f"--separate: {_lacking(folder / name, missing, pool, name)}")
        if missing:
            incomplete[name] = len(missing)
            continue
        for s in pool:
            if np.shape(judged[s.stem].goal_probs) != np.shape(gspi[s.stem].goal_probs):
                raise EvaluationError(f"--judgements: {folder / name / s.stem}.json answers "
                                      f"{np.shape(judged[s.stem].goal_probs)[-1]} goal labels, GSPI "
                                      f"{np.shape(gspi[s.stem].goal_probs)[-1]}: both must come from one evaluation")
        cues[name] = judged
    if need_cues and not cues:
        raise UsageError(f"--separate needs cue-model judgements: {folder} holds GSPI's only (run 'flatland evaluate', "
                         "which judges with GSPI and the cue models)")
    return Judgements(folder, gspi, cues, incomplete)


# -- the selection ---------------------------------------------------------------------------------------------

@dataclass
class Selection:
    """A choice of stimuli from a pool and everything the report says about it."""

    pool_dir: str  # as given
    pool: list[PoolStimulus]
    picks: list[Pick]
    seed: int
    ambiguity_weight: float  # as used (0 without judgements)
    separation_weight: float
    judgements_dir: str | None
    ambiguity: np.ndarray | None  # per pool stimulus, or None without judgements
    separation: np.ndarray | None  # per pool stimulus (the mean over cue models), or None without cue judgements
    separation_by_cue: dict[str, np.ndarray]  # cue model -> per pool stimulus
    notes: list[str]

    @property
    def chosen(self) -> list[PoolStimulus]:
        return [self.pool[p.index] for p in self.picks]

    @property
    def objective(self) -> float:
        return float(sum(p.total for p in self.picks))


def select(pool_dir, n: int, *, judgements=None, ambiguity_weight: float | None = None, separation_weight: float = 0.0,
           seed: int = 0) -> Selection:
    """Choose ``n`` stimuli of the pool folder ``pool_dir`` (module docstring). ``judgements`` is a
    ``flatland evaluate --out`` folder of this pool; ``ambiguity_weight`` defaults to 1 with judgements (it
    needs them), ``separation_weight`` > 0 needs cue-model judgements in it."""
    for name, w in (("--ambiguity", ambiguity_weight), ("--separate", separation_weight)):
        if w is not None and not (isinstance(w, (int, float)) and math.isfinite(w) and w >= 0):
            raise SettingsError(f"{name} must be a number >= 0, got {w!r}")
    if judgements is None and ambiguity_weight:
        raise UsageError(f"--ambiguity {ambiguity_weight:g} needs --judgements (GSPI's posteriors, from 'flatland "
                         "evaluate --out')")
    if judgements is None and separation_weight:
        raise UsageError(f"--separate {separation_weight:g} needs --judgements with cue-model judgements (a "
                         "'flatland evaluate --out' folder)")
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise UsageError(f"--n must be a positive integer, got {n!r}")
    n = int(n)
    pool = load_pool(Path(pool_dir))
    if n > len(pool):
        raise UsageError(f"--n {n}: the pool {pool_dir} holds only {len(pool)} stimuli")
    notes, amb, sep, by_cue = [], None, None, {}
    if judgements is None:
        ambiguity_weight = 0.0
        notes.append("No --judgements: ambiguity and separation were not used; the choice is by variety alone.")
    else:
        ambiguity_weight = 1.0 if ambiguity_weight is None else float(ambiguity_weight)
        judged = load_judgements(Path(judgements), pool, need_cues=separation_weight > 0)
        amb = np.array([ambiguity(judged.gspi[s.stem]) for s in pool])
        by_cue = {name: np.array([separation(judged.gspi[s.stem], j[s.stem]) for s in pool])
                  for name, j in judged.cues.items()}
        if by_cue:
            sep = np.mean(list(by_cue.values()), axis=0)
        else:
            notes.append(f"{judgements} holds no cue-model judgements: separation is unknown.")
        for name, lacking in judged.incomplete.items():
            notes.append(f"{name} lacks judgements of {lacking} of the {len(pool)} pool stimuli; it was left out of "
                         "the separation.")
    picks = greedy([s.strata for s in pool], n, ambiguity=amb, separation=sep, ambiguity_weight=ambiguity_weight,
                   separation_weight=float(separation_weight), seed=seed)
    return Selection(str(pool_dir), pool, picks, int(seed), ambiguity_weight, float(separation_weight),
                     None if judgements is None else str(judgements), amb, sep, by_cue, notes)


# -- summaries -------------------------------------------------------------------------------------------------

def _sort_key(key: str):
    def k(value: str):
        if key == "relationship" and value in RELATIONS:
            return (0, RELATIONS.index(value), "")
        try:
            return (1, float(value), "")
        except ValueError:
            return (2, 0.0, value)
    return k


def coverage_table(selection: Selection) -> dict[str, dict[str, dict[str, int]]]:
    """feature -> stratum -> {"pool": count, "chosen": count} (a per-agent feature counts agents)."""
    out = {}
    for f in FEATURES:
        pool = Counter(v for s in selection.pool for v in s.strata[f.key])
        chosen = Counter(v for s in selection.chosen for v in s.strata[f.key])
        out[f.key] = {v: {"pool": pool[v], "chosen": chosen[v]} for v in sorted(pool, key=_sort_key(f.key))}
    return out


def evenness(counts: Sequence[int]) -> float | None:
    """The normalised entropy of the shares of ``counts`` (1: even over the strata, 0: one stratum)."""
    c = np.asarray([x for x in counts], dtype=float)
    if len(c) < 2 or c.sum() == 0:
        return None
    return normalised_entropy(c / c.sum())


def _stats(values: np.ndarray | None, idx: Sequence[int]) -> dict | None:
    if values is None:
        return None
    chosen = values[list(idx)]
    return {"pool_mean": float(values.mean()), "pool_median": float(np.median(values)),
            "chosen_mean": float(chosen.mean()), "chosen_median": float(np.median(chosen)),
            "pool_max": float(values.max())}


def summary(selection: Selection) -> dict:
    idx = [p.index for p in selection.picks]
    cov = coverage_table(selection)
    strata_pool = sum(len(v) for v in cov.values())
    strata_chosen = sum(1 for v in cov.values() for c in v.values() if c["chosen"])
    return {"strata_in_pool": strata_pool, "strata_covered": strata_chosen,
            "evenness": {k: {"pool": evenness([c["pool"] for c in v.values()]),
                             "chosen": evenness([c["chosen"] for c in v.values()])} for k, v in cov.items()},
            "ambiguity": _stats(selection.ambiguity, idx), "separation": _stats(selection.separation, idx),
            "separation_by_cue": {k: _stats(v, idx) for k, v in selection.separation_by_cue.items()},
            "coverage_value": coverage_value([s.strata for s in selection.pool], idx), "objective": selection.objective}


def _value(x):
    return None if x is None else float(x)


def chosen_records(selection: Selection) -> list[dict]:
    rows = []
    for rank, (p, s) in enumerate(zip(selection.picks, selection.chosen), start=1):
        rows.append({
            "rank": rank, "stimulus": s.stem, "file": s.path.name, "path": str(s.path), "sha256": s.sha256,
            "agents": list(s.agents), "goal_labels": list(s.goal_labels), "relationship": s.relationship,
            "strengths": list(s.strengths), "layout": s.layout, "strata": {k: list(v) for k, v in s.strata.items()},
            "new_strata": [{"feature": k, "value": v} for k, v in p.new_strata],
            "ambiguity": None if selection.ambiguity is None else float(selection.ambiguity[p.index]),
            "separation": None if selection.separation is None else float(selection.separation[p.index]),
            "separation_by_cue": {k: float(v[p.index]) for k, v in selection.separation_by_cue.items()},
            "gain": {"coverage": p.coverage, "ambiguity": p.ambiguity, "separation": p.separation, "total": p.total},
        })
    return rows


def selection_json(selection: Selection) -> dict:
    return {"schema": SCHEMA, "pool": selection.pool_dir, "n_pool": len(selection.pool), "n": len(selection.picks),
            "seed": selection.seed, "judgements": selection.judgements_dir,
            "cue_models": sorted(selection.separation_by_cue),
            "weights": {"coverage": dict(FEATURE_WEIGHTS), "ambiguity": selection.ambiguity_weight,
                        "separation": selection.separation_weight},
            "chosen": chosen_records(selection), "coverage": coverage_table(selection), "summary": summary(selection),
            "notes": list(selection.notes)}


# -- the report ------------------------------------------------------------------------------------------------

def _f(x, digits: int = 3) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _short(key: str) -> str:
    return TITLES[key].split(" (")[0]


def _strata_cell(s: PoolStimulus) -> str:
    goals = ", ".join(f"{a}: {g}" for a, g in zip(s.agents, s.goal_labels))
    return (f"{goals}; {s.relationship}; {s.agents[0]} {s.strengths[0]:g} vs {s.agents[1]} {s.strengths[1]:g}; "
            f"{s.layout}; object {', '.join(s.strata['object_mass'])}")


def report_markdown(selection: Selection) -> str:
    """What was chosen and why, and how the chosen stimuli compare with the pool."""
    sm = summary(selection)
    n, size = len(selection.picks), len(selection.pool)
    cues = sorted(selection.separation_by_cue)
    command = f"flatland experiment select --pool {selection.pool_dir} --n {n}"
    if selection.judgements_dir:
        command += (f" --judgements {selection.judgements_dir} --ambiguity {selection.ambiguity_weight:g}"
                    f" --separate {selection.separation_weight:g}")
    command += f" --seed {selection.seed}"
    lines = [f"# Stimulus selection: {n} of {size} generated stimuli", "", f"`{command}`", "",
             f"- pool: `{selection.pool_dir}` ({size} stimuli); seed {selection.seed} (breaks ties)",
             f"- judgements: `{selection.judgements_dir}` (GSPI" + (f"; cue models {', '.join(cues)})"
                                                                   if cues else ")")
             if selection.judgements_dir else "- judgements: none",
             f"- objective: variety (coverage of the ground truth's strata, weight 1) + ambiguity x "
             f"{selection.ambiguity_weight:g} + separation x {selection.separation_weight:g}; F = "
             f"{sm['objective']:.3f} (coverage {sm['coverage_value']:.3f})",
             f"- strata covered: {sm['strata_covered']} of the {sm['strata_in_pool']} in the pool", ""]
    if selection.notes:
        lines += [f"**Note.** {note}" for note in selection.notes] + [""]
    lines += ["## How the choice is made", "",
              "Greedy: each step adds the stimulus with the largest gain in F(S) = C(S) + w_a Σ a + w_s Σ d "
              "(ties broken by a permutation of the pool drawn from the seed).",
              "",
              "- **C, variety**: for each feature below, the square root of the count of chosen stimuli in each "
              "stratum, summed, scaled so that a stimulus all of whose strata are new gains 1 (0.71 for the goal type "
              "when both agents share a new one). A stratum's first "
              "stimulus gains 1, its second 0.41, its third 0.32, so the counts spread evenly over the strata. "
              "Feature weights: " + ", ".join(f"{f.title} {f.weight:g}" for f in FEATURES) + ".",
              "- **a, ambiguity**: the mean normalised entropy (0 certain, 1 uniform) of GSPI's posterior over the "
              "goals (mean over the agents), the relationship and the strength comparison: stimuli whose "
              "interpretation is open, so that responses spread.",
              "- **d, separation**: the Jensen–Shannon divergence (bits, 0–1) between GSPI's and each cue model's "
              "goal, relationship and comparison judgements, averaged: stimuli on which the models' predictions "
              "of the answers differ most.", ""]
    lines += [f"## Coverage: pool against chosen ({size} and {n} stimuli)", "",
              "A per-agent feature (goal type) counts agents; evenness is the normalised entropy of the shares "
              "(1: even over the strata).", ""]
    cov = coverage_table(selection)
    for f in FEATURES:
        ev = sm["evenness"][f.key]
        lines += [f"**{f.title}** — evenness: pool {_f(ev['pool'], 2)}, chosen {_f(ev['chosen'], 2)}", "",
                  "| stratum | pool | chosen |", "|---|---:|---:|"]
        pool_total = sum(c["pool"] for c in cov[f.key].values()) or 1
        chosen_total = sum(c["chosen"] for c in cov[f.key].values()) or 1
        for v, c in cov[f.key].items():
            lines.append(f"| {v} | {c['pool']} ({100 * c['pool'] / pool_total:.0f}%) | "
                         f"{c['chosen']} ({100 * c['chosen'] / chosen_total:.0f}%) |")
        lines.append("")
    if selection.ambiguity is not None or selection.separation is not None:
        lines += ["## Ambiguity and separation: pool against chosen", "",
                  "| score | pool mean | pool median | pool max | chosen mean | chosen median |",
                  "|---|---:|---:|---:|---:|---:|"]
        rows = [("ambiguity (GSPI)", sm["ambiguity"]), ("separation (mean over cue models)", sm["separation"])]
        rows += [(f"separation from {k}", v) for k, v in sm["separation_by_cue"].items()]
        for name, st in rows:
            if st is not None:
                lines.append(f"| {name} | {_f(st['pool_mean'])} | {_f(st['pool_median'])} | {_f(st['pool_max'])} | "
                             f"{_f(st['chosen_mean'])} | {_f(st['chosen_median'])} |")
        lines.append("")
        if selection.ambiguity is not None:
            idx = [p.index for p in selection.picks]
            open_pool = int((selection.ambiguity >= AMBIGUOUS).sum())
            open_chosen = int((selection.ambiguity[idx] >= AMBIGUOUS).sum())
            lines += [f"GSPI's ambiguity is at least {AMBIGUOUS:g} on {open_pool} of the {size} pool stimuli; "
                      f"{open_chosen} of them are among the {n} chosen.", ""]
    lines += ["## The chosen stimuli, in the order picked", "",
              "Gains are the marginal gains of F when the stimulus was picked (coverage, w_a a, w_s d); *new* names "
              "the strata no earlier pick was in.", "",
              "| # | stimulus | ground truth | new strata | ambiguity | separation | gain: coverage + ambiguity + "
              "separation = total |", "|---:|---|---|---|---:|---:|---|"]
    for rank, (p, s) in enumerate(zip(selection.picks, selection.chosen), start=1):
        new = "; ".join(f"{_short(k)}: {v}" for k, v in p.new_strata) or "none"
        a = None if selection.ambiguity is None else selection.ambiguity[p.index]
        d = None if selection.separation is None else selection.separation[p.index]
        lines.append(f"| {rank} | {s.stem} | {_strata_cell(s)} | {new} | {_f(a)} | {_f(d)} | "
                     f"{p.coverage:.3f} + {p.ambiguity:.3f} + {p.separation:.3f} = {p.total:.3f} |")
    lines += ["", "Written by `flatland experiment select`; `stimuli.txt` lists the chosen files in this order."]
    return "\n".join(lines) + "\n"


# -- the figure ------------------------------------------------------------------------------------------------

def plot_selection(selection: Selection, path: Path) -> Path:
    """Ambiguity against separation (pool grey, chosen numbered) and each feature's shares, pool against chosen."""
    import matplotlib.pyplot as plt
    from matplotlib.gridspec import GridSpec

    cov = coverage_table(selection)
    fig = plt.figure(figsize=(15, 15))
    grid = GridSpec(4, 4, figure=fig, height_ratios=[1.3, 1, 1, 1])
    ax = fig.add_subplot(grid[0, :2])
    idx = [p.index for p in selection.picks]
    if selection.ambiguity is None:
        ax.text(0.5, 0.5, "no --judgements:\nambiguity and separation not used", ha="center", va="center",
                transform=ax.transAxes)
        ax.set_axis_off()
    else:
        x = selection.ambiguity
        y = selection.separation if selection.separation is not None else np.zeros_like(x)
        ax.scatter(x, y, s=16, color="0.7", label=f"pool ({len(x)})", edgecolors="none")
        ax.scatter(x[idx], y[idx], s=36, color="C3", label=f"chosen ({len(idx)})", edgecolors="k", linewidths=0.5)
        for rank, i in enumerate(idx, start=1):
            ax.annotate(str(rank), (x[i], y[i]), textcoords="offset points", xytext=(3, 3), fontsize=7)
        ax.set_xlabel("ambiguity: GSPI's mean normalised entropy")
        ax.set_ylabel("separation: JS divergence GSPI vs cue models (bits)" if selection.separation is not None
                      else "separation unknown (no cue judgements)")
        ax.legend(loc="best", fontsize=8)
        ax.set_title(f"pool vs chosen (weights: ambiguity {selection.ambiguity_weight:g}, "
                     f"separation {selection.separation_weight:g}; numbers: order picked)", fontsize=10)
    ax = fig.add_subplot(grid[2, 2:])
    ranks = np.arange(1, len(idx) + 1)
    bottom = np.zeros(len(idx))
    for term, colour in (("coverage", "C0"), ("ambiguity", "C1"), ("separation", "C3")):
        gains = np.array([getattr(p, term) for p in selection.picks])
        ax.bar(ranks, gains, 0.8, bottom=bottom, color=colour, label=term)
        bottom += gains
    ax.set_xlabel("pick (order)")
    ax.set_ylabel("marginal gain")
    ax.set_title("why each stimulus was picked: the gain of each term", fontsize=10)
    ax.legend(fontsize=8)
    places = {"goal_type": grid[0, 2:], "relationship": grid[1, 0], "stronger": grid[1, 1],
              "strength_gap": grid[1, 2], "object_mass": grid[1, 3], "layout_family": grid[2, :2], "layout": grid[3, :]}
    for f in FEATURES:
        ax = fig.add_subplot(places[f.key])
        values = list(cov[f.key])
        pool = np.array([cov[f.key][v]["pool"] for v in values], dtype=float)
        chosen = np.array([cov[f.key][v]["chosen"] for v in values], dtype=float)
        pos = np.arange(len(values))
        ax.bar(pos - 0.2, pool / max(pool.sum(), 1), 0.4, color="0.7", label="pool")
        ax.bar(pos + 0.2, chosen / max(chosen.sum(), 1), 0.4, color="C0", label="chosen")
        ax.axhline(1 / len(values), color="k", ls="--", lw=0.7, label="even")
        ax.set_xticks(pos, values, rotation=35 if len(values) > 3 or f.key == "object_mass" else 0, ha="right"
                      if len(values) > 3 or f.key == "object_mass" else "center", fontsize=7)
        ax.set_ylabel("share")
        ax.set_title(f.title, fontsize=10)
        if f.key == "goal_type":
            ax.legend(fontsize=8)
    fig.suptitle(f"{len(idx)} of {len(selection.pool)} stimuli chosen for variety, ambiguity and separation",
                 fontsize=12)
    fig.tight_layout()
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=90)
    plt.close(fig)
    return path


# -- writing ---------------------------------------------------------------------------------------------------

CSV_COLUMNS = ("rank", "stimulus", "file", "path", "goal_0", "goal_1", "relationship", "strength_0", "strength_1",
               "layout", "object_mass", "ambiguity", "separation", "gain_coverage", "gain_ambiguity",
               "gain_separation", "gain_total", "new_strata")


def selection_csv(selection: Selection) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in chosen_records(selection):
        writer.writerow({"rank": r["rank"], "stimulus": r["stimulus"], "file": r["file"], "path": r["path"],
                         "goal_0": r["goal_labels"][0], "goal_1": r["goal_labels"][1],
                         "relationship": r["relationship"], "strength_0": f"{r['strengths'][0]:g}",
                         "strength_1": f"{r['strengths'][1]:g}", "layout": r["layout"],
                         "object_mass": "; ".join(r["strata"]["object_mass"]),
                         "ambiguity": "" if r["ambiguity"] is None else f"{r['ambiguity']:.6f}",
                         "separation": "" if r["separation"] is None else f"{r['separation']:.6f}",
                         **{f"gain_{k}": f"{v:.6f}" for k, v in r["gain"].items()},
                         "new_strata": "; ".join(f"{x['feature']}={x['value']}" for x in r["new_strata"])})
    return buf.getvalue()


def write_selection(selection: Selection, out: Path) -> list[Path]:
    """Write the five outputs (``OUTPUTS``) into ``out``, each atomically; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    texts = {"selection.json": json.dumps(selection_json(selection), indent=1, allow_nan=False, ensure_ascii=False)
             + "\n",
             "selection.csv": selection_csv(selection),
             "stimuli.txt": "".join(f"{os.path.relpath(s.path, out)}\n" for s in selection.chosen),
             "report.md": report_markdown(selection)}
    for name, text in texts.items():
        with atomic_open(out / name, "w", encoding="utf-8") as fh:
            fh.write(text)
    plot_selection(selection, out / "selection.png")
    return [out / name for name in OUTPUTS]


__all__ = ["FEATURES", "OUTPUTS", "Feature", "Judgements", "Pick", "PoolStimulus", "Selection", "ambiguity",
           "coverage_table", "coverage_value", "greedy", "js_bits", "layout_family", "load_judgements", "load_pool",
           "normalised_entropy", "report_markdown", "select", "selection_json", "separation", "summary",
           "write_selection"]
