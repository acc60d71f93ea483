"""Output work that need not wait: the plotting and netCDF start-up while the likelihood tables are computed, and the
viewer's video on a core of its own while the posterior is summarised and written.

During the tables this process only waits for its workers, so a thread imports ``arviz_plots``, matplotlib and the
writers' own modules (about 2 s) and pays the first-use costs of the writers the outputs use (matplotlib's fonts and
renderer, the netCDF engine: about 1.3 s more, on a throwaway figure and file). After the tables, the summary and
the outputs run on one core; the viewer's video of the stimulus (about 2 s of rendering and encoding) depends on the
stimulus alone, so a process of its own encodes it on the other core. What they make is what the outputs would make
themselves (the same function encodes the video); if either fails, the outputs do the work as before, and any error
is theirs to report.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future, ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path


def _warm_writers() -> None:
    """Import the plotting libraries, draw a throwaway figure (matplotlib's API without pyplot's global state)
    and write a throwaway netCDF file."""
    import io
    import os
    import tempfile

    try:
        import arviz_plots  # noqa: F401 - write_exact_outputs imports it again (then cached)
        import matplotlib.pyplot  # noqa: F401
        import numpy as np
        import xarray as xr
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        import flatland_ppl.results.outputs  # noqa: F401 - what the command imports after the tables (and summary)

        fig = Figure(figsize=(2, 2))
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        ax.plot([0, 1], label="warm")
        ax.set_title("warm")
        ax.legend()
        fig.savefig(io.BytesIO(), format="png")
        with tempfile.TemporaryDirectory(prefix="flatland-warm-") as tmp:
            tree = xr.DataTree.from_dict({"group": xr.Dataset({"x": ("d", np.zeros(2)),
                                                               "s": ("d", np.array(["a", "b"]))})})
            tree.to_netcdf(os.path.join(tmp, "warm.nc"))
    except Exception:  # noqa: BLE001 - the outputs do all this themselves and report what fails
        pass


def _encode(path: str) -> bytes:
    from flatland_ppl.results.viewer import stimulus_video

    return stimulus_video(path)


class OutputsAhead:
    """Warm the writers in a thread now (:meth:`ready` waits for it); :meth:`start_video` encodes the viewer's video
    in a process of its own, :meth:`video` returns it."""

    def __init__(self, stimulus_path: str | Path | None, *, video: bool = True):
        self._path = Path(stimulus_path) if stimulus_path is not None and video else None
        self._future: Future | None = None
        self._executor: ProcessPoolExecutor | None = None
        self._warming = threading.Thread(target=_warm_writers, name="flatland-warm-writers", daemon=True)
        self._warming.start()

    def ready(self) -> None:
        """Wait for the warm-up thread (before this process draws or writes: matplotlib is not thread-safe)."""
        self._warming.join()

    def start_video(self) -> None:
        """Start encoding the video (.npz stimuli; the viewer reads streams itself)."""
        if self._path is None or self._path.suffix != ".npz" or self._future is not None:
            return
        try:
            self._executor = ProcessPoolExecutor(1, mp_context=get_context("spawn"))
            self._future = self._executor.submit(_encode, str(self._path))
        except Exception:  # noqa: BLE001 - the viewer encodes it itself
            self._future = None
            if self._executor is not None:
                self._executor.shutdown(wait=False, cancel_futures=True)

    def video(self) -> bytes | None:
        """The viewer's video of the stimulus, or None if it was not made (the viewer then makes it)."""
        self.ready()
        if self._future is None:
            return None
        try:
            return self._future.result()
        except Exception:  # noqa: BLE001 - the viewer encodes it again and reports its own error
            return None
        finally:
            self._executor.shutdown(wait=False)


__all__ = ["OutputsAhead"]
