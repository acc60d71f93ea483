"""Loading a NumPyro model file (``models/*.py``) and checking its contract, with one-line errors.

A model file is Python that runs with your rights when it is loaded: load only files you trust.

A model file declares its strengths either as a grid, ``STRENGTHS = (f_1, ..., f_F)`` (categorical
``strength_<agent>`` sites index it; exact enumeration), or as a range, ``STRENGTH_RANGE = (lo, hi)``
(continuous ``strength_<agent>`` sites in forces; importance sampling / SMC, see
``flatland_ppl.gspi.continuous``); ``ALPHAS`` the alpha of each relationship level; and the observer,
either as ``OBSERVER = Observer(...)`` (``flatland_ppl.settings.Observer``) or, as files written before it
existed do, by the module constants ``BETA``, ``ACTION_TEMPERATURE``, ``LAPSE``, ``OBJECTIVE_TEMPERATURE``
and ``OWN_WEIGHT_WHEN_SOCIAL`` (each optional; missing ones take the ``Observer`` defaults).

The observer's noise can also be inferred: ``BETAS``, ``ACTION_TEMPERATURES``, ``LAPSES``,
``OBJECTIVE_TEMPERATURES`` and ``FORCE_SCALES`` (each optional) declare levels of beta, the action temperature,
the lapse, the objective temperature and the world's force scale; the model then samples a categorical site of
that name (``beta``, ``action_temperature``, ``lapse``, ``objective_temperature``, ``force_scale``) indexing them and passes it to the likelihood,
``likelihood(goals, strengths, alphas, beta=b, lapse=l)``. A declared level list replaces the observer's
value of that field. A latent beta needs a kernel that is a density over the observed state
(``Observer(kernel="laplace")`` or ``"mixture"``), since the paper's ``exp(-beta d)`` always prefers the
smallest beta.

Each agent's mass can be unknown to the observer: ``MASS_FACTORS = (m_1, ...)`` (optional) declares factors of
its nominal mass and ``MASS_PRIOR`` (optional; default uniform) their probabilities. A push of force f on a body
of m times its mass moves it like a push of f / m, so with a geometric ``STRENGTHS`` grid of ratio r and factors
that are powers of r, hypothesis (f_k, m) reads the tables at level k - log_r(m) (clipped to the grid). The
likelihood sums the factors out (``GSPILikelihood``): they are not sites, and a mass difference is not read as a
strength difference.

``GOAL_TYPES`` (optional; default the paper's ``("on", "approach")``) names the goal types whose instances
make up each agent's personal goals (``flatland_ppl.agents.goals.GOAL_TYPES``: ``on``, ``approach``, ``touch``,
``avoid``); the number of goals, ``likelihood.n_goals``, follows from them and the scene's entities.

The file is executed with JAX's 64-bit mode on, so constants it builds with ``jnp`` are float64 as the
likelihood is.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import math
import os
import signal
import sys
import threading
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from flatland_ppl.agents.goals import PAPER_GOAL_TYPES, check_goal_types
from flatland_ppl.errors import ModelError, SettingsError
from flatland_ppl.settings import OBSERVER_RANGES, Observer

ROOT_MODELS = Path(importlib.util.find_spec("flatland_ppl.models").origin).resolve().parent  # the shipped files
DEFAULT_MODEL = ROOT_MODELS / "gspi_robust.py"  # the paper's own model is models/gspi.py
NOISE_GRIDS = {"BETAS": "beta", "ACTION_TEMPERATURES": "action_temperature", "LAPSES": "lapse",
               "OBJECTIVE_TEMPERATURES": "objective_temperature", "FORCE_SCALES": "force_scale"}
OBSERVER_CONSTANTS = {"BETA": "beta", "ACTION_TEMPERATURE": "action_temperature", "LAPSE": "lapse",
                      "OBJECTIVE_TEMPERATURE": "objective_temperature",
                      "OWN_WEIGHT_WHEN_SOCIAL": "own_weight_when_social"}


#: Seconds a model file may take to import, and its model to be traced once (``FLATLAND_MODEL_TIMEOUT``).
MODEL_TIMEOUT = 60.0


def model_timeout() -> float:
    """The time limit of importing a model file and tracing its model (``FLATLAND_MODEL_TIMEOUT``, seconds)."""
    raw = os.environ.get("FLATLAND_MODEL_TIMEOUT")
    if raw is None:
        return MODEL_TIMEOUT
    try:
        value = float(raw)
    except ValueError:
        raise ModelError(f"FLATLAND_MODEL_TIMEOUT must be a number of seconds, got {raw!r}") from None
    if not value > 0:
        raise ModelError(f"FLATLAND_MODEL_TIMEOUT must be positive, got {raw!r}")
    return value


@contextlib.contextmanager
def time_limit(seconds: float, what: str):
    """Raise ModelError ``what`` if the block takes longer than ``seconds`` (POSIX main thread; elsewhere no
    limit is set)."""
    usable = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    if not usable:
        yield
        return

    def expired(signum, frame):
        raise ModelError(f"{what} took longer than {seconds:g} s (FLATLAND_MODEL_TIMEOUT); an endless loop?")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


class ExitCalled(SystemExit):
    """``os._exit`` called by a model file: raised instead of ending the process (see :func:`no_exit`)."""

    how = "os._exit"


def exit_call(err: SystemExit) -> str:
    """How a model file tried to end the program: ``sys.exit(0)`` or ``os._exit(0)``."""
    return f"{getattr(err, 'how', 'sys.exit')}({err.code!r})"


@contextlib.contextmanager
def no_exit():
    """Within the block ``os._exit`` raises :class:`ExitCalled` (a ``SystemExit``) instead of ending the process
    with no output, so a model file that calls it is refused like one that calls ``sys.exit``.

    A model file is Python that runs with your rights: this and the time limit catch mistakes, not malice
    (``os.kill``, ``signal`` or a C extension can still end the process)."""
    real = os._exit

    def refuse(code=0):
        raise ExitCalled(code)

    os._exit = refuse
    try:
        yield
    finally:
        os._exit = real


def guarded_model(model: Callable, path) -> Callable:
    """``model`` that runs under :func:`no_exit` and reports ``sys.exit``/``os._exit`` as a ModelError."""

    @functools.wraps(model)
    def run(*args, **kwargs):
        try:
            with no_exit():
                return model(*args, **kwargs)
        except SystemExit as err:
            raise ModelError(f"{model_line(path, err)}: model() called {exit_call(err)}; a model file must not "
                             "end the program") from None

    return run


def model_line(path, err: BaseException) -> str:
    """``path:LINE`` of the deepest frame of ``err``'s traceback inside the model file (else ``path``)."""
    target = str(Path(path).resolve())
    line = None
    for frame in traceback.extract_tb(err.__traceback__):
        if str(Path(frame.filename).resolve()) == target:
            line = frame.lineno
    return f"{path}:{line}" if line is not None else str(path)


