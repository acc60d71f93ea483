"""The ``flatland`` command line: one entry point, one subcommand per job.

Every user error (a bad file, option or model file: a ``flatland_ppl.errors.FlatlandError``, or a file
that cannot be opened) is printed on one line and exits with status 2; set ``FLATLAND_DEBUG=1`` to see the
traceback instead. ``--quiet`` prints nothing but errors. The entry point is where global state is chosen:
JAX's 64-bit mode (GSPI's physics distances are float64), matplotlib's Agg backend (figures are files) and JAX's
persistent compilation cache (``compile_cache_dir``: a model's compiled enumeration is reused by the next run).
Nothing in the package imports this wing.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys

from flatland_ppl.cli.compare import add_compare
from flatland_ppl.cli.demo import add_demo
from flatland_ppl.cli.evaluate import add_evaluate, add_train_cues
from flatland_ppl.cli.experiment import add_experiment
from flatland_ppl.cli.generate import add_generate
from flatland_ppl.cli.infer import add_infer
from flatland_ppl.cli.options import HelpFormatter
from flatland_ppl.cli.view import add_view
from flatland_ppl.cli.world import add_import, add_layouts, add_render, add_simulate
from flatland_ppl.errors import FlatlandError
from flatland_ppl.parallel import collect_less_often, warm_pool

EXIT_USAGE = 2


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("flatland-ppl")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flatland", formatter_class=HelpFormatter,
                                     description="Flatland-PPL: generate Heider-Simmel animations with physics and "
                                                 "planning agents, and infer goals, relationships and strengths from "
                                                 "them (GSPI). 'flatland COMMAND --help' for each command.")
    parser.add_argument("--version", action="version", version=f"flatland-ppl {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in (add_simulate, add_render, add_import, add_generate, add_infer, add_layouts, add_demo,
                add_train_cues, add_evaluate, add_compare, add_view, add_experiment):
        add(sub)
    return parser


def compile_cache_dir() -> str | None:
    """Where JAX keeps compiled programs between runs: ``FLATLAND_COMPILE_CACHE`` (``off`` for none), else
    ``$XDG_CACHE_HOME/flatland/jax`` (``~/.cache/flatland/jax``). Results never depend on it, only start-up time."""
    chosen = os.environ.get("FLATLAND_COMPILE_CACHE")
    if chosen is not None:
        return None if chosen.strip().lower() in ("", "off", "0", "no") else chosen
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "flatland", "jax")


def choose_global_state() -> None:
    """What the command line, as the entry point, decides for the whole process."""
    import jax

    jax.config.update("jax_enable_x64", True)
    if "matplotlib" in sys.modules:
        sys.modules["matplotlib"].use("Agg")
    else:  # what matplotlib reads when it is imported, later: importing it here cost the start 0.1-0.2 s
        os.environ["MPLBACKEND"] = "Agg"
    cache = compile_cache_dir()
    if cache is not None:
        try:
            os.makedirs(cache, exist_ok=True)
        except OSError:  # a read-only home: compile every time, as before
            return
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def run_command(args, fn) -> int:
    """Run one subcommand; user errors become one line on stderr and exit status 2. A subcommand whose parser
    sets ``warm_pool`` (a function of the arguments: the modules its workers import or a ``parallel.WarmStart``,
    or None) gets its worker processes started first, beside its own imports (``parallel.warm_pool``)."""
    quiet = getattr(args, "quiet", False)
    if quiet:
        os.environ["TQDM_DISABLE"] = "1"  # progress bars, here and in the worker processes
    modules = args.warm_pool(args) if callable(getattr(args, "warm_pool", None)) else None
    try:
        with warm_pool(getattr(args, "workers", None), modules) if modules else contextlib.nullcontext(), \
                open(os.devnull, "w") if quiet else contextlib.nullcontext(sys.stdout) as out, \
                contextlib.redirect_stdout(out):
            choose_global_state()
            status = fn(args)
        tables = sys.modules.get("flatland_ppl.gspi.tables")
        if tables is not None:  # the command is done when its table cache is on disk (written in the background)
            tables.wait_for_cache_writes()
        return status
    except (FlatlandError, OSError) as err:
        if os.environ.get("FLATLAND_DEBUG"):
            raise
        if isinstance(err, BrokenPipeError):
            return _broken_pipe()
        message = str(err).replace("\n", " ")
        if isinstance(err, OSError) and err.filename and str(err.filename) not in message:
            message = f"{err.filename}: {message}"
        print(f"flatland {args.command}: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"flatland {args.command}: interrupted", file=sys.stderr)
        return 130


def _broken_pipe() -> int:
    """The reader of our output went away (``flatland layouts | head``): stop quietly."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())  # so that flushing stdout at exit does not fail again
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return run_command(args, args.run)


def entry() -> None:
    """The ``flatland`` command (and ``python -m flatland_ppl.cli``): the collector's schedule of the project's
    own processes (``parallel.collect_less_often``), ``main``, then ``exit_promptly``."""
    collect_less_often()
    exit_promptly(main())


def exit_promptly(status: int) -> None:
    """End the process with ``status`` once what must finish has: the threads that are not daemons (a table
    cache being written) and ``concurrent.futures``' exit hooks, the ``atexit`` handlers (multiprocessing's,
    logging's), the standard streams: the first steps of the interpreter's own exit, in its order. What it
    skips is the teardown of every object, one by one, which took about 0.8 s after ``flatland infer`` (JAX's and
    XLA's objects, hundreds of MB of arrays) with nothing left to write. Only the command line calls this;
    ``main`` returns as before, for callers in Python."""
    import atexit
    import threading

    threading._shutdown()  # what the interpreter's exit does first: concurrent.futures' exit hooks, then the joins
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader that went away, a stream already closed
            pass
    os._exit(status if isinstance(status, int) else 1)


__all__ = ["EXIT_USAGE", "build_parser", "compile_cache_dir", "entry", "exit_promptly", "main", "run_command"]
