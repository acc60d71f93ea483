"""The ArviZ calls that work on a `flatland infer` result, drawn on the demo stimulus: the README's gallery.

The grid's sites are discrete, so the distributions are drawn as histograms (``kind="hist"`` with explicit bins;
a kernel density estimate cannot show a point mass, nor arviz-plots choose bins for one). Runs GSPI on the first 3 s of the embedded demo stimulus (by 10 s the posterior is a point mass) with the default model file (models/gspi_robust.py) and with
models/gspi_goal_types.py (every goal type), then writes into --out (default docs/gallery/):
summary.txt (az.summary), plot_dist.png, plot_forest.png, plot_prior_posterior.png and compare.txt /
plot_compare.png (az.compare of the two model files on the leave-one-step-out ELPD).

    .venv/bin/python examples/arviz_gallery.py
"""

import argparse
import warnings
from pathlib import Path

import arviz as az
import arviz_plots as azp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import flatland_ppl as fl  # noqa: E402
from flatland_ppl.agents.generator import demo_stimulus  # noqa: E402
from flatland_ppl.results.compare import step_loo  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
BINS = {"dist": {"bins": 12}}  # explicit: arviz-plots cannot choose bins for a point mass


def main(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stim = demo_stimulus(duration=args.duration, simulations=args.agent_simulations)
    budget = fl.SearchBudget(simulations=args.simulations, depth=args.depth)
    execution = fl.Execution(workers=args.workers, progress=False)
    trees = {}
    for name in ("gspi_robust", "gspi_goal_types"):
        run = fl.run_exact(stim, fl.load_model_file(ROOT / "models" / f"{name}.py"), budget=budget,
                           execution=execution)
        trees[name] = fl.to_datatree(run, fl.summarise(run), draws=args.draws, seed=0, stimulus=stim)
    dt = trees["gspi_robust"]
    agents = [v for v in dt["posterior"].data_vars if v.startswith("goal_")]
    (out / "summary.txt").write_text(str(az.summary(dt, var_names=agents + ["relationship", "strength_orange",
                                                                           "strength_purple"], kind="stats")))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # arviz-plots 1.3 calls a deprecated xarray method
        plots = {
            "plot_dist": lambda: azp.plot_dist(dt, var_names=["strength_orange", "strength_purple", "beta",
                                                              "action_temperature"], kind="hist",
                                               stats=BINS, backend="matplotlib"),
            "plot_forest": lambda: azp.plot_forest(dt, var_names=agents + ["relationship"], combined=True,
                                                   point_estimate="mean", backend="matplotlib"),
            "plot_prior_posterior": lambda: azp.plot_prior_posterior(
                dt, var_names=["strength_orange", "strength_purple", "alpha_orange", "alpha_purple"], kind="hist",
                stats=BINS, backend="matplotlib"),
        }
        for name, plot in plots.items():
            plot().savefig(out / f"{name}.png")
            plt.close("all")
        table = az.compare({name: step_loo(tree) for name, tree in trees.items()})
        (out / "compare.txt").write_text(table.to_string())
        azp.plot_compare(table, backend="matplotlib").savefig(out / "plot_compare.png")
        plt.close("all")
    print(f"wrote {', '.join(sorted(p.name for p in out.iterdir()))} in {out}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "gallery"))
    parser.add_argument("--duration", type=float, default=3.0,
                        help="seconds of the demo stimulus (3: early, while the posterior is still uncertain)")
    parser.add_argument("--agent-simulations", type=int, default=100)
    parser.add_argument("--simulations", type=int, default=48)
    parser.add_argument("--depth", type=int, default=4)
    parser.add_argument("--draws", type=int, default=2000)
    parser.add_argument("--workers", type=int, default=None)
    main(parser.parse_args())