@dataclass(frozen=True)
class ModelFile:
    """A loaded model file: its ``model(likelihood)``, strength grid or range, alpha levels and observer."""

    path: Path
    model: Callable
    strengths: tuple[float, ...]
    alphas: tuple[float, ...]
    observer: Observer = Observer()
    strength_range: tuple[float, float] | None = None  # (lo, hi) of continuous strengths; None for a grid
    noise_grids: tuple[tuple[str, tuple[float, ...]], ...] = ()  # ((site, levels), ...) of latent noise levels
    goal_types: tuple[str, ...] = PAPER_GOAL_TYPES  # the goal types of the hypothesis space
    mass_factors: tuple[float, ...] = ()  # each agent's mass as a factor of its nominal one (summed out); () none
    mass_prior: tuple[float, ...] = ()  # their probabilities

    @property
    def mass_shifts(self) -> tuple[int, ...]:
        """The strength level each mass factor moves a hypothesis to: -log_r(m) for the grid's ratio r."""
        if not self.mass_factors:
            return ()
        ratio = self.strengths[1] / self.strengths[0]
        return tuple(-round(math.log(m) / math.log(ratio)) for m in self.mass_factors)

    @property
    def noise(self) -> dict[str, tuple[float, ...]]:
        """{site: levels} of the observer's latent noise levels (``beta``, ``action_temperature``, ``lapse``)."""
        return dict(self.noise_grids)

    @property
    def continuous(self) -> bool:
        """Whether the strengths are continuous (``STRENGTH_RANGE``) rather than a grid (``STRENGTHS``)."""
        return self.strength_range is not None


