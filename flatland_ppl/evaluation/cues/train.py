"""Train the three cue models on a folder of generated stimuli and load them back.

``train_cue_models`` reads every ``stim_*.npz`` of a folder (each must carry generator ground truth),
computes the cues once, fits Cue-1, Cue-2 and Cue-3, and writes ``out/cue1``, ``out/cue2``, ``out/cue3``
and ``out/cues.json`` (the stimuli used, settings, training accuracy per head; written last, so a folder
with ``cues.json`` is complete). ``load_cue_models(out)`` returns ``{"cue1": model, ...}``, whose
``predict(stim)`` gives a :class:`~flatland_ppl.evaluation.targets.Judgement`.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path

from flatland_ppl.errors import CueModelError
from flatland_ppl.evaluation.cues.base import accuracy, first_line, training_labels
from flatland_ppl.evaluation.cues.features import cue_features, feature_names, n_objects_of
from flatland_ppl.evaluation.cues.logistic import LogisticCueModel
from flatland_ppl.evaluation.cues.lstm import LSTMConfig, LSTMCueModel
from flatland_ppl.evaluation.targets import true_targets
from flatland_ppl.physics.stimulus import load_stimulus

INDEX_FORMAT = "flatland-cue-models"
INDEX_VERSION = 1
CUE_MODELS = {"cue1": LogisticCueModel, "cue2": LogisticCueModel, "cue3": LSTMCueModel}
DEFAULT_EPOCHS = LSTMConfig.epochs


def new_cue_models(*, epochs: int = DEFAULT_EPOCHS) -> dict:
    """Unfitted Cue-1 (whole-video statistics), Cue-2 (5 chunks) and Cue-3 (LSTM, ``epochs`` passes)."""
    return {"cue1": LogisticCueModel(n_chunks=1), "cue2": LogisticCueModel(n_chunks=5),
            "cue3": LSTMCueModel(LSTMConfig(epochs=epochs))}


def load_training_set(train_dir: str | Path, *, progress: bool = False, goal_types=None):
    """(files, features, targets) of every ``stim_*.npz`` in ``train_dir``, sorted by name; the targets index
    the label set under ``goal_types`` (default: the goal types each stimulus was generated with).

    features: list of (2, F, D) arrays; targets: list of :class:`~flatland_ppl.evaluation.targets.Targets`.
    """
    from tqdm import tqdm

    train_dir = Path(train_dir)
    if not train_dir.is_dir():
        raise CueModelError(f"{train_dir}: no such folder of training stimuli")
    files = sorted(train_dir.glob("stim_*.npz"))
    if not files:
        raise CueModelError(f"{train_dir}: no training stimuli (stim_*.npz) in this folder")
    features, targets = [], []
    for path in tqdm(files, desc="load stimuli", unit="stim", disable=not progress):
        stim = load_stimulus(path)  # StimulusError names the file
        try:
            targets.append(true_targets(stim, goal_types))
            features.append(cue_features(stim))
        except ValueError as exc:
            raise CueModelError(f"{path}: {first_line(exc)}") from None
    return files, features, targets


def train_cue_models(train_dir: str | Path, out_dir: str | Path, *, seed: int = 0, epochs: int = DEFAULT_EPOCHS,
                     progress: bool = True, goal_types=None) -> dict:
    """Fit Cue-1, Cue-2 and Cue-3 on ``train_dir``'s stimuli, save them under ``out_dir``; return the summary.
    ``goal_types``: the goal types of the label set the goal heads answer (default: the stimuli's own)."""
    start = time.perf_counter()
    files, features, targets = load_training_set(train_dir, progress=progress, goal_types=goal_types)
    training_labels(targets)  # one label set, checked before any fitting
    seconds = {"features": time.perf_counter() - start}
    out_dir = Path(out_dir)
    (out_dir / "cues.json").unlink(missing_ok=True)  # an interrupted retraining must not look complete
    models, train_accuracy = {}, {}
    for name, model in new_cue_models(epochs=epochs).items():
        t0 = time.perf_counter()
        if isinstance(model, LSTMCueModel):
            model.fit_features(features, targets, seed=seed, progress=progress)
        else:
            model.fit_features(features, targets, seed=seed)
        seconds[name] = time.perf_counter() - t0
        model.save(out_dir / name)
        train_accuracy[name] = accuracy(model.judge_features(features), targets)
        models[name] = {"kind": model.kind, "settings": _settings(model)}
    summary = {"format": INDEX_FORMAT, "version": INDEX_VERSION, "train_dir": str(train_dir),
               "stimuli": [f.name for f in files], "n_stimuli": len(files), "seed": seed, "models": models,
               "train_accuracy": train_accuracy, "feature_names": feature_names(n_objects_of(features[0])),
               "goal_labels": list(targets[0].goal_labels),
               "seconds": {k: round(v, 3) for k, v in seconds.items()}}
    tmp = out_dir / ".cues.json.tmp"
    tmp.write_text(json.dumps(summary, indent=1))
    os.replace(tmp, out_dir / "cues.json")
    return summary


def _settings(model) -> dict:
    if isinstance(model, LSTMCueModel):
        return asdict(model.config)
    return model.settings


def load_cue_models(directory: str | Path) -> dict:
    """``{"cue1": ..., "cue2": ..., "cue3": ...}`` from a ``train_cue_models`` folder; one-line ValueErrors."""
    directory = Path(directory)
    if not directory.is_dir():
        raise CueModelError(f"{directory}: no such folder of cue models (run 'flatland train-cues')")
    index = directory / "cues.json"
    try:
        summary = json.loads(index.read_text())
    except FileNotFoundError:
        raise CueModelError(f"{directory}: not a cue-model folder (no cues.json; run 'flatland train-cues')") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise CueModelError(f"{index}: corrupt cue-model index ({first_line(exc)[:200]})") from None
    if not isinstance(summary, dict) or summary.get("format") != INDEX_FORMAT:
        raise CueModelError(f"{index}: not a cue-model index (format is not {INDEX_FORMAT!r})")
    if summary.get("version") != INDEX_VERSION:
        raise CueModelError(f"{index}: unsupported version {summary.get('version')!r}; expected {INDEX_VERSION}")
    models = {}
    for name, cls in CUE_MODELS.items():
        try:
            models[name] = cls.load(directory / name)
        except CueModelError:
            raise
        except Exception as exc:  # noqa: BLE001 (a corrupt folder can make a loader raise anything: name it)
            raise CueModelError(f"{directory / name}: corrupt cue model ({type(exc).__name__}: "
                                f"{first_line(exc)[:200]})") from None
    return models


def accuracy_table(summary: dict) -> str:
    """Training accuracy per model and head as a small text table."""
    heads = ("goal", "relationship", "comparison")
    lines = [f"{'model':6s} " + " ".join(f"{h:>12s}" for h in heads)]
    for name, acc in summary["train_accuracy"].items():
        lines.append(f"{name:6s} " + " ".join(f"{acc[h]:12.3f}" for h in heads))
    return "\n".join(lines)


__all__ = ["CUE_MODELS", "DEFAULT_EPOCHS", "accuracy_table", "load_cue_models", "load_training_set",
           "new_cue_models", "train_cue_models"]
