"""A resumable batch runner: one JSON result file per item, written the moment the item finishes.

``run_batch(fn, items, out_dir)`` calls ``fn(args)`` for every ``(key, args)`` of ``items`` and writes the
JSON-able dict it returns to ``out_dir/<key>.json`` atomically (a temporary file, then ``os.replace``), so
a file that exists is complete. A rerun skips every key whose file holds valid JSON and redoes the rest (a
missing, partial or corrupt file), so an interrupted batch resumes without redoing or losing work.

Where the calls run:
- locally (default): a process pool of ``workers`` processes (default: every core; spawn start method), or
  in this process when ``workers=1`` (then ``fn`` need not be picklable);
- on a Dask distributed cluster when ``scheduler`` is given, as an address (``"tcp://host:port"``) or a
  ``distributed.Client``: the same ``fn`` is submitted per item (``client.submit`` + ``as_completed``), so
  ``fn`` and its arguments must be importable and picklable on the workers (install the package there);
  results are still written here, on the client side, as they complete.

A failing item does not stop the others: its message goes to ``out_dir/<key>.error.txt`` (with the
traceback) and, once every item has run, :class:`BatchError` names the failures (a rerun retries just
those). ``settings`` (a JSON-able dict), when given, is stored in ``out_dir/batch.json``; a folder holding
results computed with other settings is refused rather than mixed.
"""

from __future__ import annotations

import json
import os
import traceback
import uuid
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import closing
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from flatland_ppl.errors import BatchError, SettingsError

SETTINGS_FILE = "batch.json"


def result_path(out_dir: Path, key: str) -> Path:
    return Path(out_dir) / f"{key}.json"


def error_path(out_dir: Path, key: str) -> Path:
    return Path(out_dir) / f"{key}.error.txt"