def _numbers(module, name: str, path: Path) -> tuple[float, ...]:
    value = getattr(module, name, None)
    if value is None:
        raise ModelError(f"{path}: the model file must define {name} (a tuple of numbers)")
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError, OverflowError):
        raise ModelError(f"{path}: {name} must be a tuple of numbers, got {value!r}") from None
    if not out or not all(math.isfinite(v) for v in out):
        raise ModelError(f"{path}: {name} must be a non-empty tuple of finite numbers, got {value!r}")
    return out


def _observer(module, path: Path) -> Observer:
    """The model file's ``OBSERVER``, or one built from its constants (the defaults for missing ones)."""
    constants = [name for name in OBSERVER_CONSTANTS if hasattr(module, name)]
    declared = getattr(module, "OBSERVER", None)
    if declared is not None:
        if constants:
            raise ModelError(f"{path}: define the observer either as OBSERVER = Observer(...) or by the constants "
                             f"{', '.join(OBSERVER_CONSTANTS)}, not both (found OBSERVER and {', '.join(constants)})")
        if not isinstance(declared, Observer):
            raise ModelError(f"{path}: OBSERVER must be a flatland_ppl.Observer, got {type(declared).__name__}")
        return declared
    values = {}
    for name in constants:
        value = getattr(module, name)
        try:
            value = float(value)
        except (TypeError, ValueError, OverflowError):
            raise ModelError(f"{path}: {name} must be a number, got {value!r}") from None
        allowed, words = OBSERVER_RANGES[OBSERVER_CONSTANTS[name]]
        if not (math.isfinite(value) and allowed(value)):
            raise ModelError(f"{path}: {name} = {value!r} must be {words}")
        values[OBSERVER_CONSTANTS[name]] = value
    return Observer(**values)


def load_model_file(path: str | Path | None = None) -> ModelFile:
    """Import a model file by path (default ``models/gspi_robust.py``) and check that it defines ``model``,
    ``STRENGTHS`` or ``STRENGTH_RANGE``, ``ALPHAS`` and a valid observer. The file runs with your rights."""
    import jax

    path = Path(path) if path is not None else DEFAULT_MODEL
    if not path.exists():
        raise ModelError(f"{path}: no such model file")
    if path.suffix != ".py":
        raise ModelError(f"{path}: a model file is a Python file (.py)")
    name = f"flatland_model_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    try:
        with jax.enable_x64(True), time_limit(model_timeout(), f"{path}: importing the model file"), no_exit():
            spec.loader.exec_module(module)
    except ModelError:
        raise
    except SyntaxError as err:
        raise ModelError(f"{path}:{err.lineno}: syntax error: {err.msg}") from None
    except SystemExit as err:
        raise ModelError(f"{model_line(path, err)}: the model file called {exit_call(err)} while it was "
                         "imported; a model file must not end the program") from None
    except Exception as err:  # a user's file can raise anything on import
        raise ModelError(f"{model_line(path, err)}: importing the model file failed: {type(err).__name__}: "
                         f"{err}") from None
    finally:
        sys.modules.pop(name, None)
    model = getattr(module, "model", None)
    if not callable(model):
        raise ModelError(f"{path}: the model file must define a function model(likelihood)")
    model = guarded_model(model, path)
    has_grid, has_range = hasattr(module, "STRENGTHS"), hasattr(module, "STRENGTH_RANGE")
    if has_grid and has_range:
        raise ModelError(f"{path}: define either STRENGTHS (a grid) or STRENGTH_RANGE (continuous), not both")
    strength_range = None
    if has_range:
        strength_range = _numbers(module, "STRENGTH_RANGE", path)
        if len(strength_range) != 2:
            raise ModelError(f"{path}: STRENGTH_RANGE must be two numbers (lo, hi), got {module.STRENGTH_RANGE!r}")
        if strength_range[0] <= 0:
            raise ModelError(f"{path}: STRENGTH_RANGE must be positive forces, got {strength_range}")
        if strength_range[0] >= strength_range[1]:
            raise ModelError(f"{path}: STRENGTH_RANGE = {strength_range} needs lo < hi")
        strengths = ()
    else:
        if not has_grid:
            raise ModelError(f"{path}: the model file must define STRENGTHS (a tuple of numbers) or "
                             "STRENGTH_RANGE (lo, hi)")
        strengths = _numbers(module, "STRENGTHS", path)
        if any(f <= 0 for f in strengths):
            raise ModelError(f"{path}: STRENGTHS must be positive forces, got {strengths}")
    alphas = _numbers(module, "ALPHAS", path)
    observer = _observer(module, path)
    noise = []
    for constant, site in NOISE_GRIDS.items():
        if not hasattr(module, constant):
            continue
        levels = _numbers(module, constant, path)
        allowed, words = OBSERVER_RANGES[site]
        bad = [v for v in levels if not allowed(v)]
        if bad:
            raise ModelError(f"{path}: {constant} must hold levels {words}, got {bad[0]!r}")
        if len(set(levels)) != len(levels):
            raise ModelError(f"{path}: {constant} repeats a level: {levels}")
        noise.append((site, levels))
    if noise and strength_range is not None:
        raise ModelError(f"{path}: latent noise levels ({', '.join(c for c, s in NOISE_GRIDS.items() if s in dict(noise))})"
                         " are enumerated with a strength grid (STRENGTHS); continuous strengths take a fixed observer")
    if "beta" in dict(noise) and not observer.normalised:
        raise ModelError(f"{path}: a latent beta (BETAS) needs a kernel that is a density over the observed state: "
                         "OBSERVER = Observer(kernel='laplace') or kernel='mixture'")
    try:
        goal_types = check_goal_types(getattr(module, "GOAL_TYPES", PAPER_GOAL_TYPES), "GOAL_TYPES")
    except SettingsError as err:
        raise ModelError(f"{path}: {err}") from None
    masses, mass_prior = _masses(module, path, strengths, strength_range)
    return ModelFile(path, model, strengths, alphas, observer, strength_range, tuple(noise), goal_types, masses,
                     mass_prior)


