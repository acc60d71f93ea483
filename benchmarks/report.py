"""Write benchmarks/RESULTS.md from the JSON files the benchmark scripts leave in benchmarks/results/, and the
README's measured figures (``benchmarks/readme_figures.py``).

Nothing in RESULTS.md is typed by hand: each table is read from a results file, which names the command, the
machine and the commit that produced it; the paper's figures come from benchmarks/data/paper_figures.json. Each
section says when it was measured and whether the code it measures has changed since (then it is STALE, with the
command that regenerates it; ``benchmarks/run_all.py --stale`` reruns those).   Usage:  .venv/bin/python
benchmarks/report.py
"""

import json
import statistics
from pathlib import Path

import readme_figures
import results_io
from results_io import paper_figure, paper_figures, state
from run_all import BENCHMARKS, command

HERE = Path(__file__).parent
RESULTS = HERE / "results"
# results measured on an earlier commit on purpose (the code before a fix): never compared with the code now
HISTORIC = {"fuzz_before_fixes": "f2c0739"}


def load(name):
    path = RESULTS / name
    return json.loads(path.read_text()) if path.exists() else None


def rerun(name: str) -> str:
    """The command that regenerates benchmarks/results/<name>.json: run_all.py's, else the one it recorded."""
    return command(name) if name in BENCHMARKS else (state(name).command or "(no command recorded)")


def when(name: str) -> tuple[str, str]:
    """(the state of a results file in a word or two, a sentence on when it was measured and whether it still holds)."""
    if name in HISTORIC:
        return "historic", (f"Measured on the code of commit {HISTORIC[name]} on purpose (before the fixes); not "
                            "compared with the code now, and not rerun by run_all.py.")
    s = state(name)
    at = f"`{s.commit}`" + (" with uncommitted changes to the code it measures" if s.dirty else "")
    if s.state == "fresh":
        return "fresh", f"*Measured at {at} ({s.date}); the code it measures is unchanged since.*"
    if s.state == "stale":
        changed = f" ({', '.join(s.changed[:5])}{', …' if len(s.changed) > 5 else ''})" if s.changed else ""
        return "**STALE**", (f"**STALE: the code it measures changed since {at} ({s.date}){changed}; rerun "
                             f"`{rerun(name)}`.**")
    if s.state == "unrecorded":
        return "not recorded", (f"**Not recorded** (measured before provenance was kept: its commit and code are "
                                f"unknown); rerun `{rerun(name)}`.")
    if s.state == "unknown":
        return "unknown", f"*Measured at {at} ({s.date}); whether its code changed since is unknown (no git here).*"
    return "missing", f"Not measured: run `{rerun(name)}`."


def with_provenance(name: str, rows: list[str]) -> list[str]:
    """A section's rows with the line on when it was measured under its heading."""
    if not rows:
        return rows
    line = when(name)[1]
    return [rows[0], "", line, *rows[1:]] if rows[0].startswith("#") else [line, "", *rows]


def summary_table() -> list[str]:
    names = list(dict.fromkeys([*BENCHMARKS, *sorted(p.stem for p in RESULTS.glob("*.json"))]))
    readme = {}
    for region, (result, _) in readme_figures.FIGURES.items():
        readme.setdefault(result, []).append(region)
    rows = ["| results file | measured at | state | README figures | command that regenerates it |",
            "|---|---|---|---|---|"]
    for name in names:
        word = when(name)[0]
        s = state(name)
        at = HISTORIC.get(name) or (f"`{s.commit}`{' (dirty)' if s.dirty else ''}, {s.date}" if s.commit else "—")
        cmd = "—" if name in HISTORIC else f"`{rerun(name)}`"
        rows.append(f"| {name}.json | {at} | {word} | {', '.join(readme.get(name, []))} | {cmd} |")
    return rows


def section_paper_figures():
    data = paper_figures()
    figures, judges = data["figures"], ("gspi", "cue1", "cue2", "cue3")
    models, truth = figures["table1_humans_vs_models"], figures["table1_humans_vs_truth"]
    rows = ["## The paper's own figures", "", f"From `{results_io.PAPER_FIGURES.relative_to(HERE.parent)}` "
            f"({data['paper']['cite']}, *{data['paper']['title']}*): people's responses in the paper, not measured "
            f"here. {models['cited']}: {models['what']}; the last column, {truth['what']}.", "",
            "| judgement | " + " | ".join(JUDGE_NAMES[j] for j in judges) + " | ground truth |",
            "|---|---|---|---|---|---|"]
    for judgement, row in models["values"].items():
        rows.append(f"| {judgement} | " + " | ".join(fmt(row[j]) for j in judges)
                    + f" | {fmt(truth['values'][judgement])} |")
    rows += ["", "| figure | where in the paper | values |", "|---|---|---|"]
    for key, figure in figures.items():
        if key not in ("table1_humans_vs_models", "table1_humans_vs_truth"):
            rows.append(f"| {figure['what']} | {figure['cited']} | {_flat(figure['values'])} |")
    return rows + [""]


def _flat(values):
    """A figure's values on one line: "goal: r 0.83, sd 0.02; relation: ..."."""
    def one(v):
        return fmt(v) if isinstance(v, float) else str(v)
    return "; ".join(f"{k.replace('_', ' ')}: " + ", ".join(f"{kk} {one(vv)}" for kk, vv in v.items())
                     if isinstance(v, dict) else f"{k.replace('_', ' ')} {one(v)}" for k, v in values.items())


def fmt(x, digits=2):
    return "—" if x is None else f"{x:.{digits}f}" if isinstance(x, float) else str(x)


def section_render(r):
    if not r:
        return []
    return ["## Rendering (issue #2)", "", f"`{r['command']}` on {r['machine']}", "",
            "| | seconds |", "|---|---|",
            f"| render {r['frames']} frames at {r['size']} px (best) | {fmt(r['render_best'])} |",
            f"| encode mp4 (best) | {fmt(r['encode_best'])} |",
            f"| total (best) | {fmt(r['total_best'])} |", ""]


def section_planner(r):
    if not r:
        return []
    return ["## Planning agents: speed (issue #3)", "", f"`{r['command']}` on {r['machine']} (one core)", "",
            "| measure | value |", "|---|---|",
            f"| seconds to generate one 10 s two-agent stimulus (mean / max) | {fmt(r['seconds_per_stimulus_mean'])}"
            f" / {fmt(r['seconds_per_stimulus_max'])} (target ≤ 30) |",
            f"| agent planner decisions per second | {fmt(r['agent_decisions_per_second'], 1)} |",
            f"| share of time in physics (restore + decision step + snapshot) | {fmt(r['physics_fraction'])} |",
            f"| share in search overhead (tree, potentials, A*) | {fmt(1 - r['physics_fraction'])} |",
            f"| MCTS settings | {r['settings']['simulations']} simulations, depth {r['settings']['depth']} |", ""]


