"""Cue-1 and Cue-2: multinomial logistic regression on summary statistics of the cues.

Each agent's cue sequence (F, D) is cut into ``n_chunks`` equal chunks along time and summarised per chunk
by mean, min, max and std: (n_chunks * 4 * D,) features. Cue-1 is one chunk (whole-video statistics),
Cue-2 five. Three heads are fitted separately on standardised features (scikit-learn ``StandardScaler`` and
``LogisticRegression``): the goal head is shared by both agents (agent k's statistics for agent k's goal),
the relationship and comparison heads see both agents' statistics concatenated ``[agent 0, agent 1]``.

Predictions are computed from the stored coefficients (:func:`logistic_probs`) whether the model was just
fitted or loaded, so a saved model predicts exactly what it did before. Classes absent from the training
set get probability ``PROB_FLOOR / n_classes``; every output covers all classes and sums to 1.
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from flatland_ppl.errors import CueModelError
from flatland_ppl.evaluation.cues.base import (
    HEADS,
    check_training_set,
    first_line,
    judgements,
    read_meta,
    target_arrays,
    training_labels,
    write_meta,
)
from flatland_ppl.evaluation.cues.base import heads as head_sizes
from flatland_ppl.evaluation.cues.features import cue_features
from flatland_ppl.evaluation.targets import GENERIC_LABELS, Judgement, Targets
from flatland_ppl.physics.stimulus import Stimulus

STATISTICS = ("mean", "min", "max", "std")
PROB_FLOOR = 1e-3  # mass mixed in uniformly so that unseen classes keep a small probability
DEFAULT_ALPHA = 10.0  # L2 strength (sklearn's alpha = 1 / C); chosen on a small held-out split


def chunk_statistics(features: np.ndarray, n_chunks: int = 1) -> np.ndarray:
    """Per-agent statistics of the cues over ``n_chunks`` equal time chunks.

    ``features`` (A, F, D) -> (A, n_chunks * 4 * D), ordered chunk, statistic (``STATISTICS``), cue.
    """
    features = np.asarray(features, dtype=float)
    if features.ndim != 3 or features.shape[1] < n_chunks:
        raise CueModelError(f"need (agents, frames >= {n_chunks}, cues) features, got shape {features.shape}")
    out = []
    for chunk in np.array_split(features, n_chunks, axis=1):
        out += [chunk.mean(1), chunk.min(1), chunk.max(1), chunk.std(1)]
    return np.concatenate(out, axis=-1)


class LogisticHead(NamedTuple):
    """A fitted classifier over standardised inputs. k = classes seen in training."""

    classes: np.ndarray  # (k,) int64 labels seen in training, ascending
    coef: np.ndarray  # (k, d), or (1, d) when k == 2 (binary), or (0, d) when k == 1
    intercept: np.ndarray  # (k,), (1,) or (0,)
    mean: np.ndarray  # (d,) input mean
    scale: np.ndarray  # (d,) input standard deviation (1 where constant)
    n_classes: np.ndarray  # () int64, length of the full output


def fit_logistic(x: np.ndarray, y: np.ndarray, *, n_classes: int, alpha: float = DEFAULT_ALPHA, seed: int = 0,
                 max_iter: int = 2000) -> LogisticHead:
    """Fit multinomial logistic regression (L2 strength ``alpha``) to inputs ``x`` (N, d) and labels ``y`` (N,)."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.preprocessing import StandardScaler

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=np.int64)
    if x.ndim != 2 or y.shape != (x.shape[0],) or not len(y):
        raise CueModelError(f"need inputs (N, d) and labels (N,), got {x.shape} and {y.shape}")
    if y.min() < 0 or y.max() >= n_classes:
        raise CueModelError(f"labels must lie in 0..{n_classes - 1}, got {y.min()}..{y.max()}")
    scaler = StandardScaler().fit(x)
    classes = np.unique(y)
    if len(classes) == 1:
        coef, intercept = np.zeros((0, x.shape[1])), np.zeros(0)
    else:
        # scikit-learn >= 1.10 takes the L2 strength as alpha; older versions as C = 1 / alpha
        strength = {"alpha": alpha} if "alpha" in LogisticRegression().get_params() else {"C": 1.0 / alpha}
        clf = LogisticRegression(**strength, max_iter=max_iter, random_state=seed).fit(scaler.transform(x), y)
        coef, intercept = clf.coef_, clf.intercept_
    return LogisticHead(classes, np.asarray(coef, dtype=float), np.asarray(intercept, dtype=float),
                        scaler.mean_.astype(float), scaler.scale_.astype(float), np.array(n_classes))


def logistic_probs(head: LogisticHead, x: np.ndarray) -> np.ndarray:
    """Class probabilities (N, n_classes) of inputs ``x`` (N, d); rows sum to 1, every entry > 0."""
    z = (np.asarray(x, dtype=float) - head.mean) / head.scale
    n_seen = len(head.classes)
    if n_seen == 1:
        seen = np.ones((len(z), 1))
    elif n_seen == 2:
        p1 = 1.0 / (1.0 + np.exp(-(z @ head.coef[0] + head.intercept[0])))
        seen = np.stack([1.0 - p1, p1], axis=1)
    else:
        logits = z @ head.coef.T + head.intercept
        logits -= logits.max(axis=1, keepdims=True)
        seen = np.exp(logits)
        seen /= seen.sum(axis=1, keepdims=True)
    n = int(head.n_classes)
    full = np.zeros((len(z), n))
    full[:, head.classes] = seen
    return (1.0 - PROB_FLOOR) * full + PROB_FLOOR / n


