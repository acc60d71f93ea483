"""The results viewer: one self-contained HTML page per inference run (``RUN/view.html``).

``write_viewer(run_dir)`` reads a result folder of ``flatland infer`` (``summary.json``, ``posterior.nc``) and
the stimulus it was computed from (the one ``summary.json`` records, checked by its sha256), and writes a page
with no external resources: the video (H.264, names drawn, as a ``data:`` URI), and under it one chart per
agent of each goal label's filtered posterior over time with a cursor that follows the playback (click or drag
a chart, or use the arrow keys on it, to seek); beside it each agent's final goal-label probabilities, the
relationship and the strength difference; the ground truth, when the stimulus carries it, set apart as "truth".
What the page shows is embedded as JSON (``<script id="viewer-data">``) and drawn by a little hand-written
JavaScript and inline SVG.

Time: frame ``f`` shows the world at ``(f + 1) / fps`` (``physics.render``); the timeline is the posterior at the
end of each decision step, and the cursor stands at the world time of the frame shown, reading the posterior
after the last step that has ended by then.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np

from flatland_ppl.errors import FlatlandError, UsageError
from flatland_ppl.physics.files import atomic_open, file_sha256
from flatland_ppl.vocabulary import COMPARISONS, RELATIONS

VIEW_NAME = "view.html"
SCHEMA = "flatland-viewer/1"
VIDEO_SIZE = 480  # the video's longer side in pixels
TRAILS = 1.0  # seconds of motion trail drawn behind each entity
# a goal label gets a line in the timeline if its probability ever exceeds this (the rest are summed in one grey
# line): with 12 labels the posterior starts near 8 % each, so a lower threshold draws them all
DRAW_THRESHOLD = 0.2
INTERVAL = (0.05, 0.95)  # the strength difference's central interval
# Okabe & Ito's colour-blind-safe palette, most legible on white first (yellow last)
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")
METHODS = {"enumeration": "exact enumeration", "smc": "online SMC", "is": "importance sampling"}


def write_viewer(run_dir, stimulus=None, out=None, *, video: bytes | None = None) -> Path:
    """Write the viewer page of the run in ``run_dir`` to ``out`` (default ``run_dir/view.html``); ``stimulus``
    is the stimulus file (.npz, or a stream .jsonl) the run was computed from (default: the one it records);
    ``video``: its :func:`stimulus_video`, if already made."""
    run_dir = Path(run_dir)
    summary, draws, method = _read_run(run_dir)
    path = _find_stimulus(run_dir, summary, stimulus)
    stim = _load(path)
    try:
        data = _viewer_data(run_dir, summary, stim, path.name, draws, method)
    except FlatlandError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as err:
        raise UsageError(f"{run_dir / 'summary.json'}: not as 'flatland infer' writes it "
                         f"({type(err).__name__}: {err})") from None
    page = render_page(data, video if video is not None else _video_bytes(stim))
    out = Path(out) if out is not None else run_dir / VIEW_NAME
    with atomic_open(out, "w", encoding="utf-8") as fh:
        fh.write(page)
    return out


# -- reading the run and its stimulus --------------------------------------------------------------------------

class _Video:
    """What the viewer needs of a stimulus: its scene, frames, frame rate and ground truth."""

    def __init__(self, scene, frames, fps: float, truth):
        self.scene, self.frames, self.fps, self.truth = scene, frames, float(fps), truth
        self.n_frames = int(np.asarray(frames.positions).shape[0])
        self.duration = self.n_frames / self.fps
        self.agent_names = [scene.entities[a].name for a in scene.agent_indices]


def _read_run(run_dir: Path) -> tuple[dict, dict, str]:
    """summary.json, checked; the strength draws of posterior.nc ({agent: draws}) and the method it records."""
    import xarray as xr

    if not run_dir.is_dir():
        what = "not a folder" if run_dir.exists() else "no such folder"
        raise UsageError(f"{run_dir}: {what} (a result folder of 'flatland infer --out')")
    for name in ("summary.json", "posterior.nc"):
        if not (run_dir / name).is_file():
            raise UsageError(f"{run_dir}: not an inference run (no {name}; 'flatland infer --out FOLDER' writes one)")
    where = run_dir / "summary.json"
    try:
        summary = json.loads(where.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise UsageError(f"{where}: cannot be read ({err})") from None
    if not isinstance(summary, dict) or summary.get("schema") != "flatland-gspi-summary/1":
        raise UsageError(f"{where}: not a GSPI summary (schema flatland-gspi-summary/1)")
    for key in ("agents", "relationship", "strength", "timeline"):
        if key not in summary:
            raise UsageError(f"{where}: no '{key}' (not written by 'flatland infer')")
    try:
        tree = xr.open_datatree(run_dir / "posterior.nc")
    except (OSError, ValueError) as err:
        raise UsageError(f"{run_dir / 'posterior.nc'}: cannot be read ({err})") from None
    try:
        post = tree["posterior"] if "posterior" in tree.children else None
        draws = {}
        for name in summary["agents"]:
            var = f"strength_{name}"
            if post is not None and var in post.data_vars:
                draws[name] = np.asarray(post[var].values, dtype=float).ravel()
        method = str(post.attrs.get("method", "")) if post is not None else ""
    finally:
        tree.close()
    return summary, draws, method


def _find_stimulus(run_dir: Path, summary: dict, stimulus) -> Path:
    """The stimulus file: ``stimulus``, else the one summary.json records (as recorded, or by its name in the
    run folder or beside it), whichever has the recorded sha256."""
    expected = summary.get("stimulus_sha256")
    if stimulus is not None:
        path = Path(stimulus)
        if not path.is_file():
            raise UsageError(f"{path}: no such stimulus file")
        if expected and file_sha256(path) != expected:
            raise UsageError(f"{path}: not the stimulus {run_dir} was computed from (its sha256 differs from "
                             "the one summary.json records)")
        return path
    recorded = summary.get("stimulus")
    if not recorded:
        raise UsageError(f"{run_dir}: summary.json records no stimulus file; pass --stimulus FILE")
    recorded = Path(recorded)
    candidates = [recorded, run_dir / recorded.name, run_dir.parent / recorded.name]
    found = [p for p in dict.fromkeys(candidates) if p.is_file()]
    for path in found:
        if not expected or file_sha256(path) == expected:
            return path
    where = f" ({found[0]} has another sha256)" if found else ""
    raise UsageError(f"{run_dir}: its stimulus {recorded} is not found{where}; pass --stimulus FILE")


def _load(path: Path) -> _Video:
    from flatland_ppl.physics.world import Frames

    if path.suffix == ".jsonl":
        from flatland_ppl.physics.stream import read_stream

        header, states = read_stream(path, follow=False)
        states = list(states)
        if not states:
            raise UsageError(f"{path}: the stream has no frames")
        frames = Frames(*(np.stack([s[k] for s in states]) for k in range(len(Frames._fields))))
        return _Video(header.scene, frames, header.params.fps, None)
    from flatland_ppl.physics.stimulus import load_stimulus

    stim = load_stimulus(path)
    return _Video(stim.scene, stim.frames, stim.fps, stim.ground_truth)


def stimulus_video(path) -> bytes:
    """The viewer's video of the stimulus file ``path`` (.npz or .jsonl)."""
    return _video_bytes(_load(Path(path)))


