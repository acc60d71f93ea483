"""One family of errors for everything a user can get wrong: files, options and model files.

Every error the package raises about its input is a :class:`FlatlandError` (a ``ValueError``, so code that
caught ``ValueError`` before keeps working) with a one-line message that names the file, option or site
at fault. The command line maps the base class to that line on stderr and exit status 2
(``flatland_ppl.cli``); anything else escaping a command is a bug and keeps its traceback.

    FlatlandError
    ├── SettingsError     an option or setting out of range (planner, generator, tables, SMC, rendering)
    ├── SceneError        a scene description (walls, landmarks, entities)
    │   ├── StimulusError   a stimulus file (.npz)
    │   └── StreamError     a stream file (.jsonl)
    ├── ModelError        a model file (models/*.py) or its sample sites
    ├── HumanDataError    a human-response file (CSV)
    ├── CueModelError     a cue model folder or its training set
    ├── EvaluationError   the inputs of an evaluation (test set, held-out check)
    ├── BatchError        items of a batch run that failed
    └── UsageError        the command line itself
"""

from __future__ import annotations


class FlatlandError(ValueError):
    """A problem with the user's input, reported on one line."""


class SettingsError(FlatlandError):
    """An option or a setting has a value outside its range."""


class SceneError(FlatlandError):
    """A scene description is invalid (an entity inside a wall, an unknown layout, ...)."""


class StimulusError(SceneError):
    """A stimulus file cannot be read, or its contents are invalid."""


class StreamError(SceneError):
    """A stream file (.jsonl) cannot be read, or a line of it is invalid."""


class ModelError(FlatlandError):
    """A model file cannot be loaded, or its model does not fit the GSPI contract."""


class HumanDataError(FlatlandError):
    """A problem with a human-response file or its contents (one line: file, line, column)."""


class CueModelError(FlatlandError):
    """A cue model folder, its index or its training set is missing or invalid."""


class EvaluationError(FlatlandError):
    """A problem with the evaluation's input (the test set, the cue models, a results folder)."""


class BatchError(FlatlandError):
    """Items of a batch that failed (``failures``: key -> message) and the results that did not (``results``)."""

    def __init__(self, message: str, *, results: dict | None = None, failures: dict | None = None):
        super().__init__(message)
        self.results = results or {}
        self.failures = failures or {}


class UsageError(FlatlandError):
    """The command line asks for something impossible (a missing option, a contradiction between options)."""


__all__ = ["FlatlandError", "SettingsError", "SceneError", "StimulusError", "StreamError", "ModelError",
           "HumanDataError", "CueModelError", "EvaluationError", "BatchError", "UsageError"]
