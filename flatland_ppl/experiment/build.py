"""``flatland experiment build``: a static jsPsych 8 site of the paper's experiment, from stimuli.

The site (``SITE/``) runs in any browser from any static host, and with ``flatland experiment serve`` it also
stores every trial in a database. Its procedure is the paper's (Shu et al., CogSci 2020, "The experiment"):
consent; instructions with an example clip; three comprehension quizzes (goals, relationship, strength) with a
loop back to the instructions until all three are answered correctly; practice stimuli (not analysed); then
each subject's test stimuli, each a video rendered for people (no name labels, colour-blind-safe colours, the
two agents told apart by colour and the object grey) followed by the report: each agent's goals (one or two of
the 12 labels), the relationship, which agent is stronger, and optionally a probability rating of every goal and
a free-text explanation. Attention checks sit between test trials; a completion code ends the session.

What is written::

    SITE/index.html, experiment.js, style.css    the experiment (experiment.js is the same for every study)
    SITE/config.js                               this study: texts, stimuli, lists, options (window.FLATLAND)
    SITE/lib/                                    jsPsych 8 and its plugins, from npm (package-lock.json pins them)
    SITE/videos/NAME.mp4                         one H.264 video per stimulus
    SITE/study.json                              the build record: options, seed, lists, stimuli and sha256s

jsPsych comes from ``flatland_ppl/experiment/web/node_modules`` (``npm ci`` there; ``make setup`` does it).
"""

from __future__ import annotations

import hashlib
import html
import json
import random
import shutil
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from flatland_ppl.errors import UsageError
from flatland_ppl.experiment.design import balanced_lists
from flatland_ppl.physics.files import atomic_open, file_sha256
from flatland_ppl.vocabulary import GENERIC_LABELS, LANDMARK_ORDER, RELATIONS

WEB = Path(__file__).with_name("web")
FORMAT = "flatland-experiment"
VERSION = 1
#: jsPsych's packages and the global each plugin's browser build defines (checked against package-lock.json).
PACKAGES = {
    "jspsych": "jsPsych",
    "@jspsych/plugin-html-button-response": "jsPsychHtmlButtonResponse",
    "@jspsych/plugin-instructions": "jsPsychInstructions",
    "@jspsych/plugin-survey-multi-choice": "jsPsychSurveyMultiChoice",
    "@jspsych/plugin-video-button-response": "jsPsychVideoButtonResponse",
    "@jspsych/plugin-survey-html-form": "jsPsychSurveyHtmlForm",
    "@jspsych/plugin-preload": "jsPsychPreload",
}
DEFAULT_CONSENT = """<h2>Consent to take part</h2>
<p>You are invited to take part in a study of how people understand short animations. You will watch short
silent videos of moving circles and answer questions about them. It takes about 12 minutes.</p>
<p>Taking part is voluntary; you may stop at any time by closing this page. Your answers are stored without your
name, together with an anonymous participant code, the time you spent, and your browser's name.</p>
<p>By clicking "I agree" you confirm that you are at least 18 years old and agree to take part.</p>"""


@dataclass(frozen=True)
class BuildOptions:
    """The study's options (recorded in study.json and config.js)."""

    per_subject: int = 6  # test stimuli per subject (the paper: 6)
    practice: int = 2  # practice stimuli (the paper: 2), taken from the stimuli unless given separately
    attention_checks: int = 1  # instructed-response checks between test trials
    max_goals: int = 2  # goals a subject may report per agent (the paper: one or two)
    ratings: bool = False  # also rate every goal's probability (0-100) per agent
    explanation: bool = False  # also explain each answer in free text
    seed: int = 0  # the deal of stimuli into lists and the choice of practice stimuli
    size: int = 480  # video width in pixels
    title: str = "Flatland"


def resolve_stimuli(sources: Sequence[Path]) -> list[Path]:
    """Stimulus files from folders (their ``*.npz``), list files (``.txt``: one path per line, relative to the
    list's folder; ``#`` comments) and ``.npz`` files, in order, each once."""
    out: list[Path] = []
    for source in sources:
        source = Path(source)
        if source.is_dir():
            found = sorted(source.glob("*.npz"))
            if not found:
                raise UsageError(f"{source}: no stimulus files (*.npz) in this folder")
            out.extend(found)
        elif source.suffix == ".txt" and source.is_file():
            lines = [line.split("#", 1)[0].strip() for line in source.read_text(encoding="utf-8").splitlines()]
            for number, line in enumerate(lines, start=1):
                if line:
                    path = (source.parent / line) if not Path(line).is_absolute() else Path(line)
                    if not path.is_file():
                        raise UsageError(f"{source}:{number}: {line}: no such stimulus file")
                    out.append(path)
        elif source.suffix == ".npz" and source.is_file():
            out.append(source)
        elif not source.exists():
            raise UsageError(f"{source}: no such file or folder")
        else:
            raise UsageError(f"{source}: not a stimulus (.npz), a list of stimuli (.txt) or a folder of stimuli")
    stems: dict[str, Path] = {}
    unique = []
    for path in out:
        if path.stem in stems and stems[path.stem].resolve() != path.resolve():
            raise UsageError(f"two stimuli are both named {path.stem!r} ({stems[path.stem]} and {path}); the "
                             f"experiment names stimuli by file stem, as the response CSV does")
        if path.stem not in stems:
            stems[path.stem] = path
            unique.append(path)
    if not unique:
        raise UsageError("no stimuli given")
    return unique