def _video_bytes(stim: _Video) -> bytes:
    """The stimulus as an H.264 .mp4 (names drawn, trails, no time bar: the player has its own)."""
    from flatland_ppl.physics.render import render_frames, write_video

    images = render_frames(stim.scene, stim.frames, fps=stim.fps, size=VIDEO_SIZE, trails=TRAILS, time_bar=False,
                           labels=True)
    with tempfile.TemporaryDirectory(prefix="flatland-view-") as tmp, warnings.catch_warnings():
        # imageio-ffmpeg starts ffmpeg with fork + exec; after JAX is loaded its fork warning is moot (exec follows)
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        path = Path(tmp) / "video.mp4"
        write_video(path, images, fps=stim.fps)
        return path.read_bytes()


# -- what the page shows ---------------------------------------------------------------------------------------

def _hex(colour: str) -> str:
    from PIL import ImageColor

    return "#{:02x}{:02x}{:02x}".format(*ImageColor.getrgb(colour)[:3])


def _method_label(summary: dict, method: str) -> tuple[str, str]:
    method = method or summary.get("method") or "enumeration"
    continuous = "continuous_strengths" in summary
    n = (summary.get("smc") or {}).get("n_particles") or (summary.get("diagnostics") or {}).get("n_particles")
    label = METHODS.get(method, method)
    if continuous:
        label = ("SMC" if method == "smc" else label) + " over continuous strengths"
    if n:
        label += f" ({n} particles)"
    return method, label


def _strength(summary: dict, draws: dict, names: list[str]) -> dict:
    """E[f_0 - f_1], its central interval, P(stronger / same / weaker) and each agent's expected force."""
    s = summary["strength"]
    out = {"pair": list(s.get("pair") or names[:2]), "mean": float(s["expected_difference"]),
           "comparison": [s.get(f"p_{c}") for c in COMPARISONS], "interval": None, "interval_source": None,
           "interval_level": INTERVAL[1] - INTERVAL[0], "same_tolerance": None, "agents": []}
    cont = summary.get("continuous_strengths")
    if cont:
        q = cont.get("difference_quantiles") or {}
        lo, hi = q.get(f"{INTERVAL[0]:g}"), q.get(f"{INTERVAL[1]:g}")
        if lo is not None and hi is not None:
            out["interval"], out["interval_source"] = [float(lo), float(hi)], "weighted particles"
        out["same_tolerance"] = cont.get("same_tolerance")
        for name in names:
            agent = cont["agents"][name]
            out["agents"].append({"name": name, "mean": float(agent["mean"]), "sd": float(agent["sd"])})
    else:
        a, b = out["pair"]
        if a in draws and b in draws and len(draws[a]) == len(draws[b]) and len(draws[a]):
            diff = draws[a] - draws[b]
            out["interval"] = [float(x) for x in np.quantile(diff, INTERVAL)]
            out["interval_source"] = f"{len(diff)} posterior draws"
        for name in names:
            probs = summary["agents"][name].get("strength_probs") or {}
            levels = np.array([float(k) for k in probs]), np.array([float(v) for v in probs.values()])
            mean = float(np.dot(*levels) / levels[1].sum()) if levels[1].sum() > 0 else None
            out["agents"].append({"name": name, "mean": mean,
                                  "levels": levels[0].tolist(), "probs": levels[1].tolist()})
    return out


def _truth(truth, names: list[str], same_tolerance) -> dict | None:
    """The ground truth in the viewer's terms: goal label per agent, relationship, forces, comparison."""
    if not isinstance(truth, dict):
        return None
    out = {}
    labels = (truth.get("outcomes") or {}).get("goal_labels")
    if isinstance(labels, list) and len(labels) == len(names):
        out["goal_labels"] = [str(x) for x in labels]
    if truth.get("relationship") in RELATIONS:
        out["relationship"] = truth["relationship"]
    f = truth.get("strengths")
    if isinstance(f, list) and len(f) == len(names) and all(isinstance(x, (int, float)) for x in f):
        out["strengths"] = [float(x) for x in f]
        if len(f) >= 2:
            d = float(f[0]) - float(f[1])
            tol = (same_tolerance or 0.0) * (float(f[0]) + float(f[1])) / 2  # as results.particles counts "same"
            same = abs(d) < tol if tol > 0 else d == 0
            out["comparison"] = "same" if same else "stronger" if d > 0 else "weaker"
            out["difference"] = d
    return out or None


