"""The stimulus generator: random scenes, minds and relationships → planned episodes → stimulus files.

Each stimulus ``index`` is generated from its own seed ``SeedSequence([seed, index])``, so a stimulus does
not depend on the number of workers or the order they finish in, and an interrupted run resumes by skipping
the files already written (each file is written atomically, so a file that exists is complete).
"""

from __future__ import annotations

import csv
import json
import os
import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from flatland_ppl.agents.episodes import run_episode
from flatland_ppl.agents.goals import AVOID, PAPER_GOAL_TYPES, TOUCH, Goal, check_goal_types, personal_goals
from flatland_ppl.agents.mismatch import Mismatch
from flatland_ppl.agents.mismatch import streams as mismatch_streams
from flatland_ppl.agents.planner.hierarchical import AgentMind, PlannerConfig
from flatland_ppl.agents.planner.mcts import MCTSConfig
from flatland_ppl.agents.planner.potentials import geometry
from flatland_ppl.errors import SettingsError
from flatland_ppl.parallel import imap_progress
from flatland_ppl.physics import DEFAULT_PARAMS, LAYOUTS, Frames, SceneError, make_scene, reset
from flatland_ppl.physics.build import DEFAULT_ENTITIES
from flatland_ppl.physics.files import atomic_open, file_sha256, source_fingerprint
from flatland_ppl.physics.stimulus import Stimulus, StimulusError, load_stimulus, save_stimulus
from flatland_ppl.physics.validation import check_motion
from flatland_ppl.vocabulary import pair_relationship

MAX_OBJECTS = 4
SCENARIOS = ("random", "chase")
CHASE_START_GAP = 1.5  # the least gap between the agents when a chase starts (at most AVOID_GAP: not yet safe)
EXTRA_OBJECTS = (("ball2", "object", "#a0522d"), ("ball3", "object", "#2f6f6f"), ("ball4", "object", "#b8860b"))


def scene_entities(objects: int) -> tuple[tuple[str, str, str], ...]:
    """(name, kind, colour) of the two agents and ``objects`` objects: the paper's three, then more balls."""
    return DEFAULT_ENTITIES + EXTRA_OBJECTS[:objects - 1]


@dataclass(frozen=True)
class GeneratorConfig:
    """What the generator samples. Defaults are the paper's set-up: 2 agents, 1 object, 4 landmarks, 10 s,
    goals of the paper's two types (``flatland_ppl.agents.goals``)."""

    duration: float = 10.0
    objects: int = 1  # 1..MAX_OBJECTS objects: "ball", then "ball2", "ball3", "ball4"
    goal_types: tuple[str, ...] = PAPER_GOAL_TYPES  # the goal types personal goals are drawn from (uniformly over instances)
    # "random": goals, strengths and relationships drawn as below; "chase": one agent (drawn uniformly) approaches
    # the other, which avoids it, both neutral (the goal types must then include approach and avoid)
    scenario: str = "random"
    layouts: tuple[str, ...] = tuple(LAYOUTS)
    agent_radius: tuple[float, float] = (0.8, 1.0)
    object_radius: tuple[float, float] = (0.8, 1.2)
    strength_levels: tuple[float, ...] = (20.0, 30.0, 45.0)
    alpha_levels: tuple[float, ...] = (-1.0, 0.0, 1.0)
    # "one": at most one agent is social: alpha = (a, 0) or (0, a) with a drawn from alpha_levels and the social
    # agent drawn uniformly, so the pair is neutral / friendly / adversarial with P = 1/3 each (for the default
    # levels) and the helped or hindered goal is one the other agent pursues. "independent": every alpha_ij
    # drawn independently from alpha_levels.
    social: str = "one"
    require_reachable: bool = False  # resample goals until reachable (geodesically connected)
    # weight of a social agent's personal goal in Eq. 1 (R_i = w R(s, g_i) + alpha R(s, g_j)): every agent has a
    # personal goal, as the paper's do, and a social one pursues it when helping or hindering makes no progress
    # (w = 1 left most helpers and hinderers indistinguishable from neutral agents: models/gspi_robust.py);
    # 0 makes a purely social agent (the generator before 0.2)
    social_own_weight: float = 0.25
    simulations: int = 100
    depth: int = 6
    mismatch: Mismatch = Mismatch()  # how the agents, the physics and the recording depart from the observer's

    def __post_init__(self):
        if isinstance(self.mismatch, dict):  # as read back from generator.json or a ground truth
            object.__setattr__(self, "mismatch", Mismatch(**self.mismatch))
        unknown = [n for n in self.layouts if n not in LAYOUTS]
        if unknown:
            raise SettingsError(f"generator: unknown layout(s) {', '.join(unknown)}")
        if not (isinstance(self.objects, int) and 1 <= self.objects <= MAX_OBJECTS):
            raise SettingsError(f"generator: objects must be 1..{MAX_OBJECTS}, got {self.objects!r}")
        object.__setattr__(self, "goal_types", check_goal_types(self.goal_types, "generator: goal types"))
        if self.scenario not in SCENARIOS:
            raise SettingsError(f"generator: scenario must be one of {', '.join(SCENARIOS)}, got {self.scenario!r}")
        if self.scenario == "chase" and not {"approach", "avoid"} <= set(self.goal_types):
            raise SettingsError("generator: the chase scenario needs the goal types approach and avoid "
                                "(--goal-types on,approach,avoid)")
        if self.social not in ("one", "independent"):
            raise SettingsError(f"generator: social must be 'one' or 'independent', got {self.social!r}")
        if self.duration <= 0 or not self.strength_levels or not self.alpha_levels or not self.layouts:
            raise SettingsError("generator: duration must be > 0 and the level lists non-empty")

    def planner(self) -> PlannerConfig:
        return PlannerConfig(mcts=MCTSConfig(simulations=self.simulations, depth=self.depth))

    @property
    def n_decisions(self) -> int:
        return max(1, round(self.duration / DEFAULT_PARAMS.decision_seconds))