def _check_scene(path: Path, stim) -> None:
    kinds = [e.kind for e in stim.scene.entities]
    if kinds.count("agent") != 2 or kinds.count("object") != 1:
        raise UsageError(f"{path}: the experiment's questions are for 2 agents and 1 object (the paper's 12 goal "
                         f"labels), this scene has {kinds.count('agent')} agents and {kinds.count('object')} objects")
    names = [lm.name for lm in stim.scene.landmarks]
    if sorted(names) != sorted(LANDMARK_ORDER):
        raise UsageError(f"{path}: the goal labels name the landmarks {', '.join(LANDMARK_ORDER)}; this scene has "
                         f"{', '.join(names) or 'none'}")


def installed_packages(web: Path | None = None) -> dict[str, str]:
    """The versions of jsPsych's packages in ``web/node_modules``, checked against ``web/package-lock.json``."""
    web = WEB if web is None else web
    lock_path = web / "package-lock.json"
    lock = json.loads(lock_path.read_text(encoding="utf-8"))["packages"]
    versions = {}
    for name in PACKAGES:
        pinned = lock.get(f"node_modules/{name}", {}).get("version")
        manifest = web / "node_modules" / name / "package.json"
        if not manifest.is_file():
            raise UsageError(f"jsPsych is not installed ({name} is missing): run 'npm ci --prefix {web}' (make setup "
                             f"does it)")
        found = json.loads(manifest.read_text(encoding="utf-8"))["version"]
        if found != pinned:
            raise UsageError(f"{name} {found} is installed but package-lock.json pins {pinned}: run 'npm ci --prefix "
                             f"{web}'")
        versions[name] = found
    return versions


def _copy_libraries(site: Path) -> dict[str, str]:
    web = WEB
    versions = installed_packages(web)
    lib = site / "lib"
    lib.mkdir(parents=True, exist_ok=True)
    for name in PACKAGES:
        short = name.rsplit("/", 1)[-1]
        shutil.copyfile(web / "node_modules" / name / "dist" / "index.browser.min.js", lib / f"{short}.js")
    shutil.copyfile(web / "node_modules" / "jspsych" / "css" / "jspsych.css", lib / "jspsych.css")
    return versions


def _people_palette() -> dict:
    """The videos' colours for the page (swatches beside the questions), as JSON."""
    from flatland_ppl.physics.render import landmark_tint, people_palette

    palette = people_palette()  # the landmarks as the video draws them: their pastel tint
    return {"landmarks": {name: landmark_tint(c) for name, c in palette.landmarks.items()}, "object": palette.object,
            "agents": [{"hex": colour, "name": name} for colour, name in palette.agents]}


def _render(stim, path: Path, size: int) -> None:
    from flatland_ppl.physics.render import render_frames, write_video

    images = render_frames(stim.scene, stim.frames, fps=stim.fps, size=size, time_bar=False, labels=False,
                           palette="colour-blind")
    write_video(path, images, fps=stim.fps)


def _sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def goal_choices(palette: dict) -> list[dict]:
    """The 12 goal labels as the subject reads them, per agent slot: ``[{"label", "text"}]`` for the other agent
    named by its colour. The CSV keeps the generic labels (``GENERIC_LABELS``)."""
    out = []
    for slot in range(2):
        other = palette["agents"][1 - slot]["name"]
        texts = []
        for label in GENERIC_LABELS:
            if label.startswith("self → "):
                texts.append(f"get itself to the {label.split(' → ')[1]} corner")
            elif label.startswith("ball → "):
                texts.append(f"get the ball to the {label.split(' → ')[1]} corner")
            else:
                texts.append({"approach other": f"approach the {other} agent", "approach ball": "approach the ball",
                              "help": f"help the {other} agent", "hinder": f"hinder the {other} agent"}[label])
        out.append([{"label": label, "text": text} for label, text in zip(GENERIC_LABELS, texts)])
    return out