def head_inputs(stats: np.ndarray) -> dict[str, np.ndarray]:
    """Inputs of each head from per-stimulus agent statistics (N, 2, s): goal (2N, s), pair heads (N, 2s).

    Goal rows are agent 0 of every stimulus, then agent 1 of every stimulus.
    """
    pair = stats.reshape(len(stats), -1)
    return {"goal": np.concatenate([stats[:, 0], stats[:, 1]]), "relationship": pair, "comparison": pair}


class LogisticCueModel:
    """Cue-1 (``n_chunks=1``) or Cue-2 (``n_chunks=5``): logistic regression on chunk statistics."""

    kind = "logistic"

    def __init__(self, *, n_chunks: int = 1, alpha: float = DEFAULT_ALPHA,
                 heads: dict[str, LogisticHead] | None = None, goal_labels=GENERIC_LABELS):
        if n_chunks < 1:
            raise CueModelError(f"n_chunks must be >= 1, got {n_chunks}")
        self.n_chunks, self.alpha, self.heads = int(n_chunks), float(alpha), heads
        self.goal_labels = tuple(goal_labels)  # the label set of its goal head (set by fitting)

    @property
    def settings(self) -> dict:
        return {"n_chunks": self.n_chunks, "alpha": self.alpha}

    def statistics(self, features: Sequence[np.ndarray]) -> np.ndarray:
        """(N, 2, n_chunks * 4 * D) statistics of per-stimulus cue features (2, F, D)."""
        return np.stack([chunk_statistics(f, self.n_chunks) for f in features])

    def fit_features(self, features: Sequence[np.ndarray], targets: Sequence[Targets], *,
                     seed: int) -> LogisticCueModel:
        check_training_set(features, targets)
        self.goal_labels = training_labels(targets)
        t = target_arrays(targets)
        labels = {"goal": np.concatenate([t.goal[:, 0], t.goal[:, 1]]), "relationship": t.relationship,
                  "comparison": t.comparison}
        inputs = head_inputs(self.statistics(features))
        self.heads = {h: fit_logistic(inputs[h], labels[h], n_classes=n, alpha=self.alpha, seed=seed)
                      for h, n in head_sizes(self.goal_labels).items()}
        return self

    def fit(self, stimuli: Sequence[Stimulus], targets: Sequence[Targets], *, seed: int) -> LogisticCueModel:
        return self.fit_features([cue_features(s) for s in stimuli], targets, seed=seed)

    def judge_features(self, features: Sequence[np.ndarray]) -> list[Judgement]:
        if self.heads is None:
            raise CueModelError("the cue model is not fitted")
        inputs = head_inputs(self.statistics(features))
        for h in HEADS:
            want, got = self.heads[h].mean.shape[0], inputs[h].shape[-1]
            if want != got:
                raise CueModelError(f"{getattr(self, 'source', 'cue model')}: the {h} head was fitted on {want} statistics ({self.n_chunks} chunks); these "
                                    f"cues give {got} (a scene with another number of objects, or a corrupt model)")
        probs = {h: logistic_probs(self.heads[h], inputs[h]) for h in HEADS}
        n = len(features)
        goal = np.stack([probs["goal"][:n], probs["goal"][n:]], axis=1)
        return judgements(goal, probs["relationship"], probs["comparison"])

    def predict(self, stim: Stimulus) -> Judgement:
        return self.judge_features([cue_features(stim)])[0]

    def save(self, directory: str | Path) -> Path:
        if self.heads is None:
            raise CueModelError("the cue model is not fitted")
        directory = Path(directory)
        write_meta(directory, self.kind, {**self.settings, "heads": list(HEADS), "goal_labels": list(self.goal_labels)})
        arrays = {f"{h}.{field}": np.asarray(v) for h, head in self.heads.items()
                  for field, v in head._asdict().items()}
        np.savez(directory / "heads.npz", **arrays)
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> LogisticCueModel:
        meta = read_meta(directory, cls.kind)
        path = Path(directory) / "heads.npz"
        try:
            with np.load(path, allow_pickle=False) as data:
                heads = {h: LogisticHead(*(data[f"{h}.{field}"] for field in LogisticHead._fields)) for h in HEADS}
            goal_labels = tuple(str(x) for x in meta.get("goal_labels", GENERIC_LABELS))  # 12 before 0.3
            model = cls(n_chunks=int(meta["n_chunks"]), alpha=float(meta["alpha"]), heads=heads,
                        goal_labels=goal_labels)
            model.source = Path(directory)  # named in its errors
            for h, n in head_sizes(goal_labels).items():
                head = heads[h]
                d = head.mean.shape[0]
                k = len(head.classes)
                rows = {1: 0, 2: 1}.get(k, k)
                if (int(head.n_classes) != n or head.coef.shape != (rows, d) or head.intercept.shape != (rows,)
                        or head.scale.shape != (d,) or not np.all((head.classes >= 0) & (head.classes < n))):
                    raise CueModelError(f"head {h!r} has inconsistent shapes")
        except (OSError, EOFError, KeyError, TypeError, ValueError, IndexError, zipfile.BadZipFile) as exc:
            raise CueModelError(f"{path}: corrupt cue model ({first_line(exc)})") from None
        return model


__all__ = ["DEFAULT_ALPHA", "PROB_FLOOR", "STATISTICS", "LogisticCueModel", "LogisticHead", "chunk_statistics",
           "fit_logistic", "head_inputs", "logistic_probs"]