def goal_reachable(scene, actor: int, goal: Goal, positions) -> bool:
    """Whether the wall-aware distances the goal needs are finite (the rooms are connected)."""
    geo = geometry(scene)
    dmap = geo.dmap

    def connected(p, q_field):
        return dmap.connected(float(dmap.sample(q_field, [p])[0]))

    if goal.kind == AVOID:
        return True
    if goal.kind == "on":
        lm_field = dmap.field_to_box(scene.landmarks[goal.landmark].lower, scene.landmarks[goal.landmark].upper)
        ok = connected(positions[goal.entity], lm_field)
        if goal.entity != actor:
            ok &= connected(positions[actor], dmap.field_to_point(positions[goal.entity]))
        return bool(ok)
    ok = connected(positions[goal.entity], dmap.field_to_point(positions[goal.target]))
    if goal.entity != actor:
        ok &= connected(positions[actor], dmap.field_to_point(positions[goal.entity]))
    return bool(ok)


def sample_setup(rng: np.random.Generator, config: GeneratorConfig):
    """(scene, minds) for one stimulus."""
    for _ in range(1000):
        layout = str(rng.choice(config.layouts))
        radii = [rng.uniform(*config.agent_radius), rng.uniform(*config.agent_radius),
                 *(rng.uniform(*config.object_radius) for _ in range(config.objects))]
        positions = [tuple(rng.uniform(r + 0.3, 20.0 - r - 0.3, size=2)) for r in radii]
        try:
            scene = make_scene(layout, positions, radii, entities=scene_entities(config.objects))
        except SceneError:
            continue
        agents = scene.agent_indices
        if config.scenario == "chase":
            chaser = int(rng.integers(2))
            goals = [Goal(TOUCH, agents[chaser], target=agents[1 - chaser]),
                     Goal(AVOID, agents[1 - chaser], target=agents[chaser])]
            goals = goals if chaser == 0 else goals[::-1]
        else:
            goals = [_draw(rng, personal_goals(scene, a, config.goal_types)) for a in agents]
        pos = np.array(positions)
        if any(g.achieved(scene, pos) for g in goals):
            continue
        if config.scenario == "chase" and np.linalg.norm(pos[0] - pos[1]) - radii[0] - radii[1] < CHASE_START_GAP:
            continue  # a chase starts apart, within the avoider's distance
        if config.require_reachable and not all(goal_reachable(scene, a, g, pos) for a, g in zip(agents, goals)):
            continue
        strengths = [float(rng.choice(config.strength_levels)) for _ in agents]
        m = len(agents)
        if config.scenario == "chase":
            alphas = [[0.0] * m for _ in range(m)]
        elif config.social == "independent":
            alphas = [[0.0 if i == j else float(rng.choice(config.alpha_levels)) for j in range(m)] for i in range(m)]
        else:
            level, who = float(rng.choice(config.alpha_levels)), int(rng.integers(m))
            alphas = [[level if (i == who and j != i) else 0.0 for j in range(m)] for i in range(m)]
        minds = tuple(AgentMind(g, f, tuple(a), own_weight=config.social_own_weight if any(a) else 1.0)
                      for g, f, a in zip(goals, strengths, alphas))
        return scene, minds
    raise SettingsError("could not sample a valid scene in 1000 tries")