def _masses(module, path: Path, strengths: tuple[float, ...], strength_range) -> tuple[tuple, tuple]:
    """``MASS_FACTORS`` and ``MASS_PRIOR``, checked against the strength grid (see the module's docstring)."""
    if not hasattr(module, "MASS_FACTORS"):
        if hasattr(module, "MASS_PRIOR"):
            raise ModelError(f"{path}: MASS_PRIOR needs MASS_FACTORS, the mass factors it gives probabilities to")
        return (), ()
    factors = _numbers(module, "MASS_FACTORS", path)
    if strength_range is not None:
        raise ModelError(f"{path}: MASS_FACTORS read a strength grid (STRENGTHS); continuous strengths take none")
    if any(m <= 0 for m in factors) or len(set(factors)) != len(factors):
        raise ModelError(f"{path}: MASS_FACTORS must be distinct positive factors, got {factors}")
    ratios = [b / a for a, b in zip(strengths, strengths[1:])]
    if len(strengths) < 2 or ratios[0] <= 1 or any(abs(r / ratios[0] - 1) > 1e-9 for r in ratios):
        raise ModelError(f"{path}: MASS_FACTORS need a geometric STRENGTHS grid, increasing by one ratio, got "
                         f"{strengths}")
    powers = [math.log(m) / math.log(ratios[0]) for m in factors]
    bad = [m for m, k in zip(factors, powers) if abs(k - round(k)) > 1e-9]
    if bad:
        raise ModelError(f"{path}: each of MASS_FACTORS must be a power of the STRENGTHS grid's ratio "
                         f"{ratios[0]:g}; {bad[0]:g} is not")
    prior = _numbers(module, "MASS_PRIOR", path) if hasattr(module, "MASS_PRIOR") else (1 / len(factors),) * len(
        factors)
    if len(prior) != len(factors) or any(p < 0 for p in prior) or abs(sum(prior) - 1) > 1e-9:
        raise ModelError(f"{path}: MASS_PRIOR must give each of the {len(factors)} MASS_FACTORS a probability, "
                         f"summing to 1, got {prior}")
    return factors, prior


__all__ = ["DEFAULT_MODEL", "ExitCalled", "guarded_model", "no_exit", "MODEL_TIMEOUT", "ModelFile", "model_line", "model_timeout", "time_limit", "NOISE_GRIDS", "OBSERVER_CONSTANTS", "ROOT_MODELS", "load_model_file"]
