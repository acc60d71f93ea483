"""What every cue model shares: targets as arrays, judgements from head probabilities, the saved-model folder.

A cue model answers the same three questions as GSPI (``flatland_ppl.evaluation.targets``) and has one interface:
``fit(stimuli, targets, *, seed)``, ``predict(stim) -> Judgement``, ``save(directory)`` and the classmethod
``load(directory)``. ``fit_features``/``judge_features`` do the same on precomputed :func:`cue_features` so
that a training run computes them once. A saved model is a folder with ``model.json`` (format, kind,
version, settings) next to its arrays; nothing is pickled.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from flatland_ppl.errors import CueModelError
from flatland_ppl.evaluation.targets import COMPARISONS, GENERIC_LABELS, RELATIONS, Judgement, Targets
from flatland_ppl.physics.files import atomic_open

MODEL_FORMAT = "flatland-cue-model"
MODEL_VERSION = 1

#: Head name -> number of classes, in Judgement order (the paper's 12 goal labels; see ``heads``).
HEADS = {"goal": len(GENERIC_LABELS), "relationship": len(RELATIONS), "comparison": len(COMPARISONS)}


def heads(goal_labels=GENERIC_LABELS) -> dict[str, int]:
    """Head name -> number of classes for a label set of ``goal_labels``."""
    return {**HEADS, "goal": len(goal_labels)}


def training_labels(targets: Sequence[Targets]) -> tuple[str, ...]:
    """The one goal label set of the training targets; a one-line error when they have several."""
    sets = {tuple(t.goal_labels) for t in targets}
    if len(sets) != 1:
        raise CueModelError(f"the training stimuli have {len(sets)} different goal label sets (other numbers of "
                            "objects or goal types): train a cue model on stimuli of one scene family")
    return sets.pop()


class TargetArrays(NamedTuple):
    goal: np.ndarray  # (N, 2) int64, index into GENERIC_LABELS per agent
    relationship: np.ndarray  # (N,) int64
    comparison: np.ndarray  # (N,) int64


def target_arrays(targets: Sequence[Targets]) -> TargetArrays:
    """Stack per-stimulus :class:`Targets` into label arrays."""
    if not len(targets):
        raise CueModelError("no training targets")
    return TargetArrays(np.array([t.goal for t in targets], dtype=np.int64),
                        np.array([t.relationship for t in targets], dtype=np.int64),
                        np.array([t.comparison for t in targets], dtype=np.int64))


def check_training_set(features: Sequence[np.ndarray], targets: Sequence[Targets]) -> None:
    if len(features) != len(targets):
        raise CueModelError(f"got {len(features)} feature sets but {len(targets)} targets")
    if not len(features):
        raise CueModelError("no training stimuli")


def judgements(goal: np.ndarray, relationship: np.ndarray, comparison: np.ndarray) -> list[Judgement]:
    """Judgements from head probabilities (N, 2, 12), (N, 3), (N, 3)."""
    return [Judgement(np.asarray(g, dtype=float), np.asarray(r, dtype=float), np.asarray(c, dtype=float))
            for g, r, c in zip(goal, relationship, comparison)]


def accuracy(judged: Sequence[Judgement], targets: Sequence[Targets]) -> dict[str, float]:
    """Fraction of argmax answers equal to the truth per head (goal: over both agents)."""
    t = target_arrays(targets)
    goal = np.array([j.goal_probs.argmax(-1) for j in judged])
    rel = np.array([j.relationship_probs.argmax() for j in judged])
    cmp_ = np.array([j.comparison_probs.argmax() for j in judged])
    return {"goal": float((goal == t.goal).mean()), "relationship": float((rel == t.relationship).mean()),
            "comparison": float((cmp_ == t.comparison).mean())}


def first_line(exc: BaseException) -> str:
    """An exception's message as one line (its type name when empty)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def write_meta(directory: Path, kind: str, settings: dict) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    meta = {"format": MODEL_FORMAT, "version": MODEL_VERSION, "kind": kind, **settings}
    with atomic_open(directory / "model.json", "w", encoding="utf-8") as fh:
        json.dump(meta, fh, indent=1)


def read_meta(directory: str | Path, kind: str) -> dict:
    """The ``model.json`` of a saved ``kind`` model; one-line ValueError when missing or wrong."""
    path = Path(directory) / "model.json"
    if not Path(directory).is_dir():
        raise CueModelError(f"{directory}: no saved cue model (not a folder)")
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise CueModelError(f"{directory}: no saved cue model (missing model.json)") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise CueModelError(f"{path}: corrupt cue model description ({first_line(exc)[:200]})") from None
    if not isinstance(meta, dict) or meta.get("format") != MODEL_FORMAT:
        raise CueModelError(f"{path}: not a Flatland cue model (format is not {MODEL_FORMAT!r})")
    if meta.get("version") != MODEL_VERSION or meta.get("kind") != kind:
        raise CueModelError(f"{path}: expected a version {MODEL_VERSION} {kind!r} cue model, got version "
                         f"{meta.get('version')!r} kind {meta.get('kind')!r}")
    return meta


__all__ = ["HEADS", "heads", "training_labels", "TargetArrays", "accuracy", "first_line", "judgements", "read_meta", "target_arrays", "write_meta"]