def _draw(rng: np.random.Generator, options):
    return options[int(rng.integers(len(options)))]


MAX_EPISODE_DRAWS = 20  # draws of a mismatched episode before its stimulus is refused (make_stimulus)


def stimulus_seed(seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, index]))


def generate_one(index: int, seed: int, config: GeneratorConfig) -> Stimulus:
    """Stimulus ``index`` of the run with ``seed``; pure in its arguments."""
    rng = stimulus_seed(seed, index)
    scene, minds = sample_setup(rng, config)
    return make_stimulus(scene, minds, rng, config, seed=seed, index=index)


def make_stimulus(scene, minds, rng: np.random.Generator, config: GeneratorConfig, *, seed: int, index: int,
                  name: str | None = None, perturb=None) -> Stimulus:
    """Run planning agents with ``minds`` in ``scene`` and package the episode with its ground truth.

    With a ``config.mismatch`` the agents act in their own world (``flatland_ppl.agents.mismatch``) and the
    file keeps the nominal scene and physics; the ground truth records the mismatch and its draws. An episode whose
    recording the nominal scene does not allow (a body deeper in a wall than a recording may show) is drawn again,
    at most ``MAX_EPISODE_DRAWS`` times (``flatland_ppl.agents.mismatch``).
    ``perturb`` is ``run_episode``'s process noise at every decision boundary (simulation-based calibration)."""
    mismatch = config.mismatch
    planner = config.planner()
    tau, lapse = mismatch.planner_temperatures(planner.action_temperature, planner.lapse)
    refused: list[str] = []
    if not mismatch.any:
        episode = run_episode(scene, minds, rng, n_decisions=config.n_decisions, config=planner, perturb=perturb)
        frames, mass_scales, world_params = episode.frames, np.ones(len(scene.entities)), DEFAULT_PARAMS
    else:
        start = Frames(*(np.asarray(field)[None] for field in reset(scene)))
        for redraw in range(MAX_EPISODE_DRAWS):
            draws = mismatch_streams(seed, index, redraw)
            world_scene, world_params, mass_scales = mismatch.world(scene, DEFAULT_PARAMS, draws["world"])
            world_minds = tuple(replace(m, strength=m.strength * mismatch.force_scale) for m in minds)
            episode = run_episode(world_scene, world_minds, rng if redraw == 0 else draws["episode"],
                                  n_decisions=config.n_decisions,
                                  config=replace(planner, action_temperature=tau, lapse=lapse), params=world_params,
                                  perturb=perturb)
            frames = mismatch.record(episode.frames, scene, start, draws["recording"])
            try:  # what the file may hold of the nominal scene (a body pushed 3 times harder can sink into a wall)
                check_motion(f"stimulus {index}", scene, frames.positions, frames.velocities, frames.attached,
                             StimulusError)
                break
            except StimulusError as exc:
                refused.append(str(exc))
        else:
            raise SettingsError(f"stimulus {index} of seed {seed}: none of {MAX_EPISODE_DRAWS} episodes in this "
                                f"mismatched world is a recording the nominal scene allows (the last: "
                                f"{refused[-1]}); use a smaller force scale or mass spread")
    record = {**mismatch.to_dict(), "agents_action_temperature": tau, "agents_lapse": lapse,
              "mass_scales": [float(x) for x in mass_scales], "world_damping": world_params.damping,
              "world_friction": world_params.friction}
    if refused:
        record["episode_redraws"] = len(refused)  # episodes drawn again (absent when none was: older files' form)
    truth = ground_truth(scene, minds, seed=seed,
                         generator={"index": index, "config": _jsonable(asdict(config)),
                                    "own_weight": [m.own_weight for m in minds]},
                         outcomes={"success_frame": [int(x) for x in episode.success_frame],
                                   "objective_labels": [list(x) for x in episode.objective_labels],
                                   "chosen_objective": episode.chosen_objectives.tolist(),
                                   "subgoals": [list(s) for s in episode.subgoals]})
    truth["generator"]["world"] = record  # what the world and its recording were (the file keeps the nominal physics)
    return Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=frames, actions=episode.actions,
                    ground_truth=truth, metadata={"name": name or f"stim_{index:05d}", "created_by": "flatland generate"})