def section_behaviour(r):
    if not r:
        return []
    s = r["social"]
    rows = ["## Planning agents: behaviour (issue #3)", "", f"`{r['command']}` on {r['machine']}", "",
            f"Neutral agents with reachable, non-conflicting goals reach them within 10 s in "
            f"**{100 * r['neutral']['success_rate']:.0f} %** of {r['neutral']['n_agents']} agents (target ≥ 90 %).", "",
            "Purple pursues its goal; orange, in the same scene with the same seeds, is:", "",
            "| orange | purple's goal succeeds | mean time to success (s) |", "|---|---|---|"]
    for cond in ("idle", "neutral", "help", "hinder"):
        c = s[cond]
        rows.append(f"| {cond} | {100 * c['success_rate']:.0f} % of {c['n']} | {fmt(c['mean_success_seconds'])} |")
    rows += ["", f"Paired over scenes: with a helper the goal succeeded no later than without help in "
                 f"{100 * s['help_sooner_or_same_fraction']:.0f} % of scenes; with a hinderer no sooner in "
                 f"{100 * s['hinder_later_or_same_fraction']:.0f} %.", ""]
    return rows


def section_accuracy(r):
    if not r:
        return []
    p = paper_figure("table1_humans_vs_truth")
    return ["## GSPI accuracy against ground truth (issue #4)", "",
            f"`{r['command']}` on {r['machine']}; {r['n_stimuli']} held-out generated stimuli, model "
            f"`{r['settings']['model']}`, β = {r['settings']['beta']}, {r['settings']['simulations']} MCTS "
            f"simulations of depth {r['settings']['depth']} per query.", "",
            "| measure | GSPI | paper (Table 1): humans vs ground truth |", "|---|---|---|",
            f"| goal: r(posterior over 12 labels, true label) | {fmt(r['goal_correlation'])} | {p['goal']} |",
            f"| goal: MAP label accuracy | {fmt(r['goal_map_accuracy'])} | |",
            f"| relation: MAP accuracy | {fmt(r['relation_accuracy'])} | |",
            f"| relation: r(P(relation), truth) | {fmt(r['relation_correlation'])} | {p['relation']} |",
            f"| strength: r(E[f_i − f_j], true difference) | {fmt(r['strength_correlation'])} | {p['strength']} |",
            f"| strength: MAP comparison accuracy | {fmt(r['strength_comparison_accuracy'])} | |",
            f"| seconds per stimulus (mean) | {fmt(r['seconds_per_stimulus_mean'], 1)} | |", ""]


def section_gspi_speed(r):
    if not r:
        return []
    return ["## GSPI speed (issue #4)", "", f"`{r['command']}` on {r['machine']}", "",
            f"One {r['video_seconds']:.0f} s stimulus, {r['decision_steps']} decision steps, "
            f"{r['hypotheses']:,} hypotheses:", "",
            "| part | seconds |", "|---|---|",
            f"| **total (wall)** | **{fmt(r['total_seconds'], 1)}** (target ≤ 120; video ≤ 10) |",
            f"| likelihood tables (wall, {r['settings']['workers']} workers) | {fmt(r['tables_wall_seconds'], 1)} |",
            f"| of which planner queries (CPU, summed over workers) | {fmt(r['planner_queries_cpu_seconds'], 1)} |",
            f"| of which physics predictions (CPU, summed) | {fmt(r['physics_predictions_cpu_seconds'], 1)} |",
            f"| contraction over all hypotheses (jit, per call) | {fmt(r['contraction_seconds_jit'], 3)} |",
            f"| enumeration incl. model trace | {fmt(r['enumeration_seconds_including_trace'], 2)} |", ""]