def _drawn(timeline: np.ndarray) -> list[int]:
    """The labels drawn in a timeline (T, L): those ever above ``DRAW_THRESHOLD``, the most probable first."""
    if timeline.size == 0:
        return []
    peak = timeline.max(axis=0)
    return [int(j) for j in np.argsort(-peak, kind="stable") if peak[j] > DRAW_THRESHOLD]


def _viewer_data(run_dir: Path, summary: dict, stim: _Video, stimulus_name: str, draws: dict, method: str) -> dict:
    """The JSON the page draws: the run's numbers as summary.json has them, by agent, with the stimulus's
    time axis, the agents' colours and the ground truth."""
    names = list(summary["agents"])
    if stim.agent_names != names:
        raise UsageError(f"{stimulus_name}: its agents ({', '.join(stim.agent_names)}) are not the run's "
                         f"({', '.join(names)})")
    timeline = summary["timeline"]
    times = [float(t) for t in timeline["times"]]
    if times and times[-1] > stim.duration + 1e-6:
        raise UsageError(f"{stimulus_name}: {stim.duration:g} s long, but the run's timeline reaches {times[-1]:g} s")
    colours = {stim.scene.entities[a].name: _hex(stim.scene.entities[a].colour) for a in stim.scene.agent_indices}
    agents = []
    for name in names:
        labels = list(timeline["labels"][name])
        goal_probs = summary["agents"][name]["goal_probs"]
        if list(goal_probs) != labels:
            raise UsageError(f"{run_dir / 'summary.json'}: {name}'s goal labels differ between 'agents' and "
                             "'timeline'")
        probs = np.asarray(timeline["probs"][name], dtype=float).reshape(len(times), len(labels))
        drawn = _drawn(probs)
        agents.append({"name": name, "colour": colours[name], "labels": labels,
                       "final": [float(goal_probs[x]) for x in labels], "timeline": probs.tolist(), "drawn": drawn,
                       "map_goal": summary["agents"][name].get("map_goal")})
    # one colour (and a dash, past the palette) per label index, the same for every agent: each agent's final
    # answer first, then the drawn labels by their peak
    colour_of = {}
    for j in [int(np.argmax(a["final"])) for a in agents] + [j for a in agents for j in a["drawn"]]:
        colour_of.setdefault(j, len(colour_of))
    for agent in agents:
        agent["style"] = {str(j): [PALETTE[colour_of[j] % len(PALETTE)], colour_of[j] // len(PALETTE)]
                          for j in agent["drawn"]}
    method, method_label = _method_label(summary, method)
    strength = _strength(summary, draws, names)
    truth = stim.truth if stim.truth is not None else summary.get("ground_truth")
    rel = summary["relationship"]
    return {
        "schema": SCHEMA,
        "stimulus": stimulus_name, "model_file": summary.get("model_file"), "run": run_dir.resolve().name,
        "method": method, "method_label": method_label,
        "log_evidence": summary.get("log_evidence"),
        "video": {"fps": stim.fps, "n_frames": stim.n_frames, "duration": stim.duration},
        "times": times, "draw_threshold": DRAW_THRESHOLD,
        "agents": agents,
        "relationship": {"labels": list(RELATIONS), "probs": [float(rel[r]) for r in RELATIONS],
                         "map": summary.get("map_relationship")},
        "strength": strength,
        "truth": _truth(truth, names, strength["same_tolerance"]),
        "observer": summary.get("observer"), "budget": summary.get("budget"),
        "map_hypothesis": summary.get("map_hypothesis"),
    }


# -- the page --------------------------------------------------------------------------------------------------

def _json_for_script(data: dict) -> str:
    """JSON that can sit inside <script>: no "<" (so no "</script>"), no NaN."""
    text = json.dumps(data, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


def render_page(data: dict, video: bytes) -> str:
    """The HTML page drawing ``data`` (``_viewer_data``), with the .mp4 ``video`` embedded."""
    title = f"{data['stimulus']} · {data['model_file'] or 'GSPI'} · {data['method_label']}"
    uri = "data:video/mp4;base64," + base64.b64encode(video).decode("ascii")
    size = math.ceil(len(video) / 1024)
    fill = {"TITLE": html.escape(title), "H1": html.escape(data["stimulus"]), "VIDEO_KB": str(size), "VIDEO": uri,
            "CSS": CSS, "JS": JS, "DATA": _json_for_script(data)}
    return re.sub(r"%([A-Z0-9_]+)%", lambda m: fill[m.group(1)], PAGE)  # one pass: no text is read twice


PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="flatland view">
<title>%TITLE%</title>
<style>%CSS%</style>
</head>
<body>
<header>
  <div class="heading">
    <p class="eyebrow">GSPI inference run</p>
    <h1>%H1%</h1>
    <p class="meta" id="meta"></p>
  </div>
  <aside class="truth-box" id="truth" aria-label="ground truth" hidden></aside>
</header>
<main>
  <section class="left" aria-label="video and goal posterior over time">
    <figure class="video">
      <video id="video" muted playsinline preload="auto" aria-label="the stimulus (click to play or pause)">
        <source src="%VIDEO%" type="video/mp4">
      </video>
      <figcaption>
        <span class="controls">
          <button type="button" id="back" title="one decision step back (←)"
            aria-label="one step back">◀︎</button>
          <button type="button" id="play" aria-label="play or pause">play</button>
          <button type="button" id="fwd" title="one decision step on (→)" aria-label="one step on">▶︎</button>
          <label>speed <select id="rate"><option value="0.25">¼×</option><option value="0.5">½×</option>
            <option value="1" selected>1×</option><option value="2">2×</option></select></label>
        </span>
        <span id="readout" class="readout" aria-live="off"></span>
      </figcaption>
    </figure>
    <div id="charts"></div>
  </section>
  <section class="right" aria-label="final posterior">
    <div class="card"><h2>Goal at the end</h2><div id="goals"></div></div>
    <div class="card"><h2>Relationship</h2><div id="relationship"></div></div>
    <div class="card"><h2>Strength</h2><div id="strength"></div></div>
    <details class="card"><summary>Run details</summary><div id="details"></div></details>
  </section>
</main>
<footer>Made by <code>flatland view</code> (video %VIDEO_KB% KB, embedded; the page uses no network).
  Click or drag a timeline to seek; arrow keys on a timeline step by one decision step.</footer>
<noscript><p class="noscript">The charts are drawn by the page's JavaScript, which is turned off.</p></noscript>
<script type="application/json" id="viewer-data">%DATA%</script>
<script>%JS%</script>
</body>
</html>
"""

CSS = """
:root { --ink: #1f2328; --muted: #59636e; --line: #d0d7de; --card: #f6f8fa; --track: #e6e9ed; --accent: #0072B2; }
* { box-sizing: border-box; }
body { margin: 0 auto; max-width: 1120px; padding: 18px 22px 28px; color: var(--ink); background: #fff;
  font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
header { display: flex; gap: 18px; align-items: flex-start; justify-content: space-between; flex-wrap: wrap;
  border-bottom: 1px solid var(--line); padding-bottom: 10px; margin-bottom: 14px; }
h1 { font-size: 22px; margin: 0 0 2px; font-weight: 650; }
h2 { font-size: 13px; text-transform: uppercase; letter-spacing: .06em; color: var(--muted); margin: 0 0 8px; }
.heading { flex: 1 1 480px; }
.eyebrow { margin: 0; font-size: 12px; text-transform: uppercase; letter-spacing: .08em; color: var(--muted); }
.meta { margin: 2px 0 0; color: var(--muted); }
.meta b { color: var(--ink); font-weight: 600; }
.nw { white-space: nowrap; }
.truth-box { border: 1.5px dashed #555; border-radius: 8px; padding: 6px 12px; background: #fff; flex: 0 0 auto; }
.truth-box h2 { margin-bottom: 4px; color: var(--ink); }
.truth-box table { border-collapse: collapse; }
.truth-box td { padding: 1px 10px 1px 0; vertical-align: top; }
main { display: grid; grid-template-columns: 500px minmax(300px, 1fr); gap: 22px; align-items: start; }
@media (max-width: 880px) { main { grid-template-columns: 1fr; } }
figure.video { margin: 0; }
video { display: block; width: 480px; max-width: 100%; height: auto; border: 1px solid var(--line); border-radius: 6px;
  background: #eee; margin: 0 auto 0 10px; cursor: pointer; }
figcaption { display: flex; justify-content: space-between; align-items: center; gap: 10px; margin: 6px 0 4px 10px;
  width: 480px; max-width: 100%; }
.controls { display: flex; gap: 6px; align-items: center; }
button, select { font: inherit; font-size: 13px; border: 1px solid var(--line); background: #fff; border-radius: 5px;
  padding: 2px 9px; cursor: pointer; color: var(--ink); }
button:hover, select:hover { background: var(--card); }
button:focus-visible, select:focus-visible, svg.chart:focus-visible { outline: 2px solid var(--accent);
  outline-offset: 2px; }
.readout { color: var(--muted); font-variant-numeric: tabular-nums; }
.chart-block { margin: 14px 0 0; }
.chart-title { display: flex; align-items: baseline; gap: 8px; margin: 0 0 2px 10px; font-weight: 600; }
.chart-title small { color: var(--muted); font-weight: 400; }
.dot { display: inline-block; width: 11px; height: 11px; border-radius: 50%; border: 1.5px solid #333;
  vertical-align: -1px; }
svg.chart { display: block; width: 500px; max-width: 100%; height: auto; cursor: crosshair; touch-action: none;
  user-select: none; }
svg.chart text { font-size: 10px; fill: var(--muted); }
svg.chart .grid { stroke: #e3e6ea; stroke-width: 1; }
svg.chart .axis { stroke: #9aa3ad; stroke-width: 1; }
svg.chart .cursor { stroke: #1f2328; stroke-width: 1.5; }
svg.chart .line { fill: none; stroke-width: 2; stroke-linejoin: round; }
.legend { display: flex; flex-wrap: wrap; gap: 2px 14px; margin: 2px 0 0 42px; font-size: 12.5px; }
.legend .key { display: inline-flex; align-items: center; gap: 5px; white-space: nowrap; }
.legend .val { font-variant-numeric: tabular-nums; font-weight: 600; min-width: 34px; display: inline-block; }
.legend .others { color: var(--muted); }
.card { background: var(--card); border: 1px solid var(--line); border-radius: 8px; padding: 10px 14px 12px;
  margin-bottom: 14px; }
details.card > summary { cursor: pointer; font-size: 13px; text-transform: uppercase; letter-spacing: .06em;
  color: var(--muted); font-weight: 650; }
.agent-head { font-weight: 600; margin: 6px 0 3px; display: flex; align-items: center; gap: 6px; }
.bars { display: grid; grid-template-columns: minmax(110px, max-content) 1fr 46px; gap: 3px 8px; align-items: center; }
.bar-label { white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }
.bar-track { height: 13px; background: var(--track); border-radius: 3px; overflow: hidden; }
.bar-fill { height: 100%; border-radius: 3px; min-width: 1px; }
.bar-val { text-align: right; font-variant-numeric: tabular-nums; font-weight: 600; }
.truth { display: inline-block; border: 1.3px dashed #333; border-radius: 9px; font-size: 10.5px; line-height: 1.3;
  padding: 0 6px; margin-left: 6px; color: #222; background: #fff; font-weight: 600; letter-spacing: .02em; }
details.more { margin-top: 4px; font-size: 12.5px; color: var(--muted); }
details.more summary { cursor: pointer; }
details.more .bars { margin-top: 3px; color: var(--ink); }
.big { font-size: 20px; font-weight: 650; font-variant-numeric: tabular-nums; }
.sub { color: var(--muted); }
svg.numberline { display: block; max-width: 100%; height: auto; margin: 6px 0 8px; }
svg.numberline text { font-size: 12px; fill: var(--muted); }
.kv { border-collapse: collapse; font-size: 12.5px; margin-top: 6px; }
.kv td { padding: 1px 12px 1px 0; vertical-align: top; }
.kv td:first-child { color: var(--muted); }
footer { margin-top: 8px; color: var(--muted); font-size: 12px; border-top: 1px solid var(--line); padding-top: 8px; }
.noscript { color: #a40000; }
"""

JS = r"""
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("viewer-data").textContent);
  var video = document.getElementById("video");
  var fps = D.video.fps, F = D.video.n_frames, T = D.video.duration, times = D.times;
  var W = 500, H = 150, M = {l: 42, r: 12, t: 8, b: 22}, PW = W - M.l - M.r, PH = H - M.t - M.b;
  var step = times.length > 1 ? times[1] - times[0] : 1 / fps;
  function xOf(t) { return M.l + PW * t / T; }
  function yOf(p) { return M.t + PH * (1 - p); }
  function esc(s) {
    return String(s).replace(/[&<>"']/g, function (c) {
      return {"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;"}[c];
    });
  }
  function fmtP(p) {
    if (p === null || p === undefined) return "–";
    if (p < 0.001) return "<.001";
    if (p > 0.999) return ">.999";
    return p.toFixed(3).replace(/^0/, "");
  }
  function fmtF(x, d) { return (x < 0 ? "−" : "") + Math.abs(x).toFixed(d === undefined ? 1 : d); }
  function signed(x) { return (x > 0 ? "+" : "") + fmtF(x); }
  function truthBadge() { return '<span class="truth" title="ground truth, from the stimulus file">truth</span>'; }
  // the world time the video shows: frame f (at currentTime f / fps) is the world at (f + 1) / fps
  function worldTime(ct) { return (Math.min(F - 1, Math.max(0, Math.floor(ct * fps + 1e-6))) + 1) / fps; }
  function seekWorld(w) {
    var f = Math.min(F - 1, Math.max(0, Math.round(w * fps) - 1));
    video.currentTime = (f + 0.5) / fps;
    update();
  }
  function stepIndex(w) {  // the last decision step seen by world time w (-1: none yet)
    var lo = 0, hi = times.length - 1, best = -1;
    while (lo <= hi) {
      var mid = (lo + hi) >> 1;
      if (times[mid] <= w + 1e-9) { best = mid; lo = mid + 1; } else hi = mid - 1;
    }
    return best;
  }
  function styleOf(agent, j) { return agent.style[String(j)] || ["#9aa3ad", 0]; }
  function dash(k) { return k ? ' stroke-dasharray="' + ["6 3", "2 2", "8 3 2 3"][(k - 1) % 3] + '"' : ""; }

  // -- header, truth -----------------------------------------------------------------------------------------
  var names = D.agents.map(function (a) { return a.name; });
  var meta = ["method <b>" + esc(D.method_label) + "</b>"], meta2 = ["run folder <b>" + esc(D.run) + "</b>"];
  if (D.model_file) meta.unshift("model file <b>" + esc(D.model_file) + "</b>");
  meta2.push(fmtF(T, 1) + " s at " + fps + " fps, " + times.length + " decision steps");
  if (D.log_evidence !== null && D.log_evidence !== undefined) meta2.push("log evidence " + D.log_evidence.toFixed(2));
  function line(items) { return items.map(function (x) { return '<span class="nw">' + x + "</span>"; }).join(" · "); }
  document.getElementById("meta").innerHTML = line(meta) + "<br>" + line(meta2);
  var truth = D.truth;
  if (truth) {
    var rows = [];
    names.forEach(function (n, k) {
      var bits = [];
      if (truth.goal_labels) bits.push(esc(truth.goal_labels[k]));
      if (truth.strengths) bits.push("force " + truth.strengths[k]);
      if (bits.length) rows.push("<tr><td>" + agentDot(D.agents[k]) + " " + esc(n) + "</td><td>" + bits.join(", ") +
                                 "</td></tr>");
    });
    if (truth.relationship) rows.push("<tr><td>relationship</td><td>" + esc(truth.relationship) + "</td></tr>");
    var box = document.getElementById("truth");
    box.innerHTML = "<h2>Truth <span class='sub' style='text-transform:none;letter-spacing:0;font-weight:400'>" +
      "(the stimulus's ground truth; not seen by the inference)</span></h2><table>" + rows.join("") + "</table>";
    box.hidden = false;
  }
  function agentDot(a) { return '<span class="dot" style="background:' + a.colour + '"></span>'; }

  // -- timelines ---------------------------------------------------------------------------------------------
  function ticks(end) {
    var s = end <= 2 ? 0.2 : end <= 5 ? 0.5 : end <= 12 ? 1 : end <= 30 ? 5 : 10, out = [];
    for (var t = 0; t <= end + 1e-9; t += s) out.push(Math.round(t * 1000) / 1000);
    return out;
  }
  function pathOf(series) {  // the filtered posterior at the end of each decision step, joined
    return series.map(function (p, i) {
      return (i ? "L" : "M") + xOf(times[i]).toFixed(1) + " " + yOf(p).toFixed(1);
    }).join("");
  }
  function pointsOf(series, colour) {  // few steps: each one marked
    if (times.length > 30) return "";
    return series.map(function (p, i) {
      return '<circle r="2" cx="' + xOf(times[i]).toFixed(1) + '" cy="' + yOf(p).toFixed(1) + '" fill="' + colour +
             '"/>';
    }).join("");
  }
  var charts = [];
  var host = document.getElementById("charts");
  D.agents.forEach(function (a, k) {
    var s = [];
    s.push('<svg class="chart" viewBox="0 0 ' + W + " " + H + '" tabindex="0" role="slider" ' +
           'aria-label="' + esc(a.name) + ': goal posterior over time; click, drag or use the arrow keys to seek" ' +
           'aria-valuemin="0" aria-valuemax="' + T + '" data-left="' + M.l + '" data-right="' + (M.l + PW) +
           '" data-duration="' + T + '">');
    [0, 0.25, 0.5, 0.75, 1].forEach(function (p) {
      s.push('<line class="grid" x1="' + M.l + '" x2="' + (M.l + PW) + '" y1="' + yOf(p) + '" y2="' + yOf(p) + '"/>');
      if (p === 0 || p === 0.5 || p === 1)
        s.push('<text x="' + (M.l - 5) + '" y="' + (yOf(p) + 3.5) + '" text-anchor="end">' +
               (p === 0.5 ? ".5" : p) + "</text>");
    });
    ticks(T).forEach(function (t) {
      s.push('<line class="axis" x1="' + xOf(t) + '" x2="' + xOf(t) + '" y1="' + (M.t + PH) + '" y2="' +
             (M.t + PH + 4) + '"/><text x="' + xOf(t) + '" y="' + (H - 6) + '" text-anchor="middle">' + t +
             "</text>");
    });
    s.push('<line class="axis" x1="' + M.l + '" x2="' + (M.l + PW) + '" y1="' + (M.t + PH) + '" y2="' + (M.t + PH) +
           '"/>');
    var rest = a.labels.map(function (_, j) { return j; }).filter(function (j) { return a.drawn.indexOf(j) < 0; });
    var others = a.timeline.map(function (row) { return rest.reduce(function (t, j) { return t + row[j]; }, 0); });
    if (rest.length)
      s.push('<path class="line others" d="' + pathOf(others) + '" stroke="#9aa3ad" stroke-dasharray="2 2"><title>' +
             "the other labels, summed</title></path>");
    a.drawn.slice().reverse().forEach(function (j) {  // the most probable drawn last, on top
      var st = styleOf(a, j), series = a.timeline.map(function (row) { return row[j]; });
      s.push('<path class="line" d="' + pathOf(series) + '" stroke="' + st[0] + '"' + dash(st[1]) + "><title>" +
             esc(a.labels[j]) + "</title></path>" + pointsOf(series, st[0]));
    });
    s.push('<line class="cursor" x1="' + M.l + '" x2="' + M.l + '" y1="' + M.t + '" y2="' + (M.t + PH) + '"/>');
    a.drawn.forEach(function (j) {
      s.push('<circle class="mark" data-j="' + j + '" r="3.5" cx="-10" cy="-10" fill="' + styleOf(a, j)[0] +
             '" stroke="#fff" stroke-width="1.2"/>');
    });
    s.push("</svg>");
    var legend = a.drawn.map(function (j) {
      var st = styleOf(a, j);
      return '<span class="key"><svg width="20" height="10" aria-hidden="true"><line x1="1" x2="19" y1="5" y2="5" ' +
             'stroke="' + st[0] + '" stroke-width="2.5"' + dash(st[1]) + '/></svg>' + esc(a.labels[j]) +
             ' <span class="val" data-j="' + j + '">–</span></span>';
    });
    if (rest.length)
      legend.push('<span class="key others" title="' + esc(rest.map(function (j) { return a.labels[j]; }).join(", ")) +
                  '"><svg width="20" height="10" aria-hidden="true"><line x1="1" x2="19" y1="5" y2="5" ' +
                  'stroke="#9aa3ad" stroke-width="2.5" stroke-dasharray="2 2"/></svg>' + rest.length + " other" +
                  (rest.length > 1 ? "s" : "") + " (never above " + Math.round(100 * D.draw_threshold) + " %), summed" +
                  ' <span class="val" data-others="1">–</span></span>');
    var block = document.createElement("div");
    block.className = "chart-block";
    block.innerHTML = '<div class="chart-title">' + agentDot(a) + esc(a.name) +
      " <small>P(goal label | the motion so far), time in s</small></div>" + s.join("") +
      '<div class="legend">' + legend.join("") + "</div>";
    host.appendChild(block);
    var svg = block.querySelector("svg.chart");
    charts.push({agent: a, svg: svg, cursor: svg.querySelector(".cursor"), others: others,
                 marks: Array.prototype.slice.call(svg.querySelectorAll(".mark")),
                 vals: Array.prototype.slice.call(block.querySelectorAll(".legend .val"))});
    var dragging = false;
    function seekAt(e) {
      var r = svg.getBoundingClientRect(), vx = (e.clientX - r.left) * W / r.width;
      seekWorld(Math.min(T, Math.max(0, (vx - M.l) / PW * T)));
    }
    svg.addEventListener("pointerdown", function (e) {
      dragging = true;
      svg.setPointerCapture(e.pointerId);
      seekAt(e);
      e.preventDefault();
      svg.focus();
    });
    svg.addEventListener("pointermove", function (e) { if (dragging) seekAt(e); });
    svg.addEventListener("pointerup", function () { dragging = false; });
    svg.addEventListener("pointercancel", function () { dragging = false; });
    svg.addEventListener("keydown", function (e) {
      var w = worldTime(video.currentTime);
      if (e.key === "ArrowLeft") seekWorld(w - step);
      else if (e.key === "ArrowRight") seekWorld(w + step);
      else if (e.key === "Home") seekWorld(0);
      else if (e.key === "End") seekWorld(T);
      else if (e.key === " ") togglePlay();
      else return;
      e.preventDefault();
    });
  });

  function update() {
    var w = worldTime(video.currentTime), x = xOf(w).toFixed(2), i = stepIndex(w);
    charts.forEach(function (c) {
      c.cursor.setAttribute("x1", x);
      c.cursor.setAttribute("x2", x);
      c.marks.forEach(function (m) {
        var j = +m.getAttribute("data-j");
        m.setAttribute("cx", i < 0 ? -10 : xOf(times[i]).toFixed(2));  // the reading: the last step seen
        m.setAttribute("cy", i < 0 ? -10 : yOf(c.agent.timeline[i][j]).toFixed(2));
      });
      c.vals.forEach(function (v) {
        v.textContent = i < 0 ? "–" : fmtP(v.hasAttribute("data-others") ? c.others[i] :
                                           c.agent.timeline[i][+v.getAttribute("data-j")]);
      });
      c.svg.setAttribute("aria-valuenow", w.toFixed(2));
      c.svg.setAttribute("aria-valuetext", w.toFixed(2) + " s");
    });
    document.getElementById("readout").textContent = "t = " + w.toFixed(2) + " s · " +
      (i < 0 ? "before the first decision step" : "after step " + (i + 1) + " of " + times.length);
    document.getElementById("play").textContent = video.paused || video.ended ? "play" : "pause";
  }
  var raf = 0;
  function loop() { update(); raf = video.paused || video.ended ? 0 : requestAnimationFrame(loop); }
  ["timeupdate", "seeking", "seeked", "loadedmetadata", "pause", "ended"].forEach(function (ev) {
    video.addEventListener(ev, update);
  });
  video.addEventListener("play", function () { if (!raf) raf = requestAnimationFrame(loop); });
  function togglePlay() { if (video.paused || video.ended) video.play(); else video.pause(); }
  document.getElementById("play").addEventListener("click", togglePlay);
  video.addEventListener("click", togglePlay);
  document.getElementById("back").addEventListener("click", function () {
    seekWorld(worldTime(video.currentTime) - step);
  });
  document.getElementById("fwd").addEventListener("click", function () {
    seekWorld(worldTime(video.currentTime) + step);
  });
  document.getElementById("rate").addEventListener("change", function (e) { video.playbackRate = +e.target.value; });

  // -- bars --------------------------------------------------------------------------------------------------
  function barRows(items) {
    return items.map(function (it) {
      return '<div class="bar-label" title="' + esc(it.label) + '">' + esc(it.label) + (it.truth ? truthBadge() : "") +
        '</div><div class="bar-track" role="img" aria-label="' + esc(it.label) + ": " + fmtP(it.p) + '">' +
        '<div class="bar-fill" style="width:' + (100 * Math.min(1, Math.max(0, it.p))).toFixed(2) + "%;background:" +
        it.colour + '"></div></div><div class="bar-val" title="' + it.p.toPrecision(6) + '">' + fmtP(it.p) + "</div>";
    }).join("");
  }
  var goals = document.getElementById("goals"), html = [];
  D.agents.forEach(function (a, k) {
    var items = a.labels.map(function (label, j) {
      return {label: label, p: a.final[j], colour: styleOf(a, j)[0],
              truth: !!(truth && truth.goal_labels && truth.goal_labels[k] === label)};
    }).sort(function (u, v) { return v.p - u.p; });
    var shown = items.filter(function (it, n) { return n < 3 || it.p >= 0.005 || it.truth; });
    var hidden = items.filter(function (it) { return shown.indexOf(it) < 0; });
    var total = hidden.reduce(function (s, it) { return s + it.p; }, 0);
    html.push('<div class="agent-goals" data-agent="' + esc(a.name) + '"><div class="agent-head">' + agentDot(a) +
              esc(a.name) + '</div><div class="bars">' + barRows(shown) + "</div>" +
              (hidden.length ? '<details class="more"><summary>' + hidden.length + " more (together " + fmtP(total) +
               ')</summary><div class="bars">' + barRows(hidden) + "</div></details>" : "") + "</div>");
  });
  goals.innerHTML = html.join("");
  var RCOL = {neutral: "#8a8a8a", friendly: "#009E73", adversarial: "#D55E00"};
  document.getElementById("relationship").innerHTML = '<div class="bars">' + barRows(D.relationship.labels.map(
    function (r, k) {
      return {label: r, p: D.relationship.probs[k], colour: RCOL[r] || "#0072B2",
              truth: !!(truth && truth.relationship === r)};
    })) + "</div>";

  // -- strength ----------------------------------------------------------------------------------------------
  var S = D.strength, a0 = S.pair[0], a1 = S.pair[1], sh = [];
  sh.push('<div><span class="big">E[f<sub>' + esc(a0) + "</sub> − f<sub>" + esc(a1) + "</sub>] = " + signed(S.mean) +
          "</span></div>");
  if (S.interval)
    sh.push('<div class="sub">' + Math.round(100 * S.interval_level) + " % interval [" + fmtF(S.interval[0]) + ", " +
            fmtF(S.interval[1]) + "] (" + esc(S.interval_source) + ")</div>");
  var lo = Math.min(0, S.mean), hi = Math.max(0, S.mean);
  if (S.interval) { lo = Math.min(lo, S.interval[0]); hi = Math.max(hi, S.interval[1]); }
  if (truth && truth.difference !== undefined) {
    lo = Math.min(lo, truth.difference);
    hi = Math.max(hi, truth.difference);
  }
  var pad = Math.max(1, 0.12 * (hi - lo)); lo -= pad; hi += pad;
  var NW = 420, NH = 74, nx = function (v) { return 14 + (NW - 28) * (v - lo) / (hi - lo); };
  function anchor(x) { return x < 60 ? "start" : x > NW - 60 ? "end" : "middle"; }
  var n = ['<svg class="numberline" width="' + NW + '" viewBox="0 0 ' + NW + " " + NH + '" role="img" ' +
           'aria-label="the strength ' +
           'difference: its mean (dot), interval (band), zero and the truth">'];
  n.push('<line x1="14" x2="' + (NW - 14) + '" y1="30" y2="30" stroke="#9aa3ad"/>');
  n.push('<line x1="' + nx(0) + '" x2="' + nx(0) + '" y1="18" y2="42" stroke="#59636e" stroke-dasharray="3 2"/>' +
         '<text x="' + nx(0) + '" y="12" text-anchor="' + anchor(nx(0)) + '">0 (equal)</text>');
  if (S.interval)
    n.push('<line x1="' + nx(S.interval[0]) + '" x2="' + nx(S.interval[1]) + '" y1="30" y2="30" stroke="#0072B2" ' +
           'stroke-width="8" stroke-linecap="round" opacity=".45"/>');
  n.push('<circle cx="' + nx(S.mean) + '" cy="30" r="5.5" fill="#0072B2" stroke="#fff" stroke-width="1.5">' +
         "<title>mean " + signed(S.mean) + "</title></circle>");
  if (truth && truth.difference !== undefined) {
    var tx = nx(truth.difference);
    n.push('<path d="M' + tx + ' 38 l5 8 h-10 z" fill="#fff" stroke="#222" stroke-width="1.3"/>' +
           '<text x="' + tx + '" y="60" text-anchor="' + anchor(tx) + '" style="fill:#222">truth ' +
           signed(truth.difference) + "</text>");
  }
  n.push('<text x="14" y="' + (NH - 2) + '">← ' + esc(a1) + ' stronger</text><text x="' + (NW - 14) + '" y="' +
         (NH - 2) + '" text-anchor="end">' + esc(a0) + " stronger →</text>");
  n.push("</svg>");
  sh.push(n.join(""));
  if (S.comparison && S.comparison.every(function (p) { return p !== null && p !== undefined; })) {
    var words = [esc(a0) + " stronger", "equally strong", esc(a1) + " stronger"], keys = ["stronger", "same", "weaker"];
    sh.push('<div class="bars">' + barRows(keys.map(function (c, k) {
      return {label: words[k], p: S.comparison[k], colour: ["#E69F00", "#8a8a8a", "#56B4E9"][k],
              truth: !!(truth && truth.comparison === c)};
    })) + "</div>");
    if (S.same_tolerance) sh.push('<div class="sub">"equally strong": within ' + Math.round(100 * S.same_tolerance) +
                                  " % of the pair's mean force</div>");
  }
  var per = S.agents.filter(function (x) { return x.mean !== null; }).map(function (x, k) {
    var t = truth && truth.strengths ?
      ' <span class="sub">(truth ' + truth.strengths[names.indexOf(x.name)] + ")</span>" : "";
    return esc(x.name) + " E[f] = " + fmtF(x.mean) + (x.sd !== undefined ? " ± " + fmtF(x.sd) : "") + t;
  });
  if (per.length) sh.push('<div class="sub" style="margin-top:6px">' + per.join(" · ") + "</div>");
  document.getElementById("strength").innerHTML = sh.join("");

  // -- details -----------------------------------------------------------------------------------------------
  function kv(obj) {
    return Object.keys(obj || {}).map(function (k) {
      var v = obj[k];
      return "<tr><td>" + esc(k.replace(/_/g, " ")) + "</td><td>" + esc(typeof v === "object" ? JSON.stringify(v) : v) +
             "</td></tr>";
    }).join("");
  }
  var mh = D.map_hypothesis || {}, dh = [];
  if (mh.goal_labels) dh.push('<table class="kv"><tr><td>MAP hypothesis</td><td>' + names.map(function (nm, k) {
    return esc(nm) + ": " + esc(mh.goal_labels[k]) + (mh.strengths ? ", force " + mh.strengths[k] : "");
  }).join("; ") + (mh.probability !== undefined ? " (p = " + fmtP(mh.probability) + ")" : "") + "</td></tr></table>");
  if (D.observer)
    dh.push('<table class="kv"><tr><td colspan="2"><b>observer</b></td></tr>' + kv(D.observer) + "</table>");
  if (D.budget) dh.push('<table class="kv"><tr><td colspan="2"><b>planner budget</b></td></tr>' + kv(D.budget) +
                        "</table>");
  document.getElementById("details").innerHTML = dh.join("");
  update();
})();
"""


__all__ = ["DRAW_THRESHOLD", "PALETTE", "SCHEMA", "VIEW_NAME", "write_viewer"]