def load_result(out_dir: Path, key: str) -> dict | None:
    """The stored result of ``key``, or None if it is missing, partial or not a JSON object."""
    try:
        payload = json.loads(result_path(out_dir, key).read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return payload if isinstance(payload, dict) else None


def write_json(path: Path, payload: Any) -> None:
    """Write ``payload`` as JSON atomically: a reader sees the old file or the whole new one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(payload, indent=1, allow_nan=False))
    os.replace(tmp, path)


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _call(fn: Callable, key: str, args: Any) -> tuple[str, bool, Any]:
    """(key, True, result) or (key, False, traceback text): a failure travels back as data."""
    try:
        result = fn(args)
        json.dumps(result, allow_nan=False)  # fail here, with the key, if the result cannot be stored
        if not isinstance(result, dict):
            raise TypeError(f"the batch function must return a dict, got {type(result).__name__}")
        return key, True, result
    except Exception:  # noqa: BLE001 - any error of one item is recorded and the batch goes on
        return key, False, traceback.format_exc()


def _last_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1].strip() if lines else "unknown error"


def _check_keys(items: list) -> list[tuple[str, Any]]:
    out, seen = [], set()
    for item in items:
        try:
            key, args = item
        except (TypeError, ValueError):
            raise SettingsError(f"batch items are (key, args) pairs, got {item!r}") from None
        if not isinstance(key, str) or not key or key.startswith(".") or os.sep in key or "/" in key:
            raise SettingsError(f"batch keys are file-name stems (no '/', not starting with '.'), got {key!r}")
        if key in seen:
            raise SettingsError(f"batch key {key!r} appears twice")
        seen.add(key)
        out.append((key, args))
    return out


def claim_folder(out_dir: Path, settings: dict) -> None:
    """Record ``settings`` in ``out_dir/batch.json``, or refuse a folder whose results used other settings."""
    out_dir = Path(out_dir)
    wanted = json.loads(json.dumps(settings))
    path = out_dir / SETTINGS_FILE
    if path.exists():
        try:
            previous = json.loads(path.read_text())
        except ValueError:
            previous = None
        if previous is not None and previous != wanted:
            changed = sorted(k for k in set(previous) | set(wanted) if previous.get(k) != wanted.get(k))
            version = ("; they came from another version of the code" if any(k.endswith("_code") for k in changed)
                       else "")
            raise BatchError(f"{out_dir} holds results computed with other settings ({', '.join(changed)} differ, "
                             f"see {path}{version}); use another output folder")
        if previous == wanted:
            return
    write_json(path, wanted)


def _connect(scheduler):
    try:
        from distributed import Client
    except ImportError:
        raise BatchError("running on a Dask cluster (--scheduler) needs Dask: pip install 'flatland-ppl[dask]'"
                         ) from None

    if not isinstance(scheduler, str):
        return scheduler, False
    try:
        return Client(scheduler, timeout="20s"), True
    except (OSError, ValueError, TypeError) as err:
        message = str(err).replace("\n", " ") or type(err).__name__
        raise BatchError(f"could not connect to the Dask scheduler at {scheduler!r}: {message}") from None


def _futures(jobs, *, workers, client):
    """Yield (key, ok, result) as the jobs complete, locally or on a Dask cluster (``client``)."""
    if client is not None:
        from distributed import as_completed as dask_completed

        token = uuid.uuid4().hex[:8]
        futures = {client.submit(_call, fn, key, args, key=f"flatland-batch-{key}-{token}", pure=False): key
                   for fn, key, args in jobs}
        for future in dask_completed(futures):
            try:
                yield future.result()
            except Exception:  # noqa: BLE001 - the worker died or the task was lost
                yield futures[future], False, traceback.format_exc()
        return
    if workers == 1:
        for fn, key, args in jobs:
            yield _call(fn, key, args)
        return
    executor = ProcessPoolExecutor(workers, mp_context=get_context("spawn"))
    try:
        futures = {executor.submit(_call, fn, key, args): key for fn, key, args in jobs}
        for future in as_completed(futures):
            try:
                yield future.result()
            except Exception:  # noqa: BLE001 - a worker process crashed (BrokenProcessPool) or fn is not picklable
                yield futures[future], False, traceback.format_exc()
    finally:
        executor.shutdown(wait=True, cancel_futures=True)


def run_batch(fn: Callable[[Any], dict], items: Iterable[tuple[str, Any]], out_dir: Path, *,
              workers: int | None = None, scheduler=None, progress: bool = True, settings: dict | None = None,
              desc: str = "batch") -> dict[str, dict]:
    """Results of ``fn(args)`` for every ``(key, args)``, in item order; stored results are reused.

    ``workers``: local processes (default: every core; 1 runs in this process). ``scheduler``: a Dask
    address or ``distributed.Client`` to run on instead. Raises :class:`BatchError` after the whole batch
    if any item failed.
    """
    from tqdm import tqdm

    items = _check_keys(list(items))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if settings is not None:
        claim_folder(out_dir, settings)
    results: dict[str, dict] = {}
    todo = []
    for key, args in items:
        stored = load_result(out_dir, key)
        if stored is None:
            todo.append((fn, key, args))
        else:
            results[key] = stored
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    failures: dict[str, str] = {}
    client, own_client = _connect(scheduler) if todo and scheduler is not None else (None, False)
    bar = tqdm(total=len(items), initial=len(items) - len(todo), desc=desc, unit="item", disable=not progress)
    try:
        if todo:
            with closing(_futures(todo, workers=n_workers, client=client)) as done:  # stop the pool on Ctrl-C
                for key, ok, payload in done:
                    if ok:
                        write_json(result_path(out_dir, key), payload)
                        error_path(out_dir, key).unlink(missing_ok=True)
                        results[key] = payload
                    else:
                        _write_text(error_path(out_dir, key), payload)
                        failures[key] = _last_line(payload)
                        bar.set_postfix(failed=len(failures))
                    bar.update()
    finally:
        bar.close()
        if own_client:
            client.close()
    ordered = {key: results[key] for key, _ in items if key in results}
    if failures:
        first = next(key for key, _ in items if key in failures)
        raise BatchError(f"{desc}: {len(failures)} of {len(items)} items failed; first: {first}: {failures[first]} "
                         f"(details in {error_path(out_dir, first)}; a rerun retries only the failed items)",
                         results=ordered, failures=failures)
    return ordered


__all__ = ["BatchError", "claim_folder", "error_path", "load_result", "result_path", "run_batch", "write_json"]