def section_smc_speed(r):
    if not r:
        return []
    title = "## Online SMC speed (issue #5)" + (" with the paper's model file" if r.get("model") == "models/gspi.py"
                                                 else "")
    rows = [title, "", f"`{r['command']}` on {r['machine']}; model file `{r.get('model', 'models/gspi.py')}`; the 10 s "
            "demo stimulus, "
            f"{r['particles']} particles, the likelihood tables of each step on {r['workers']} worker processes as "
            f"its frames arrive. The video plays {r['video_steps_per_second']:.0f} decision steps per second. "
            "Frames arrive as fast as the filter takes them, or at video speed (a live source: then the rate is "
            "capped at the video's: the wall time and the latency say whether the filter keeps up). The workers "
            "are started and the filter compiled before the first frame is read. Pruning drops hypotheses "
            "more than the margin below the best and computes only the planner queries the rest read; the exact "
            "answer then needs the skipped queries (completion, after the stream).", "",
            "| planner per query | pruning margin | frames | end to end: steps / s | latency per step: median / max "
            "/ after the last frame (s) | filter alone: ms / step | planner queries computed online | planner "
            "CPU-s per step | completion for the exact answer (s) | max abs error of the online goal posterior vs "
            "exact | log evidence SMC / exact |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for x in r["runs"]:
        margin = "none" if x.get("prune_margin") is None else f"{x['prune_margin']:.0f} nats"
        rows.append(f"| {x['simulations']} simulations, depth {x['depth']} | {margin} | "
                    f"{'video speed' if x.get('video_speed') else 'as fast as consumed'} | "
                    + (f"{fmt(x['wall_seconds'], 1)} s for {fmt(x['video_seconds'], 0)} s of video"
                       if x.get('video_speed') else f"**{fmt(x.get('steps_per_second', x['steady_steps_per_second']), 1)}**")
                    + f" | {fmt(x['median_latency_seconds'], 2)} / "
                    f"{fmt(x['max_latency_seconds'], 2)} / {fmt(x['final_latency_seconds'], 2)} | "
                    f"{fmt(x['filter_ms_per_step_median'], 1)} | {fmt(100 * x['online_query_fraction'], 0)} % | "
                    f"{fmt(x['planner_cpu_seconds_per_step'], 2)} | {fmt(x['completion_seconds'], 0)} | "
                    f"{fmt(x['max_abs_timeline_error'], 3)} | {fmt(x['final_log_evidence_smc'], 1)} / "
                    f"{fmt(x['final_log_evidence_exact'], 1)} |")
    return rows + [""]


def section_pruning(r):
    if not r:
        return []
    rows = ["## Online pruning: what it changes (issue #5)", "",
            f"`{r['command']}` on {r['machine']}; {r['n']} held-out test stimuli (seed 200), the paper's model file "
            "(`models/gspi.py`) and the default planner. Pruning is replayed from each stimulus's full tables (it depends only on the exact "
            "posterior of the pruned target), and compared with the exact, unpruned posterior. \"timeline\": the "
            "goal-label posterior after every step; \"final marginal\": any site (goal, strength, alpha) at the end.", "",
            "| margin (nats) | planner queries computed online (mean) | largest timeline change (max / median over "
            "stimuli) | largest final marginal change | largest exact mass of pruned hypotheses at the end | "
            "stimuli whose final MAP was pruned |", "|---|---|---|---|---|---|"]
    for margin, x in r["margins"].items():
        rows.append(f"| {float(margin):.0f}{' (default)' if float(margin) == r['default_margin'] else ''} | "
                    f"{100 * x['mean_query_fraction']:.0f} % | {x['max_abs_timeline_change']:.1e} / "
                    f"{x['median_abs_timeline_change']:.1e} | {x['max_abs_final_marginal_change']:.1e} | "
                    f"{x['max_final_pruned_mass']:.1e} | {x['map_lost']} of {r['n']} |")
    p, f = r["smc_pruned_max_abs_error"], r["smc_full_max_abs_error"]
    rows += ["", f"SMC with 1000 particles against the exact timeline (largest error over the steps, median / max over "
             f"stimuli): {p['median']:.3f} / {p['max']:.3f} on the pruned target (default margin), {f['median']:.3f} / "
             f"{f['max']:.3f} on the full one"
             + (f"; with the per-agent Gibbs blocks only (no joint goals-and-alphas block) "
                f"{r['smc_agent_blocks_max_abs_error']['median']:.3f} / {r['smc_agent_blocks_max_abs_error']['max']:.3f}"
                if "smc_agent_blocks_max_abs_error" in r else "") + ".", ""]
    return rows


def section_continuous(r):
    if not r:
        return []
    g, lt = r["grid"], r["lattice_tables"]
    rows = ["## Continuous strengths: cost (issue #5)", "",
            f"`{r['command']}` on {r['machine']}; the {r['stimulus_seconds']:.0f} s demo stimulus "
            f"({r['decision_steps']} decision steps), tables from scratch on {r['workers']} worker processes, "
            "48 simulations of depth 4. The lattice tables keep the predicted next states (for interpolation).", "",
            "| tables | wall (s) | planner CPU (s) | physics CPU (s) |", "|---|---|---|---|",
            f"| 3-level grid (`models/gspi.py`) | {fmt(g['wall_seconds'], 1)} | {fmt(g['planner_cpu_seconds'], 1)} | "
            f"{fmt(g['physics_cpu_seconds'], 1)} |",
            f"| {r['lattice_levels']}-level lattice (`models/gspi_continuous.py`) | **{fmt(lt['wall_seconds'], 1)}** "
            f"({fmt(lt['wall_seconds'] / g['wall_seconds'], 1)}× the grid) | {fmt(lt['planner_cpu_seconds'], 1)} | "
            f"{fmt(lt['physics_cpu_seconds'], 1)} |", "",
            "| sampler on the cached lattice tables | particles | seconds | forces recovered (mean ± sd) | ESS | "
            "Pareto k |", "|---|---|---|---|---|---|"]
    names = {"is": "importance sampling (adaptive proposal)", "smc": "Rao–Blackwellised SMC"}
    for key, x in r["samplers"].items():
        forces = ", ".join(f"{m:.1f} ± {s:.1f}" for m, s in zip(x["force_means"], x["force_sds"]))
        rows.append(f"| {names.get(key, key)} | {x['particles']} | {fmt(x['seconds_with_cached_tables'], 1)} | "
                    f"{forces} (truth {', '.join(f'{f:.0f}' for f in r['true_forces'])}) | {fmt(x['ess'], 0)} | "
                    f"{fmt(x['pareto_k'], 2)} |")
    return rows + [""]


def section_paper(r):
    if not r:
        return []
    synthetic = bool((r.get("humans") or {}).get("synthetic", True))  # the shipped responses are simulated
    who = "synthetic observers" if synthetic else "humans"
    names = {"gspi": "GSPI", "cue1": "Cue-1", "cue2": "Cue-2", "cue3": "Cue-3", "humans": who}
    p = paper_figure("table1_humans_vs_truth")
    rows = ["## The paper's comparison: GSPI against cue-based models (issue #6)", "",
            f"`{r['command']}` on {r['machine']}; {r['n_test']} held-out test stimuli, cue models trained on "
            f"{r['n_train']} other generated stimuli. Table 1 in full (Brier scores, entropies) and the Figure-3 "
            "scatter plots: [docs/results/](../docs/results/table1.md).", "",
            "| against ground truth | goal r | relation r | strength r | goal acc | relation acc | strength acc |",
            "|---|---|---|---|---|---|---|"]
    for key, row in r["against_truth"].items():
        rows.append(f"| {names.get(key, key)} | {fmt(row['goal_r'])} | {fmt(row['relation_r'])} | "
                    f"{fmt(row['strength_r'])} | {fmt(row['goal_accuracy'])} | {fmt(row['relation_accuracy'])} | "
                    f"{fmt(row['strength_accuracy'])} |")
    rows.append(f"| paper (Table 1): humans vs ground truth | {p['goal']} | {p['relation']} | {p['strength']} | | | |")
    if r.get("against_humans"):
        if synthetic:
            rows += ["", f"Against the **synthetic** responses of `{r['humans']['file']}`: simulated observers made "
                     "from GSPI's own judgements, not people. They exercise the response-file path of `flatland "
                     "evaluate --humans`; GSPI's correlation with them is circular, and none of it is evidence about "
                     "people:"]
        else:
            rows += ["", f"Against the human responses of `{r['humans']['file']}`:"]
        rows += ["", f"| against {who} | goal r | relation r | strength r |", "|---|---|---|---|"]
        for key, row in r["against_humans"].items():
            rows.append(f"| {names.get(key, key)} | {fmt(row['goal'])} | {fmt(row['relation'])} | "
                        f"{fmt(row['strength'])} |")
    return rows + [""]


def section_calibration(r):
    if not r:
        return []
    rows = [f"## Simulation-based calibration of GSPI ({r.get('issue', 'issue #6')})", "",
            f"`{r['command']}` on {r['machine']}: {r['n_stimuli']} stimuli simulated from the prior of "
            f"`{r['settings']['model']}` (agents acting with the observer's own planner settings), randomised PIT of "
            f"the truth under each posterior. Figure: [{r['figure']}](../{r['figure']}).", "",
            "| quantity | mean PIT (0.5) | KS p | χ² p (10 bins) | ArviZ pot-c p |", "|---|---|---|---|---|"]
    for name in r["quantities"]:
        t = r["tests"][name]
        rows.append(f"| {name} | {fmt(t['mean'])} | {fmt(t['ks_p'], 3)} | {fmt(t['chi2_p'], 3)} | "
                    f"{fmt(t['pot_c_p'], 3)} |")
    rejected = r["rejected_at_bonferroni_0.05"]
    rows += ["", f"Rejected as non-uniform at 0.05 after Bonferroni over all tests (p < {r['bonferroni_threshold']:.4f}): "
             + (", ".join(rejected) if rejected else "none") + f". Mean {fmt(r['seconds_per_stimulus_mean'], 1)} s "
             "per stimulus.", ""]
    return rows


def section_grid_speed(r):
    if not r:
        return []
    rows = ["## The cost of the enlarged grid (issue #12)", "",
            f"`{r['command']}` on {r['machine']}: `flatland infer {r['stimulus']} --model M --quiet` as a whole "
            f"process, {r['repeat']} runs each from scratch (the likelihood tables computed afresh: the same work for "
            "both)" + (", in rounds that run every model file once in turn; a ratio is the median over rounds of a "
                       "round's ratio" if "paired_ratios" in r else "")
            + ", then the parts that differ on tables computed once.", "",
            "| model file | hypotheses | whole run (median s) | enumeration (s) | summary (s) |", "|---|---|---|---|---|"]
    for name, path in r["models"].items():
        p = r["parts"][name]
        rows.append(f"| {name} (`{path}`) | {p['hypotheses']:,} | {fmt(r['median_seconds'][name], 1)} | "
                    f"{fmt(p['enumeration_seconds'])} | {fmt(p['summary_seconds'])} |")
    rows += ["", f"Ratio default / paper: **{fmt(r['ratio'])}** (target ≤ {r['target_ratio']})" + "".join(
        f"; {name} / paper: {fmt(v)}" for name, v in r.get("candidate_ratios", {}).items()) + "."]
    if "paired_ratios" in r:
        rows[-1] += " Every round's ratio, default / paper: " + ", ".join(
            fmt(v) for v in r["paired_ratios"]["default"]) + "."
    if "cpu_ratios" in r:
        rows += ["", "CPU time of the command and its processes (user and system, medians): " + ", ".join(
            f"{name} {fmt(v, 1)} s" for name, v in r["median_cpu_seconds"].items()) + "; ratio default / paper "
            f"(the median over rounds): **{fmt(r['cpu_ratios']['default'])}**" + "".join(
            f"; {name} / paper: {fmt(v)}" for name, v in r["cpu_ratios"].items() if name != "default") + "."]
    rows.append("")
    return rows


def section_robustness(r):
    if not r:
        return []
    rows = ["## GSPI on motion it did not generate (issue #12)", "",
            f"`{r['command']}` on {r['machine']}: {r['n']} stimuli per condition (seed {r['seed']}, which chose no "
            "setting), the same scenes and minds in every condition, the stimulus files keeping the nominal physics. "
            "Accuracy: the most probable answer, a tie of k answers within 0.001 counting 1/k; r: Table 1's "
            "correlation with the truth; P(truth): the mean posterior probability of the truth; confident errors: "
            f"judgements (two goals, the relationship, the strength comparison per stimulus) giving the truth less "
            f"than {r['confident_threshold']}. Figure: [docs/results/robustness.png](../docs/results/robustness.png).",
            "", "| condition | model file | goal acc | relation acc | strength acc | goal r | relation r | strength r "
            "| P(truth) | confident errors |", "|---|---|---|---|---|---|---|---|---|---|"]
    for condition, models in r["conditions"].items():
        for name, m in models.items():
            rows.append(f"| {condition} | {name} (`{r['models'][name]}`) | {fmt(m['goal_accuracy'])} | "
                        f"{fmt(m['relation_accuracy'])} | {fmt(m['strength_accuracy'])} | {fmt(m['goal_r'])} | "
                        f"{fmt(m['relation_r'])} | {fmt(m['strength_r'])} | {fmt(m['mean_p_truth'])} | "
                        f"{fmt(m['confident_errors'], 3)} |")
    for condition, models in r.get("ideal", {}).items():
        for name, m in models.items():
            rows.append(f"| {condition} | *{name}* (`{r['ideal_models'][condition][name]}`) | "
                        f"{fmt(m['goal_accuracy'])} | {fmt(m['relation_accuracy'])} | {fmt(m['strength_accuracy'])} | "
                        f"{fmt(m['goal_r'])} | {fmt(m['relation_r'])} | {fmt(m['strength_r'])} | "
                        f"{fmt(m['mean_p_truth'])} | {fmt(m['confident_errors'], 3)} |")
    if r.get("ideal"):
        told = {"noisy agents": "the agents' noise, the ceiling of what that motion shows",
                "physics": "the world's masses, drag, friction and force scale, judging copies of the stimuli with "
                           "the scene and physics the agents lived in",
                "all": "both of these; the position noise it is not told, its latent beta absorbs it"}
        rows += ["", "Observers told the truth of a condition's departure instead of inferring it (the default's "
                 "hypotheses and priors; in italics above): " + "; ".join(
                     f"{c}: *{name}*, told {told.get(c, 'what its model file says')}" for c, models in r["ideal"].items()
                     for name in models) + ". What the default loses against them is what inferring that departure "
                 "costs."]
        expected = [f"{c}: goals {fmt(m['goal_expected_accuracy'])}, relation {fmt(m['relation_expected_accuracy'])}, "
                    f"strength {fmt(m['strength_expected_accuracy'])}"
                    for c, models in r["ideal"].items() for m in models.values() if "goal_expected_accuracy" in m]
        if expected:
            rows[-1] += (" Their expected accuracy under their own posterior (the mean probability each gives its "
                         "answer; were its model the motion's generative model, an estimate of the best accuracy any "
                         "observer can reach): " + "; ".join(expected) + ".")
        if "default" in next(iter(r["conditions"].values())):
            rows += ["", "The default model file against the observer told the truth of each condition:", "",
                     "| condition | goal acc: default | told | relation acc: default | told | strength acc: default "
                     "| told |", "|---|---|---|---|---|---|---|"]
            for c, models in r["ideal"].items():
                d = r["conditions"][c]["default"]
                for m in models.values():
                    rows.append(f"| {c} | {fmt(d['goal_accuracy'])} | {fmt(m['goal_accuracy'])} | "
                                f"{fmt(d['relation_accuracy'])} | {fmt(m['relation_accuracy'])} | "
                                f"{fmt(d['strength_accuracy'])} | {fmt(m['strength_accuracy'])} |")
    rows += ["", "Conditions: " + "; ".join(
        f"{c}: " + (", ".join(f"{k} {v:g}" for k, v in m.items() if v is not None and v != {"mass_spread": 0,
                    "drag_scale": 1, "friction_scale": 1, "force_scale": 1, "position_noise": 0,
                    "timing_jitter": 0}.get(k)) or "the generator's defaults")
        for c, m in r["mismatches"].items()) + ".", ""]
    if r.get("checks"):
        rows += ["Issue #12's targets for the default model file:", "", "| target | measured | met |", "|---|---|---|"]
        rows += [f"| {c['check']} | {fmt(c['value'], 3)} | {'yes' if c['met'] else '**no**'} |" for c in r["checks"]]
        rows.append("")
        rows += [f"Targets met: default {sum(c['met'] for c in r['checks'])} of {len(r['checks'])}" + "".join(
            f"; {name} (`{r['models'][name]}`) {sum(c['met'] for c in cs)} of {len(cs)}"
            for name, cs in r.get("checks_by_model", {}).items()) + "."]
        others = r.get("checks_by_model", {})
        if others:
            rows += ["", "The same targets for the other model files judged:", "",
                     "| target | " + " | ".join(others) + " |", "|---|" + "---|" * len(others)]
            for k, c in enumerate(r["checks"]):
                rows.append(f"| {c['check']} | " + " | ".join(
                    f"{fmt(cs[k]['value'], 3)}{'' if cs[k]['met'] else ' (**no**)'}" for cs in others.values()) + " |")
        rows.append("")
    return rows


def section_robustness_seeds(r):
    if not r:
        return []
    seeds = r["seeds"]
    n_seeds = len(seeds)
    rows = ["## Which of issue #12's targets any observer meets: the default against observers told the truth, "
            "over seeds (issue #12)", "",
            f"`{r['command']}` on {r['machine']}: the conditions of `benchmarks/robustness.py`, {r['n']} stimuli per "
            f"condition and seed, on seeds {', '.join(map(str, r['seed_list']))} (each chose no setting), judged by "
            "the default model file and, where a condition has one, by the observer told the truth of its departure "
            "(noisy agents: told the agents' noise; physics: told the world's physics; all: told both). A target "
            "that the told observer misses on a seed is one no observer reaches there: the motion does not show "
            "enough. Both are scored against the default's accuracy on that seed's matched stimuli. Figure: "
            "[docs/results/robustness_seeds.png](../docs/results/robustness_seeds.png).", "",
            "| seed | condition | goal acc: default | told | relation acc: default | told | strength acc: default "
            "| told | confident errors: default | told |", "|---|---|---|---|---|---|---|---|---|---|"]
    for seed, s in seeds.items():
        for condition, d in s["conditions"].items():
            t = s["told"].get(condition)

            def told(key, digits=2):
                return fmt(t[key], digits) if t else "—"

            rows.append(f"| {seed} | {condition} | {fmt(d['goal_accuracy'])} | {told('goal_accuracy')} | "
                        f"{fmt(d['relation_accuracy'])} | {told('relation_accuracy')} | "
                        f"{fmt(d['strength_accuracy'])} | {told('strength_accuracy')} | "
                        f"{fmt(d['confident_errors'], 3)} | {told('confident_errors', 3)} |")
    conditions = list(next(iter(seeds.values()))["conditions"])
    rows += ["", f"Pooled over the {n_seeds} seeds ({n_seeds * r['n']} stimuli per condition; the mean of the seeds' "
             "accuracies):", "", "| condition | goal acc: default | told | relation acc: default | told | "
             "strength acc: default | told |", "|---|---|---|---|---|---|---|"]
    for condition in conditions:
        def pooled(key, told=False):
            values = [(s["told"][condition] if told else s["conditions"][condition])[key] for s in seeds.values()
                      if not told or condition in s["told"]]
            return fmt(sum(values) / len(values)) if values else "—"
        rows.append(f"| {condition} | " + " | ".join(f"{pooled(key)} | {pooled(key, True)}" for key in
                    ("goal_accuracy", "relation_accuracy", "strength_accuracy")) + " |")
    rows += ["", f"Each target: on how many of the {n_seeds} seeds the default meets it, and the best observer (told "
             "the truth where the condition has one, else the default itself); the values per seed in the order "
             "above.", "", "| target | default: seeds met | values | best observer | seeds met | values |",
             "|---|---|---|---|---|---|"]
    for t in r["targets"]:
        rows.append(f"| {t['check']} | {t['default_met']} of {n_seeds} | "
                    f"{', '.join(fmt(v, 3) for v in t['default_values'])} | {t['observer']} | "
                    f"{t['told_met']} of {n_seeds} | {', '.join(fmt(v, 3) for v in t['told_values'])} |")
    met_default = sum(t["default_met"] == n_seeds for t in r["targets"])
    met_told = sum(t["told_met"] == n_seeds for t in r["targets"])
    unreachable = [t["check"] for t in r["targets"] if t["told_met"] < n_seeds and t["observer"] != "default"]
    untold = [t["check"] for t in r["targets"] if t["told_met"] < n_seeds and t["observer"] == "default"]
    rows += ["", f"Met on every seed: by the default {met_default} of {len(r['targets'])} targets; by the best "
             f"observer {met_told} of {len(r['targets'])}."
             + (f" Missed on some seed by the observer told the truth, so by any observer there: "
                f"{'; '.join(unreachable)}." if unreachable else "")
             + (f" Missed on some seed by the default, in a condition without a told observer (what another "
                f"observer could reach there is not measured): {'; '.join(untold)}." if untold else ""), ""]
    return rows


JUDGE_NAMES = {"gspi": "GSPI", "cue1": "Cue-1", "cue2": "Cue-2", "cue3": "Cue-3"}


def section_scene_families(r):
    if not r:
        return []
    rows = ["## Beyond the paper's set-up: more objects, chases (issue #13)", "",
            f"`{r['command']}` on {r['machine']}. Objects: for each number of objects, test stimuli from "
            "`flatland generate --objects N` (seed 5200 + N, which chose no setting) judged by GSPI (the default model "
            "file; tables with "
            f"{r['simulations']} MCTS simulations of depth {r['depth']}) and the cue models trained on other "
            "stimuli of that family (seed 5100 + N), scored by `flatland evaluate` against the truth. Accuracy: the "
            "most probable answer, a tie of k answers counting 1/k.", "",
            "| objects | goal labels | test stimuli | judge | goal acc | relation acc | strength acc | goal r | "
            "relation r | strength r |", "|---|---|---|---|---|---|---|---|---|---|"]
    for n, arm in r["objects"].items():
        for judge, m in arm["judges"].items():
            rows.append(f"| {n} | {arm['n_goal_labels']} | {arm['n_test']} (train {arm['n_train']}) | "
                        f"{JUDGE_NAMES.get(judge, judge)} | {fmt(m['goal_accuracy'])} | "
                        f"{fmt(m['relation_accuracy'])} | {fmt(m['strength_accuracy'])} | {fmt(m['goal_r'])} | "
                        f"{fmt(m['relation_r'])} | {fmt(m['strength_r'])} |")
    c = r.get("chase")
    if c:
        rows += ["", f"Chases: {c['n']} stimuli of `flatland generate --scenario chase` (seed {c['seed']}), GSPI with "
                 f"`{c['model']}` (goal types on, approach, touch, avoid).", "",
                 "| measure | value |", "|---|---|",
                 f"| avoiding agent: MAP goal is \"avoid <chaser>\" | {fmt(c['avoider_accuracy'])} |",
                 f"| avoiding agent: mean P(avoid <chaser>) | {fmt(c['avoider_mean_p_truth'])} |",
                 f"| chasing agent: MAP goal is \"approach <avoider>\" | {fmt(c['chaser_accuracy'])} |",
                 f"| relationship: MAP neutral | {fmt(c['neutral_accuracy'])} |",
                 f"| GSPI seconds per chase (2 workers) | {fmt(c['seconds_mean'], 1)} |", "",
                 "A chasing agent is often read as hindering the other's avoid goal (the same motion: to chase one who "
                 "keeps away is to hinder its keeping away), hence the chaser's and the relationship's lower scores."]
        missed = [row for row in c["rows"] if row["avoider_truth"] not in row["avoider_map"]]
        if missed:
            rows += ["", "Avoiders not recognised: " + "; ".join(
                f"{m['stimulus']} (MAP {', '.join(m['avoider_map'])})" for m in missed) + "."]
    return rows + [""]


def section_fuzz(r):
    if not r:
        return []
    rows = ["## Bad input never a traceback: fuzzed loaders (issue #15)", "",
            f"`{r['command']}` on {r['machine']} (seed {r['seed']}, {r['limit_seconds']:g} s limit per case, "
            f"{r['seconds'] / 60:.1f} min). Each case is one mutated input given to the loader a command calls; "
            "rejected: a one-line error naming the file; unnamed: an error that does not name it; uncaught: a "
            "traceback; accepted inputs are checked again against the documented invariants.", "",
            "| input | cases | accepted | rejected | unnamed | uncaught | hang |", "|---|---|---|---|---|---|---|"]
    for kind, t in r["kinds"].items():
        rows.append(f"| {kind} | {t['n']} | {t['accepted']} | {t['rejected']} | {t['unnamed']} | {t['uncaught']} | "
                    f"{t['hang']} |")
    bad = [f"{kind} {outcome}: {', '.join(examples[:3])}" for kind, t in r["kinds"].items()
           for outcome, examples in t["examples"].items()]
    if bad:
        rows += ["", "Failing inputs: " + "; ".join(bad)]
    rows += ["", "Model files are traced under `FLATLAND_MODEL_TIMEOUT` = 5 s here (the fuzzer's setting; 60 s by "
             "default), so an endless loop is a rejection, not a hang."]
    before = load("fuzz_before_fixes.json")
    if before:
        rows += ["", f"Before the fixes (`{before['command']}`, the same mutator, commit "
                 f"{HISTORIC['fuzz_before_fixes']}; {when('fuzz_before_fixes')[0]}): " + "; ".join(
            f"{kind} {t['uncaught']} uncaught and {t['hang']} hangs of {t['n']}" for kind, t in before["kinds"].items())
            + ". Examples: " + "; ".join(e for t in before["kinds"].values() for v in t["examples"].values()
                                       for e in v[:1]) + "."]
    return rows + [""]


def section_defects(r):
    if not r:
        return []
    rows = ["### Each defect of the issue, before and after the fixes", "",
            f"`{r['command']}` on {r['machine']} ({r['seconds']:.0f} s): every case is run in a subprocess by the "
            f"code of commit {r['before']} (before the fixes) and of {r['after']}; the same cases are "
            "`tests/test_defects.py`. **" + f"{r['failed_before']} of {r['n']}** cases fail before the fixes and "
            f"**{r['refused_after']} of {r['n']}** are refused after (one line naming the input, exit status 2).",
            "", "| defect | case | before | after |", "|---|---|---|---|"]
    for c in r["cases"]:
        rows.append(f"| {c['defect']} | {c['case']} | {c['before'][:90].replace('|', '/')} | {c['after']} |")
    same = sorted({c["defect"] for c in r["cases"] if c["before"] == "refused"})
    if same:
        rows += ["", "Cases refused already before the fixes (the issue's reproduction differed, or an earlier "
                 f"change had met it): defects {', '.join(map(str, same))}; each of defects "
                 f"{', '.join(map(str, sorted({c['defect'] for c in r['cases'] if c['before'] != 'refused'})))} "
                 "has at least one case that failed before."]
    return rows + [""]


def section_experiment_selection(r):
    if not r:
        return []
    s = r["summary"]
    a, d = s["ambiguity"], s["separation"]
    return ["### Choosing the experiment's stimuli from a generated pool (issue #17)", "",
            f"`.venv/bin/python benchmarks/experiment_selection.py --workers 2`: `flatland experiment select` chose "
            f"{r['n']} of {r['n_pool']} generated stimuli (seed {r['pool_seed']}, which chose no setting) for variety, "
            f"GSPI's ambiguity and the separation of GSPI from the cue models ({', '.join(r['cue_models'])}). "
            f"Strata of the ground truth covered: {s['strata_covered']} of {s['strata_in_pool']}; GSPI's ambiguity "
            f"(mean normalised entropy) {a['chosen_mean']:.3f} chosen against {a['pool_mean']:.3f} in the pool; "
            f"separation (Jensen–Shannon, bits) {d['chosen_mean']:.3f} against {d['pool_mean']:.3f}. What was chosen "
            "and why, pick by pick: [docs/experiment/selection/report.md](../docs/experiment/selection/report.md).",
            ""]


def section_known_bugs(r):
    if not r:
        return []
    return ["### Plausible bugs in what users read, each against the default tests (issue #18)", "",
            f"`.venv/bin/python benchmarks/known_bugs.py`: {r['what']}. Caught by the tests before issue #18's tests: "
            f"**{r['caught']['before']} of {r['n_bugs']}**; with them: **{r['caught']['after']} of {r['n_bugs']}** "
            f"(the issue's four kinds all caught: {'yes' if r['issue_kinds_all_caught_after'] else 'no'}).", "",
            r["table"].rstrip(), ""]


def section_speed(r):
    if not r:
        return []
    inf, smc, gen, prof = r["infer_seconds"], r["smc_no_pruning"], r["generator_seconds"], r["tables_profile"]
    video = 10.0  # decision steps per second of the video
    rounds = r.get("rounds", 1)
    if rounds > 1:
        g_before, g_after = (statistics.median(gen[k]) for k in ("before", "after"))
        how = (f"each figure from a fresh process, the median of {rounds} rounds that run every setting in turn "
               "(every round's figure below the table)")
    else:  # results from before the rounds: one run of each, the generator's mean
        g_before, g_after = (sum(gen[k]) / len(gen[k]) for k in ("before", "after"))
        how = "each figure from a fresh process"
    rows = ["## Compiled inner loop: before and after (issue #16)", "",
            f"`{r['command']}` on {r['machine']}, {r['workers']} workers; before = commit {r['before']} (the planner "
            f"in Python), after = {r['after']}; {how}.", "",
            "| measure | before | after | target |", "|---|---|---|---|",
            f"| `flatland infer` on the demo, start to last output, cold table cache | {inf['before']:.1f} s | "
            f"{inf['after_warm_compile_cache']:.1f} s (warm compilation cache); {inf['after_cold_compile_cache']:.1f} s "
            "(cold) | ≤ 5 s |",
            f"| online SMC, pruning off, decision steps per second (video: 10) | {smc['before']['steps_per_second']:.1f} "
            f"({smc['before']['steps_per_second'] / video:.2f}× video) | {smc['after']['steps_per_second']:.1f} "
            f"({smc['after']['steps_per_second'] / video:.2f}× video) | ≥ 1.5× video |",
            f"| generator, seconds per 10 s stimulus | {g_before:.1f} | {g_after:.1f} ({g_before / g_after:.1f}× "
            "faster) | ≥ 3× faster |", ""]
    if rounds > 1:
        def each(values, unit):
            return ", ".join(f"{v:.1f}{unit}" for v in values)
        infer_rounds, smc_rounds = r["infer_rounds"], r["smc_rounds"]
        rows += [f"Every round: `flatland infer` before {each(infer_rounds['before'], ' s')}; after, warm compilation "
                 f"cache {each(infer_rounds['after_warm_compile_cache'], ' s')}; cold "
                 f"{each(infer_rounds['after_cold_compile_cache'], ' s')}. SMC steps per second before "
                 f"{each(smc_rounds['before'], '')}; after {each(smc_rounds['after'], '')}. Generator seconds per "
                 f"stimulus before {each(gen['before'], ' s')}; after {each(gen['after'], ' s')}.", ""]
    if "infer_cpu_seconds" in r:  # results from before the CPU time was measured have none
        cpu, cores = r["infer_cpu_seconds"], int(r["machine"].split(" cores")[0].split()[-1])
        rows += [f"CPU time of `flatland infer` and every process it starts (user and system, medians): before "
                 f"{cpu['before']:.1f} s; after {cpu['after_warm_compile_cache']:.1f} s with a warm compilation cache "
                 f"and {cpu['after_cold_compile_cache']:.1f} s with a cold one. On {cores} cores the command's wall "
                 f"time cannot fall below its CPU time divided by {cores}: "
                 f"**{cpu['after_warm_compile_cache'] / cores:.1f} s** after, against the target of 5 s.", ""]
    if "resident_seconds" in r:  # results from before this was measured have none
        walls, cpus = r["resident_seconds"], r["resident_cpu_seconds"]
        rows += [f"The same command run {len(walls)} times over in one Python process (`flatland_ppl.cli.main`, as a "
                 "notebook or a process that stays up between runs calls it; a new output folder each time, so the "
                 "tables are computed afresh; warm compilation cache; medians over the rounds): "
                 + ", ".join(f"run {k + 1} {w:.1f} s ({c:.1f} CPU-s)" for k, (w, c) in enumerate(zip(walls, cpus)))
                 + f". From the second run on, the imports, JAX's tracing and the writers' first use are behind it: "
                 f"**{walls[-1]:.1f} s** against the target of 5 s. Every round's runs: "
                 + "; ".join(", ".join(f"{v:.1f} s" for v in x["seconds"]) for x in r["resident_rounds"]) + ".", ""]
    rows += [
            f"Profile of the new tables (one process, {prof['steps']} decision steps of the demo after the first): "
            f"{prof['seconds_per_step'] * 1000:.0f} ms per step; the searches simulated "
            f"{prof['decision_steps_searched']:,} decision steps and the physics predictions at most "
            f"{prof['decision_steps_predicted_at_most']:,}; pymunk steps this scene in "
            f"{prof['pymunk_step_seconds'] * 1e6:.2f} µs and a compiled transition (restore, boundary, 6 steps, "
            f"read-back) takes {prof['transition_seconds'] * 1e6:.1f} µs from Python, so pymunk's stepping is "
            f"**{prof['physics_share']:.0%}** of the tables' time. The rest is building the objective potentials in "
            "Python (the symbolic A* plans and the distance fields toward points) and the step's bookkeeping.", ""]
    return rows


def section_kill_resume(r):
    if not r:
        return []
    return [f"`{r['command']}` on {r['machine']}: `flatland train-cues` killed with SIGKILL after "
            f"{', '.join(f'{x:g}' for x in r['kills']['train-cues'])} s and `flatland evaluate` after "
            f"{', '.join(f'{x:g}' for x in r['kills']['evaluate'])} s (uninterrupted: "
            f"{r['uninterrupted_seconds']['train-cues']:.0f} s and {r['uninterrupted_seconds']['evaluate']:.0f} s), "
            f"then run to the end: the same cue models as an uninterrupted run: "
            f"{'yes' if r['same_cue_models'] else '**no**'}; the same table1.json: "
            f"{'yes' if r['same_table1'] else '**no**'}.", ""]


def section_mutation(r):
    """Mutation testing (issue #18): the score per module from mutmut's verdicts, every surviving mutant with its
    diff, and every mutant argued equivalent with the argument (benchmarks/mutation.py)."""
    if not r:
        return []
    machine = r.get("provenance", {}).get("machine", {})
    known = sorted({m["children"] for m in r["modules"].values() if "children" in m})
    at_once = " or ".join(map(str, known)) or "?"
    rows = ["## Mutation testing (issue #18)", "",
            f"`{r['command']}` with {r['tool']} on {machine.get('cores', '?')} cores, {at_once} mutant(s) tested at "
            "once (the last run of each module; 'at once' below, '—' where a run before this was recorded): "
            "mutmut's own verdict of every mutant of the modules whose output users read, each tested with "
            "the tests that check that module's answers (named below; slow end-to-end runs left out). Killed = "
            "mutmut's `killed`, `timeout` or `segfault`; surviving = `survived`, `no tests` (no selected test calls "
            "the function) or `suspicious`. Equivalent mutants (no input tells them from the code) are reviewed in "
            f"`{r['equivalent_file']}`, each with its argument. **Score = killed / (mutants − equivalent − not "
            "checked).** Minutes: the wall time of the module's completed runs (an interrupted run is not counted).",
            "",
            "| module | mutants | killed | surviving | equivalent | not checked | score | minutes | at once | tests |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for name, m in r["modules"].items():
        scored = "" if m["scored_mutants"] == ["all"] else f" ({', '.join(m['scored_mutants'])})"
        tests = ", ".join(f"`{t.removeprefix('tests/')}`" for t in m["tests"])
        left_out = f"; not: {', '.join(m['tests_left_out'])}" if m["tests_left_out"] else ""
        score = "—" if m["score"] is None else f"**{m['score']:.1%}**"
        rows.append(f"| `{m['module']}`{scored} | {m['total']} | {m['killed']} | {m['surviving']} | "
                    f"{m['equivalent']} | {m['not_checked']} | {score} | {r['seconds'].get(name, 0) / 60:.0f} | "
                    f"{m.get('children', '—')} | {tests}{left_out} |")
    total = {k: sum(m[k] for m in r["modules"].values()) for k in ("total", "killed", "equivalent", "not_checked")}
    scored = total["total"] - total["equivalent"] - total["not_checked"]
    if scored:
        rows.append(f"| all | {total['total']} | {total['killed']} | "
                    f"{sum(m['surviving'] for m in r['modules'].values())} | {total['equivalent']} | "
                    f"{total['not_checked']} | **{total['killed'] / scored:.1%}** | "
                    f"{sum(r['seconds'].values()) / 60:.0f} | | |")
    unchecked = [m["module"] for m in r["modules"].values() if m["not_checked"] == m["total"]]
    if r.get("not_run") or unchecked:
        rows += ["", f"Not run yet (no score): {', '.join(f'`{m}`' for m in [*unchecked, *r.get('not_run', [])])}."]
    partial = [m["module"] for m in r["modules"].values() if 0 < m["not_checked"] < m["total"]]
    if partial:
        rows += ["", f"Run in part (the score is over the mutants checked so far, mutmut's cheapest first): "
                 f"{', '.join(f'`{m}`' for m in partial)}."]
    for key, title in (("surviving_mutants", "Surviving mutants"), ("equivalent_mutants", "Equivalent mutants")):
        listed = sum(len(m[key]) for m in r["modules"].values())
        rows += ["", f"### {title} ({listed})", "", *(["None."] if not listed else [])]
        for m in r["modules"].values():  # one folded list per module
            if not m[key]:
                continue
            rows += [f"<details><summary><code>{m['module']}</code>: {len(m[key])}</summary>", ""]
            for x in m[key]:
                why = f" — {x['why']}" if key == "equivalent_mutants" else ""
                rows += [f"- `{x['function']}` ({x['status']}, `{x['mutant'].rsplit('.', 1)[-1]}`){why}", "",
                         "  ```diff", *["  " + line.replace("\r", "\\r") for line in x["diff"].split("\n")],
                         "  ```"]
            rows += ["", "</details>", ""]
    return rows + [""]


SECTIONS = [  # (results file, the section written from it), in the order of RESULTS.md
    ("render", section_render), ("planner", section_planner), ("behaviour", section_behaviour),
    ("gspi_speed", section_gspi_speed), ("accuracy", section_accuracy), ("smc_speed", section_smc_speed),
    ("smc_speed_paper", section_smc_speed), ("pruning", section_pruning), ("continuous_speed", section_continuous),
    ("paper_comparison", section_paper), ("calibration", section_calibration), ("robustness", section_robustness),
    ("robustness_seeds", section_robustness_seeds),
    ("grid_speed", section_grid_speed), ("calibration_robust", section_calibration),
    ("scene_families", section_scene_families), ("fuzz", section_fuzz), ("defects", section_defects),
    ("kill_resume", section_kill_resume), ("speed", section_speed), ("known_bugs", section_known_bugs), ("experiment_selection", section_experiment_selection), ("mutation", section_mutation),
]


def main():
    lines = ["# Benchmark results", "", "Generated by `benchmarks/report.py` from `benchmarks/results/*.json`; each "
             "section names the command that produced it, the commit it was measured at, and whether the code it "
             "measures has changed since (STALE: rerun it; `.venv/bin/python benchmarks/run_all.py --stale` reruns "
             "every stale one). Speed is measured here, never in tests.", "", *summary_table(), ""]
    for name, section in SECTIONS:
        lines += with_provenance(name, section(load(f"{name}.json")))
    lines += section_paper_figures()
    (HERE / "RESULTS.md").write_text("\n".join(lines))
    print(f"wrote {HERE / 'RESULTS.md'}")
    if readme_figures.write():
        print(f"rewrote the figures of {readme_figures.README.name}")


if __name__ == "__main__":
    main()
