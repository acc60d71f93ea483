"""What every command's options share: value types with one-line errors, the help format (every default
shown), and the flags of the observer, the search budget and execution, each with one name everywhere."""

from __future__ import annotations

import argparse
from pathlib import Path

from flatland_ppl.errors import UsageError
from flatland_ppl.settings import Execution, Observer, SearchBudget

DEFAULT_OBSERVER = Observer()
DEFAULT_BUDGET = SearchBudget()


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, unless its help already says what the default is (or there is none)."""

    def _get_help_string(self, action):
        text = action.help or ""
        no_default = action.default is None or action.default is False or action.default == argparse.SUPPRESS
        if "default" in text or no_default or action.required:
            return text
        return super()._get_help_string(action)


def floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def ints(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def positions(text: str) -> list[tuple[float, float]]:
    out = []
    for part in text.split(";"):
        xy = floats(part)
        if len(xy) != 2:
            raise argparse.ArgumentTypeError(f"positions are 'x,y;x,y;...', got {text!r}")
        out.append((xy[0], xy[1]))
    return out


def positive(kind):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {kind.__name__}, got {text!r}") from None
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        return value

    parse.__name__ = kind.__name__
    return parse


def non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text}")
    return value


def probability_below_one(text: str) -> float:
    value = fraction(text)
    if value >= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {text}")
    return value


def margin(text: str) -> float | None:
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number of nats > 0 or 'none', got {text!r}")
    return value


def add_quiet(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print nothing but errors: no progress bars, tables or summaries (for scripts)")


def add_observer_flags(parser: argparse.ArgumentParser, prefix: str = "") -> None:
    """Flags overriding single fields of the model file's observer (unset: the model file's value)."""
    group = parser.add_argument_group(f"{prefix}the observer (each flag overrides the model file's value)")
    d = DEFAULT_OBSERVER
    group.add_argument("--beta", type=positive(float), default=None,
                       help=f"sharpness of the physics kernel exp(-beta d) (default: the model file's; "
                            f"{d.beta:g} in models/gspi.py)")
    group.add_argument("--action-temperature", type=positive(float), default=None,
                       help=f"temperature of the agents' action choice (default: the model file's; "
                            f"{d.action_temperature:g} in models/gspi.py)")
    group.add_argument("--lapse", type=probability_below_one, default=None,
                       help=f"probability of a random action (default: the model file's; {d.lapse:g} in "
                            "models/gspi.py)")
    group.add_argument("--objective-temperature", type=positive(float), default=None,
                       help=f"temperature of the choice between objectives (default: the model file's; "
                            f"{d.objective_temperature:g} in models/gspi.py)")
    group.add_argument("--own-weight-when-social", type=non_negative, default=None,
                       help=f"weight of a social agent's own goal in Eq. 1 (default: the model file's; "
                            f"{d.own_weight_when_social:g} in models/gspi.py)")


def observer_overrides(args) -> dict:
    """The observer fields set on the command line ({} when none)."""
    names = ("beta", "action_temperature", "lapse", "objective_temperature", "own_weight_when_social")
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}


def add_budget_flags(parser: argparse.ArgumentParser, prefix: str = "") -> None:
    group = parser.add_argument_group(f"{prefix}the planner's search when the likelihood tables are computed")
    b = DEFAULT_BUDGET
    group.add_argument("--simulations", type=positive(int), default=b.simulations, help="MCTS simulations per query")
    group.add_argument("--depth", type=positive(int), default=b.depth, help="MCTS depth (decision steps)")
    group.add_argument("--stride", type=positive(int), default=b.stride, help="use every n-th decision step")


def budget(args) -> SearchBudget:
    return SearchBudget(simulations=args.simulations, depth=args.depth, stride=args.stride, seed=args.seed)


def add_workers(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--workers", type=positive(int), default=None, help="processes (default: every core)")


def execution(args, cache_dir: Path | None = None) -> Execution:
    return Execution(workers=args.workers, cache_dir=cache_dir, progress=not getattr(args, "quiet", False))


def refuse_file_out(args, command: str, what: str) -> None:
    """``--out`` names a folder in every command: refuse a file name with the option to use instead."""
    out = getattr(args, "out", None)
    if out is not None and Path(out).suffix.lower() in (".npz", ".mp4", ".gif", ".png", ".json", ".nc"):
        raise UsageError(f"--out {out}: --out is an output folder in every command; {what}")


__all__ = ["HelpFormatter", "add_budget_flags", "add_observer_flags", "add_quiet", "add_workers", "budget",
           "execution", "floats", "fraction", "ints", "margin", "non_negative", "observer_overrides", "positions",
           "positive", "probability_below_one", "refuse_file_out"]


def add_model_timeout(parser) -> None:
    """``--model-timeout``: the time limit of importing the model file and tracing its model()."""
    parser.add_argument("--model-timeout", type=positive(float), default=None,
                        help="seconds the model file may take to import and its model() to be traced (default: "
                             "FLATLAND_MODEL_TIMEOUT, else 60)")


def apply_model_timeout(args) -> None:
    """Make ``--model-timeout`` the limit of this process and its workers."""
    import os

    if getattr(args, "model_timeout", None) is not None:
        os.environ["FLATLAND_MODEL_TIMEOUT"] = repr(float(args.model_timeout))