def build_site(sources: Sequence[Path], site: Path, options: BuildOptions = BuildOptions(), *,
               practice_sources: Sequence[Path] | None = None, consent: Path | None = None,
               progress: bool = True) -> dict:
    """Build the static site into ``site`` (see the module docstring); returns the study record (study.json)."""
    from tqdm.auto import tqdm

    from flatland_ppl.physics.stimulus import load_stimulus

    if options.per_subject < 1 or options.practice < 0 or options.attention_checks < 0:
        raise UsageError("--per-subject must be >= 1, --practice and --attention-checks >= 0")
    if not 1 <= options.max_goals <= len(GENERIC_LABELS):
        raise UsageError(f"--max-goals must be in 1..{len(GENERIC_LABELS)}, got {options.max_goals}")
    installed_packages()  # before anything is written
    paths = resolve_stimuli(sources)
    if practice_sources:
        practice_paths = resolve_stimuli(practice_sources)
        overlap = sorted({p.stem for p in practice_paths} & {p.stem for p in paths})
        if overlap:
            raise UsageError(f"practice stimuli are also test stimuli: {', '.join(overlap[:5])}")
    else:
        rng = random.Random(f"practice:{options.seed}")
        if len(paths) <= options.practice:
            raise UsageError(f"{len(paths)} stimuli leave none for testing after {options.practice} practice stimuli "
                             f"(give more stimuli, --practice-stimuli, or a smaller --practice)")
        chosen = set(rng.sample(range(len(paths)), options.practice))
        practice_paths = [p for i, p in enumerate(paths) if i in chosen]
        paths = [p for i, p in enumerate(paths) if i not in chosen]
    consent_html = consent.read_text(encoding="utf-8") if consent is not None else DEFAULT_CONSENT
    lists = balanced_lists([p.stem for p in paths], options.per_subject, seed=options.seed)
    if site.exists() and any(site.iterdir()) and not (site / "study.json").is_file():
        raise UsageError(f"{site}: the folder exists and is not a built experiment; choose a new --out")
    site.mkdir(parents=True, exist_ok=True)
    versions = _copy_libraries(site)
    palette = _people_palette()
    videos = site / "videos"
    videos.mkdir(exist_ok=True)
    stimuli = []
    everything = [(p, "practice") for p in practice_paths] + [(p, "test") for p in paths]
    for path, _ in everything:  # every stimulus is checked before any video is made
        _check_scene(path, load_stimulus(path))
    for path, role in tqdm(everything, desc="rendering videos", unit="video", disable=not progress):
        stim = load_stimulus(path)
        video = videos / f"{path.stem}.mp4"
        digest = file_sha256(path)
        _render(stim, video, options.size)
        truth = stim.ground_truth or {}
        stimuli.append({"name": path.stem, "role": role, "sha256": digest, "video": f"videos/{video.name}",
                        "duration": round(stim.duration, 3),
                        "truth": {"goal_labels": truth.get("outcomes", {}).get("goal_labels"),
                                  "relationship": truth.get("relationship"), "strengths": truth.get("strengths")}})
    for old in videos.glob("*.mp4"):  # a rebuild with other stimuli leaves none of the old videos behind
        if old.name not in {Path(s["video"]).name for s in stimuli}:
            old.unlink()
    config = {
        "format": FORMAT, "version": VERSION, "options": asdict(options), "palette": palette,
        "labels": list(GENERIC_LABELS), "relations": list(RELATIONS), "goal_choices": goal_choices(palette),
        "consent_html": consent_html, "consent_sha256": _sha256_text(consent_html),
        "practice": [s["name"] for s in stimuli if s["role"] == "practice"],
        "videos": {s["name"]: s["video"] for s in stimuli}, "lists": lists,
    }
    config["study_id"] = _sha256_text(json.dumps({k: config[k] for k in ("options", "lists", "practice")}, sort_keys=True)
                                      + "".join(s["sha256"] for s in stimuli))[:16]
    study = {**{k: config[k] for k in ("format", "version", "study_id", "options", "practice", "lists",
                                       "consent_sha256")},
             "jspsych": versions, "stimuli": stimuli}
    for name in ("experiment.js", "style.css"):
        shutil.copyfile(WEB / name, site / name)
    with atomic_open(site / "config.js", "w", encoding="utf-8") as fh:
        fh.write("// this study's settings, written by flatland experiment build\nwindow.FLATLAND = "
                 + json.dumps(config, ensure_ascii=False, indent=1) + ";\n")
    with atomic_open(site / "index.html", "w", encoding="utf-8") as fh:
        fh.write(_index_html(options.title))
    with atomic_open(site / "study.json", "w", encoding="utf-8") as fh:
        json.dump(study, fh, indent=1, ensure_ascii=False)
    return study


def _index_html(title: str) -> str:
    scripts = "\n".join(f'<script src="lib/{name.rsplit("/", 1)[-1]}.js"></script>' for name in PACKAGES)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)}</title>
<link rel="icon" href="data:,">
<link rel="stylesheet" href="lib/jspsych.css">
<link rel="stylesheet" href="style.css">
{scripts}
<script src="config.js"></script>
<script src="experiment.js"></script>
</head>
<body></body>
</html>
"""


def load_study(site: Path) -> dict:
    """The build record of a site (``study.json``), or a one-line error if ``site`` is not a built experiment."""
    path = Path(site) / "study.json"
    if not path.is_file():
        raise UsageError(f"{site}: not a built experiment (no study.json; run 'flatland experiment build' first)")
    try:
        study = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise UsageError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(study, dict) or study.get("format") != FORMAT:
        raise UsageError(f"{path}: not a flatland experiment record (format {FORMAT!r})")
    if study.get("version") != VERSION:
        raise UsageError(f"{path}: experiment format version {study.get('version')!r}; this flatland reads version "
                         f"{VERSION} (rebuild the site)")
    return study


__all__ = ["BuildOptions", "DEFAULT_CONSENT", "PACKAGES", "build_site", "goal_choices", "installed_packages",
           "load_study", "resolve_stimuli"]