def ground_truth(scene, minds, *, seed: int | None, generator: dict, outcomes: dict) -> dict:
    """A stimulus's ground truth from the minds that made it: strengths, goals, alphas, the relationship, each
    agent's 12-way goal label (``outcomes["goal_labels"]``, before the other ``outcomes``) and ``generator``."""
    agents = scene.agent_indices
    return {
        "strengths": [m.strength for m in minds],
        "goals": [m.goal.to_dict(scene) for m in minds],
        "alpha": [list(m.alpha) for m in minds],
        "seed": None if seed is None else int(seed),
        "relationship": pair_relationship(minds[0].alpha[1], minds[1].alpha[0]) if len(minds) == 2 else "n/a",
        "generator": generator,
        "outcomes": {"goal_labels": [goal_label(scene, a, m) for a, m in zip(agents, minds)], **outcomes},
    }


def demo_stimulus(*, duration: float = 10.0, simulations: int = 100) -> Stimulus:
    """The embedded default: in the default scene orange brings the ball to blue; purple, stronger, hinders it."""
    from flatland_ppl.physics import default_scene

    scene = default_scene()
    minds = (AgentMind(Goal("on", 2, landmark=2), 20.0, (0.0, 0.0)),
             AgentMind(Goal("on", 1, landmark=1), 45.0, (-1.0, 0.0), own_weight=0.0))
    config = GeneratorConfig(duration=duration, simulations=simulations)
    return make_stimulus(scene, minds, stimulus_seed(0, 0), config, seed=0, index=0, name="demo")


def goal_label(scene, agent: int, mind: AgentMind) -> str:
    """The paper's 12-way label: "help"/"hinder" for a social agent, else its personal goal."""
    social = [a for a in mind.alpha if a != 0]
    if social:
        return "help" if social[0] > 0 else "hinder"
    return mind.goal.label(scene, agent)


def _jsonable(obj):
    return json.loads(json.dumps(obj))


MISMATCH_COLUMNS = ("agents_action_temperature", "agents_lapse", "mass_spread", "drag_scale", "friction_scale",
                    "force_scale", "position_noise", "timing_jitter")
MANIFEST_COLUMNS = ("file", "sha256", "index", "layout", "goal_0", "goal_1", "strength_0", "strength_1", "alpha_01", "alpha_10",
                    "relationship", "success_frame_0", "success_frame_1") + MISMATCH_COLUMNS


def manifest_row(path: Path, stim: Stimulus) -> dict:
    t = stim.ground_truth
    o = t["outcomes"]
    return {"file": path.name, "sha256": file_sha256(path), "index": t["generator"]["index"],
            "layout": stim.scene.layout,
            "goal_0": o["goal_labels"][0], "goal_1": o["goal_labels"][1],
            "strength_0": t["strengths"][0], "strength_1": t["strengths"][1],
            "alpha_01": t["alpha"][0][1], "alpha_10": t["alpha"][1][0], "relationship": t["relationship"],
            "success_frame_0": o["success_frame"][0], "success_frame_1": o["success_frame"][1],
            **{k: t["generator"].get("world", {}).get(k, "") for k in MISMATCH_COLUMNS}}


CHECKSUMS = "stimuli.sha256"  # one "<sha256>  <file>" line per stimulus as it is written (sha256sum -c reads it)


def _worker(job):
    index, seed, config, out = job
    path = Path(out) / f"stim_{index:05d}.npz"
    stim = generate_one(index, seed, config)
    save_stimulus(path, stim)
    return index, file_sha256(path)


def read_checksums(out: Path) -> dict[str, str]:
    """{file name: SHA-256} recorded in ``out/stimuli.sha256`` (the last line of a file wins; a torn last line
    of an interrupted run, or any line that is not ``<64 hex digits>  <name>``, is ignored)."""
    path = Path(out) / CHECKSUMS
    if not path.exists():
        return {}
    record = {}
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        digest, _, name = line.partition("  ")
        if len(digest) == 64 and all(c in "0123456789abcdef" for c in digest) and name.startswith("stim_"):
            record[name] = digest
    return record


def _record_checksum(out: Path, name: str, digest: str) -> None:
    with open(Path(out) / CHECKSUMS, "a", encoding="utf-8") as fh:
        fh.write(f"{digest}  {name}\n")
        fh.flush()
        os.fsync(fh.fileno())


