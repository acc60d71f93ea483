"""Comparing model files on one stimulus: log evidence, Bayes factors, and ``az.compare`` on the per-step
log-likelihoods.

``compare_runs(folders)`` reads result folders of ``flatland infer`` (any method) on the same stimulus and
returns, per run: the model file, the method, log p(x) (exact for enumeration; the SMC or importance-sampling
estimate otherwise, marked) and the log Bayes factor against the run with the most evidence; and, when every
run has a ``log_likelihood`` group, ArviZ's ``compare`` table (PSIS-LOO over decision steps; the steps of one
animation are not independent observations, so read it as a check of which steps each model explains, not
as a replacement for the evidence). ``plot_comparison`` draws the evidence and the LOO table.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flatland_ppl.errors import FlatlandError


def _name(folder: Path, model_file, taken: set) -> str:
    """The run's model file name (its folder's if unknown), made unique among ``taken``."""
    base = Path(str(model_file or folder.name)).stem or folder.name
    name, k = base, 2
    while name in taken:
        name, k = f"{base}_{k}", k + 1
    taken.add(name)
    return name


def step_loo(tree):
    """Leave-one-step-out ELPD of a run (``az.loo`` on its ``log_likelihood``). A posterior concentrated on a
    few grid cells makes the tail of the importance ratios constant, which Pareto smoothing cannot fit
    (arviz: "All tail values are the same") and which needs no smoothing: then the plain importance-sampling
    estimate, elpd_t = -log mean_s exp(-log L_t(H_s)), is used, with Pareto k reported as NaN."""
    import arviz as az
    import xarray as xr
    from arviz_stats.utils import ELPDDataLOO

    try:
        return az.loo(tree, pointwise=True)
    except ValueError:
        pass
    ll = tree["log_likelihood"]["trajectory"]
    values = ll.values.reshape(-1, ll.shape[-1])  # (samples, steps)
    n = values.shape[0]
    elpd_i = -(np.logaddexp.reduce(-values, axis=0) - math.log(n))
    lppd_i = np.logaddexp.reduce(values, axis=0) - math.log(n)
    steps = ll["step"].values
    return ELPDDataLOO(elpd=float(elpd_i.sum()), se=float(math.sqrt(len(elpd_i) * np.var(elpd_i))),
                       p=float((lppd_i - elpd_i).sum()), n_samples=n, n_data_points=len(elpd_i), scale="log",
                       warning=False, good_k=0.7, elpd_i=xr.DataArray(elpd_i, coords={"step": steps}, dims="step"),
                       pareto_k=xr.DataArray(np.full(len(elpd_i), np.nan), coords={"step": steps}, dims="step"),
                       approx_posterior=False)


def compare_runs(folders) -> dict:
    """{"runs": [...], "loo": table or None, "stimulus": ...} of two or more result folders (one-line errors)."""
    import arviz as az

    from flatland_ppl.results.outputs import open_results

    folders = [Path(f) for f in folders]
    if len(folders) < 2:
        raise FlatlandError("compare: give at least two result folders ('flatland infer --out')")
    results = [open_results(f) for f in folders]
    stimuli = {(r.summary.get("stimulus_sha256") or r.summary.get("stimulus")) for r in results}
    if len(stimuli) != 1:
        raise FlatlandError("compare: the runs are on different stimuli ("
                            + ", ".join(f"{f}: {r.summary.get('stimulus')}" for f, r in zip(folders, results)) + ")")
    taken: set = set()
    runs = []
    for folder, r in zip(folders, results):
        attrs = r.tree["posterior"].attrs
        method = r.summary.get("method") or attrs.get("method") or "enumeration"
        runs.append({"name": _name(folder, attrs.get("model_file"), taken), "folder": str(folder),
                     "model_file": attrs.get("model_file"), "method": method,
                     "exact": method in ("enum", "enumeration"), "log_evidence": float(r.summary["log_evidence"]),
                     "kernel": str(attrs.get("observer_kernel", ""))})
    best = max(run["log_evidence"] for run in runs)
    for run in runs:
        run["log_bayes_factor"] = run["log_evidence"] - best  # against the best run: <= 0
        run["log10_bayes_factor"] = run["log_bayes_factor"] / math.log(10)
    loo = None
    if all("log_likelihood" in r.tree.children for r in results):
        elpds = {run["name"]: step_loo(r.tree) for run, r in zip(runs, results)}
        table = az.compare(elpds)
        loo = {"table": table, "columns": list(table.columns)}
    warnings = []
    kernels = {run["kernel"] for run in runs}
    if "exponential" in kernels and len(kernels) > 1:
        warnings.append("the paper's physics kernel exp(-beta d) (kernel 'exponential') is not a density over the "
                        "observed state, so its log evidence is not on the scale of a normalised kernel's: compare "
                        "runs with the same kind of kernel")
    return {"runs": runs, "loo": loo, "stimulus": results[0].summary.get("stimulus"), "warnings": warnings}


def comparison_text(comparison: dict) -> str:
    """What ``flatland compare`` prints."""
    runs = comparison["runs"]
    width = max(len(r["name"]) for r in runs) + 2
    lines = [f"stimulus: {comparison['stimulus']}", "",
             "model".ljust(width) + f"{'method':>13s}{'log p(x)':>14s}{'log BF':>12s}{'log10 BF':>10s}"]
    for r in sorted(runs, key=lambda r: -r["log_evidence"]):
        mark = "" if r["exact"] else " (estimate)"
        lines.append(r["name"].ljust(width) + f"{r['method']:>13s}{r['log_evidence']:14.2f}"
                     f"{r['log_bayes_factor']:12.2f}{r['log10_bayes_factor']:10.2f}{mark}")
    a, b = sorted(runs, key=lambda r: -r["log_evidence"])[:2]
    lines += ["", f"Bayes factor {a['name']} : {b['name']} = exp({a['log_evidence'] - b['log_evidence']:.2f})"
                  f" = {_bf(a['log_evidence'] - b['log_evidence'])}"]
    if comparison["loo"] is not None:
        table = comparison["loo"]["table"]
        lines += ["", "az.compare (leave-one-step-out over decision steps):",
                  table.to_string(columns=[c for c in ("rank", "elpd", "elpd_diff", "dse", "p", "weight")
                                           if c in table.columns])]
    lines += [f"warning: {w}" for w in comparison.get("warnings", ())]
    return "\n".join(lines)


def _bf(log_bf: float) -> str:
    return f"{math.exp(log_bf):.3g}" if log_bf < 700 else f"10^{log_bf / math.log(10):.1f}"


def plot_comparison(comparison: dict, path: Path) -> Path:
    """Log evidence per run (relative to the best), and ``azp.plot_compare`` of the LOO table when there is one."""
    import matplotlib.pyplot as plt

    runs = sorted(comparison["runs"], key=lambda r: -r["log_evidence"])
    fig, ax = plt.subplots(figsize=(7, 0.6 * len(runs) + 1.6))
    y = np.arange(len(runs))[::-1]
    ax.barh(y, [r["log_bayes_factor"] for r in runs], color=["C0" if r["exact"] else "C1" for r in runs])
    ax.set_yticks(y, [f"{r['name']} ({r['method']})" for r in runs])
    ax.axvline(0, color="black", lw=0.8)
    ax.set_xlabel("log Bayes factor against the best model (log p(x) − max)")
    ax.set_title("evidence of each model file on the stimulus")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    if comparison["loo"] is not None:
        import arviz_plots as azp

        pc = azp.plot_compare(comparison["loo"]["table"], backend="matplotlib")
        pc.savefig(Path(path).with_name("compare_loo.png"))
        plt.close("all")
    return path


__all__ = ["compare_runs", "comparison_text", "plot_comparison"]