def _complete(path: Path, index: int | None = None, seed: int | None = None,
              checksums: dict[str, str] | None = None) -> bool:
    """Whether ``path`` holds stimulus ``index`` of the run ``seed``: a valid file whose ground truth says so
    and, when the folder recorded one, whose SHA-256 is the one written (a stimulus copied over another, or
    edited, is not complete, and is generated again)."""
    if not path.exists():
        return False
    if checksums and path.name in checksums and file_sha256(path) != checksums[path.name]:
        print(f"{path}: its SHA-256 differs from the one recorded in {CHECKSUMS} when it was written; "
              "generating it again", file=sys.stderr)
        return False
    try:
        stim = load_stimulus(path)
    except StimulusError:
        return False
    if index is None:
        return True
    truth = stim.ground_truth or {}
    return truth.get("seed") == seed and (truth.get("generator") or {}).get("index") == index


def generate(out: Path, *, n: int, seed: int, config: GeneratorConfig = GeneratorConfig(), workers: int | None = None,
             progress: bool = True) -> Path:
    """Write ``n`` stimuli and ``manifest.csv`` into ``out``; resumes where a previous run stopped.

    ``out/generator.json`` records the seed, the settings and the fingerprint of the generator's code
    (``GENERATOR_CODE``); a folder of other settings, or of another version of the code,
    is refused rather than mixed (a complete folder from before the code was recorded is accepted as it is)."""

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = out / "generator.json"
    wanted = {"seed": seed, "config": _jsonable(asdict(config)), "code": source_fingerprint(GENERATOR_CODE)}
    previous = None
    if settings.exists():
        try:
            previous = _renamed_settings(json.loads(settings.read_text()))
        except (OSError, ValueError, RecursionError) as err:
            raise SettingsError(f"{settings}: cannot be read ({str(err)[:200]}); delete it to start the folder "
                                "again") from None
        if not isinstance(previous, dict):
            raise SettingsError(f"{out} holds stimuli generated with other settings ({settings}); use another --out")
        if {k: v for k, v in previous.items() if k != "code"} != {k: v for k, v in wanted.items() if k != "code"}:
            raise SettingsError(f"{out} holds stimuli generated with other settings ({settings}); use another --out")
    else:
        with atomic_open(settings, "w", encoding="utf-8") as fh:
            json.dump(wanted, fh, indent=1)
    checksums = read_checksums(out)
    todo = [i for i in range(n) if not _complete(out / f"stim_{i:05d}.npz", i, seed, checksums)]
    if previous is not None and previous.get("code") != wanted["code"] and (todo or "code" in previous):
        made_by = f"code {previous['code']}" if "code" in previous else "a version from before the code was recorded"
        raise SettingsError(f"{out} holds stimuli generated by another version of the generator ({made_by}, this is "
                            f"code {wanted['code']}; see {settings}); use another --out")
    for i in range(n):  # a folder of an earlier version, or a file written before its line: record it now
        name = f"stim_{i:05d}.npz"
        if i not in todo and name not in checksums:
            _record_checksum(out, name, file_sha256(out / name))
    jobs = [(i, seed, config, str(out)) for i in todo]
    for index, digest in imap_progress(_worker, jobs, workers=workers, desc="generate", unit="stim",
                                       progress=progress, total=n, initial=n - len(todo)):
        _record_checksum(out, f"stim_{index:05d}.npz", digest)
    return write_manifest(out, n)


# what a generated stimulus depends on: the physics, the agents (planner, goals, mismatches) and the settings
GENERATOR_CODE = ("physics", "agents", "settings.py")
_RENAMED = {"n_simulations": "simulations", "max_depth": "depth"}  # the names of GeneratorConfig before 0.2


def _renamed_settings(previous):
    """generator.json as this version names its fields (folders written by earlier versions keep resuming)."""
    config = previous.get("config") if isinstance(previous, dict) else None
    if isinstance(config, dict):
        config = {_RENAMED.get(k, k): v for k, v in config.items()}
        config.setdefault("mismatch", Mismatch().to_dict())  # before mismatches existed
        config.setdefault("objects", 1)  # before scenes with more objects
        config.setdefault("goal_types", list(PAPER_GOAL_TYPES))
        config.setdefault("scenario", "random")
        previous = {**previous, "config": config}
    return previous


def write_manifest(out: Path, n: int) -> Path:
    rows = [manifest_row(out / f"stim_{i:05d}.npz", load_stimulus(out / f"stim_{i:05d}.npz")) for i in range(n)]
    path = out / "manifest.csv"
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=MANIFEST_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)
    return path
