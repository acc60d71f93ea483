"""Human responses to stimuli: the CSV format, their judgements, model-vs-human and split-half correlations.

The paper (Shu et al., CogSci 2020) correlates each model's judgements with people's, and bounds those
correlations by the inter-subject (split-half, bootstrapped) correlations. This module reads responses in
the format below, turns them into the shared ``Judgement`` form (``flatland_ppl.evaluation.targets``) and computes
both, and it simulates observers from a model's judgements (answers that do not contradict themselves) to make a
clearly marked synthetic data set.

CSV format
----------
UTF-8 text, one physical line per row, comma-separated with standard CSV quoting. Lines whose first
non-blank character is ``#`` are comments and blank lines are skipped, anywhere in the file. The first
other line is the header, naming the columns (in any order; extra columns are allowed and ignored):

=============  ===========================================================================================
column         value
=============  ===========================================================================================
stimulus       the stimulus file's stem, e.g. ``stim_00003`` for ``stim_00003.npz``
subject        any non-empty participant id
agent          ``0`` or ``1``: the agent slot (the stimulus's first or second agent)
goals          one or more of the 12 generic goal labels, separated by ``;``, spelled exactly as in
               ``GENERIC_LABELS``: ``self → red`` ... ``self → yellow``, ``ball → red`` ...
               ``ball → yellow``, ``approach other``, ``approach ball``, ``help``, ``hinder``
               (``->`` is accepted for ``→``), e.g. ``ball → blue;help``
relationship   ``neutral``, ``friendly`` or ``adversarial`` (any case): the relationship of the pair
strength       ``-1``, ``0`` or ``1`` (or ``+1``): this agent is weaker than / as strong as / stronger than
               the other
=============  ===========================================================================================

There is one row per (stimulus, subject, agent), and a subject who answers a stimulus answers it for
both agents: the two rows give the same relationship and opposite strengths (``1`` on agent 0's row means
``-1`` on agent 1's). Example::

    # a comment
    stimulus,subject,agent,goals,relationship,strength
    stim_00003,p01,0,ball → blue;help,friendly,1
    stim_00003,p01,1,ball -> blue,friendly,-1

Every problem is a ``HumanDataError`` (a ``ValueError``) with a one-line message naming the file, the line
and the column.

Judgements (``human_judgements``) are response frequencies: for each agent, the fraction of subjects
choosing each goal label (a subject who chooses k labels gives 1/k to each), the fraction of subjects
choosing each relationship, and the fraction saying agent 0 is stronger / the same / weaker.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, NoReturn

import numpy as np

from flatland_ppl.errors import HumanDataError, SettingsError
from flatland_ppl.evaluation.metrics import pearson
from flatland_ppl.evaluation.targets import Judgement
from flatland_ppl.physics.files import atomic_open
from flatland_ppl.vocabulary import COMPARISONS, GENERIC_LABELS, RELATIONS, pair_relationship

COLUMNS = ("stimulus", "subject", "agent", "goals", "relationship", "strength")
_STRENGTHS = {"-1": -1, "0": 0, "1": 1, "+1": 1}
_COMPARISON_OF_STRENGTH = {1: COMPARISONS.index("stronger"), 0: COMPARISONS.index("same"),
                           -1: COMPARISONS.index("weaker")}
_STRENGTH_OF_COMPARISON = {c: s for s, c in _COMPARISON_OF_STRENGTH.items()}
MEASURES = ("goals", "relationship", "strength")


class Response(NamedTuple):
    """One subject's answer to one stimulus (its two agent rows merged)."""

    stimulus: str
    subject: str
    goals: tuple[tuple[int, ...], tuple[int, ...]]  # chosen GENERIC_LABELS indices, per agent
    relationship: int  # index into RELATIONS
    comparison: int  # index into COMPARISONS, agent 0 vs agent 1
    lines: tuple[int, int]  # line numbers of the agent 0 and agent 1 rows


@dataclass(frozen=True)
class HumanResponses:
    """The validated responses of a file, one ``Response`` per (stimulus, subject), in file order."""

    path: Path | None
    responses: tuple[Response, ...]
    comments: tuple[str, ...] = ()  # the file's comment lines, without the leading '#'

    @property
    def stimuli(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(r.stimulus for r in self.responses))

    @property
    def subjects(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(r.subject for r in self.responses))

    @property
    def synthetic(self) -> bool:
        """Whether the file says it is simulated (a ``# SYNTHETIC: ...`` comment, as ``write_human_csv`` writes)."""
        return any(c.startswith("SYNTHETIC") for c in self.comments)


# ----------------------------------------------------------------------------------------------- reading


def _goal_indices(text: str, fail) -> tuple[int, ...]:
    if not text:
        fail("goals", "no goal label (give one or more of the 12 labels, separated by ';')")
    out = []
    for raw in text.split(";"):
        label = raw.strip().replace("->", "→")
        if not label:
            fail("goals", f"empty label in {text!r} (labels are separated by ';')")
        if label not in GENERIC_LABELS:
            fail("goals", f"unknown goal label {raw.strip()!r} (expected one of: {', '.join(GENERIC_LABELS)})")
        index = GENERIC_LABELS.index(label)
        if index in out:
            fail("goals", f"goal label {label!r} is given twice")
        out.append(index)
    return tuple(sorted(out))


def _parse(lines: Iterable[str], where: str) -> HumanResponses:
    """Validate the lines of a response file; ``where`` names the file in messages."""
    header: list[str] | None = None
    header_line = 0
    comments = []
    rows: dict[tuple[str, str, int], tuple[int, tuple[int, ...], int, int]] = {}  # key -> line, goals, rel, s
    for number, line in enumerate(lines, start=1):
        line = line.rstrip("\r")
        if line.lstrip().startswith("#"):
            comments.append(line.lstrip()[1:].strip())
            continue
        if not line.strip():
            continue
        try:
            fields = next(csv.reader([line], strict=True))
        except csv.Error as err:
            raise HumanDataError(f"{where}:{number}: not a valid CSV line ({err})") from None
        fields = [f.strip() for f in fields]
        if header is None:
            header, header_line = fields, number
            for i, name in enumerate(header):
                if name in header[:i]:
                    raise HumanDataError(f"{where}:{number}: header: column {name!r} appears twice")
            missing = [c for c in COLUMNS if c not in header]
            if missing:
                raise HumanDataError(f"{where}:{number}: header: missing column {missing[0]!r} "
                                     f"(required: {', '.join(COLUMNS)}; got: {', '.join(header)})")
            continue
        if len(fields) != len(header):
            raise HumanDataError(f"{where}:{number}: expected {len(header)} fields as in the header "
                                 f"(line {header_line}), got {len(fields)}")
        value = dict(zip(header, fields))

        def fail(column: str, message: str, number=number) -> NoReturn:
            raise HumanDataError(f"{where}:{number}: column {column!r}: {message}")

        stimulus, subject = value["stimulus"], value["subject"]
        if not stimulus:
            fail("stimulus", "empty stimulus name")
        if "/" in stimulus or "\\" in stimulus or stimulus.endswith(".npz"):
            fail("stimulus", f"give the stimulus file's stem (e.g. stim_00003), not a path or file name: "
                             f"{stimulus!r}")
        if not subject:
            fail("subject", "empty subject id")
        if value["agent"] not in ("0", "1"):
            fail("agent", f"agent must be 0 or 1, got {value['agent']!r}")
        agent = int(value["agent"])
        goals = _goal_indices(value["goals"], fail)
        relationship = value["relationship"].lower()
        if relationship not in RELATIONS:
            fail("relationship", f"unknown relationship {value['relationship']!r} (expected one of: "
                                 f"{', '.join(RELATIONS)})")
        if value["strength"] not in _STRENGTHS:
            fail("strength", f"strength must be -1, 0 or 1 (this agent weaker / equal / stronger), "
                             f"got {value['strength']!r}")
        strength = _STRENGTHS[value["strength"]]
        key = (stimulus, subject, agent)
        if key in rows:
            raise HumanDataError(f"{where}:{number}: columns 'stimulus', 'subject', 'agent': duplicate row for "
                                 f"subject {subject!r}, stimulus {stimulus!r}, agent {agent} (first on line "
                                 f"{rows[key][0]})")
        other = rows.get((stimulus, subject, 1 - agent))
        if other is not None:
            other_line, _, other_rel, other_strength = other
            if RELATIONS.index(relationship) != other_rel:
                fail("relationship", f"subject {subject!r} gives {relationship!r} for stimulus {stimulus!r} "
                                     f"on agent {agent}'s row but {RELATIONS[other_rel]!r} on agent "
                                     f"{1 - agent}'s row (line {other_line})")
            if strength != -other_strength:
                fail("strength", f"subject {subject!r} gives strength {strength} for agent {agent} of stimulus "
                                 f"{stimulus!r} but {other_strength} for agent {1 - agent} (line {other_line}); "
                                 f"the two rows must be opposite (1 and -1, or 0 and 0)")
        rows[key] = (number, goals, RELATIONS.index(relationship), strength)
    if header is None:
        raise HumanDataError(f"{where}: empty file: expected a header row naming the columns {', '.join(COLUMNS)}")
    if not rows:
        raise HumanDataError(f"{where}:{header_line}: no response rows after the header")
    responses = []
    for (stimulus, subject, agent), (number, _, rel, strength) in rows.items():
        other = rows.get((stimulus, subject, 1 - agent))
        if other is None:
            raise HumanDataError(f"{where}:{number}: column 'agent': subject {subject!r} has a row for agent "
                                 f"{agent} of stimulus {stimulus!r} but none for agent {1 - agent}")
        if agent == 0:
            r0, r1 = rows[(stimulus, subject, 0)], other
            responses.append(Response(stimulus, subject, (r0[1], r1[1]), rel, _COMPARISON_OF_STRENGTH[strength],
                                      (r0[0], r1[0])))
    return HumanResponses(None, tuple(sorted(responses, key=lambda r: min(r.lines))), tuple(comments))


def parse_human_csv(text: str, where: str) -> HumanResponses:
    """Validate the text of a response file as ``load_human_csv`` does; ``where`` names it in messages."""
    return _parse(text.split("\n"), where)


def load_human_csv(path: str | os.PathLike) -> HumanResponses:
    """Read and validate a human-response CSV (the format in the module docstring)."""
    path = Path(path)
    if not path.exists():
        raise HumanDataError(f"{path}: no such file")
    if not path.is_file():
        raise HumanDataError(f"{path}: not a file")
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        raise HumanDataError(f"{path}:{line}: not UTF-8 text") from None
    parsed = _parse(text.split("\n"), str(path))
    return HumanResponses(path, parsed.responses, parsed.comments)


# ------------------------------------------------------------------------------------------- judgements


class _Table(NamedTuple):
    """Responses as arrays, one row per ``Response``, grouped by stimulus (for ``np.add.reduceat``)."""

    stimuli: tuple[str, ...]
    starts: np.ndarray  # (S,) first row of each stimulus
    subject_index: np.ndarray  # (R,)
    n_subjects: int
    features: np.ndarray  # (R, 2*12 + 3 + 3 + 1): goals (1/k on each of k chosen labels), relationship and
    #                       comparison one-hot, and a 1 that counts the responses


_N_GOALS = 2 * len(GENERIC_LABELS)


def _table(responses: HumanResponses) -> _Table:
    stimuli, subjects = responses.stimuli, responses.subjects
    s_of = {s: i for i, s in enumerate(stimuli)}
    p_of = {p: i for i, p in enumerate(subjects)}
    ordered = sorted(responses.responses, key=lambda r: s_of[r.stimulus])  # stable: file order within
    features = np.zeros((len(ordered), _N_GOALS + 7))
    for i, r in enumerate(ordered):
        for agent, chosen in enumerate(r.goals):
            features[i, [agent * len(GENERIC_LABELS) + g for g in chosen]] = 1.0 / len(chosen)
        features[i, _N_GOALS + r.relationship] = features[i, _N_GOALS + 3 + r.comparison] = 1.0
    features[:, -1] = 1.0
    stimulus_index = np.array([s_of[r.stimulus] for r in ordered], dtype=int)
    starts = np.searchsorted(stimulus_index, np.arange(len(stimuli)))
    return _Table(stimuli, starts, np.array([p_of[r.subject] for r in ordered], dtype=int), len(subjects),
                  features)


def _aggregate(table: _Table, weights: np.ndarray) -> tuple[np.ndarray, ...]:
    """Response frequencies of the rows with weight 1: goals (S, 2, 12), relationship (S, 3),
    comparison (S, 3), and the number of responses per stimulus (S,)."""
    sums = np.add.reduceat(weights[:, None] * table.features, table.starts, axis=0)
    counts = sums[:, -1]
    freq = sums[:, :-1] * np.divide(1.0, counts, out=np.zeros_like(counts), where=counts > 0)[:, None]
    return (freq[:, :_N_GOALS].reshape(-1, 2, len(GENERIC_LABELS)), freq[:, _N_GOALS:_N_GOALS + 3],
            freq[:, _N_GOALS + 3:], counts)


def human_judgements(responses: HumanResponses) -> dict[str, Judgement]:
    """Each stimulus's response distribution as a ``Judgement``, in file order of the stimuli."""
    table = _table(responses)
    goals, rel, comp, _ = _aggregate(table, np.ones(len(table.subject_index)))
    return {s: Judgement(goals[i], rel[i], comp[i]) for i, s in enumerate(table.stimuli)}


# ------------------------------------------------------------------------------------------ correlations


def _measure_vectors(goals: np.ndarray, rel: np.ndarray, comp: np.ndarray) -> dict[str, np.ndarray]:
    """The three flattened vectors correlated: goals (S*2*12), relationship (S*3), strength (S,) as the
    expected comparison P(stronger) - P(weaker) of agent 0 against agent 1."""
    strength = comp[:, COMPARISONS.index("stronger")] - comp[:, COMPARISONS.index("weaker")]
    return {"goals": goals.ravel(), "relationship": rel.ravel(), "strength": strength}


def _stack(judgements: Mapping[str, Judgement], stimuli: Sequence[str], who: str) -> tuple[np.ndarray, ...]:
    shapes = {"goal_probs": (2, len(GENERIC_LABELS)), "relationship_probs": (3,), "comparison_probs": (3,)}
    out = []
    for field, shape in shapes.items():
        arrays = []
        for s in stimuli:
            a = np.asarray(getattr(judgements[s], field), dtype=float)
            if a.shape != shape:
                raise SettingsError(f"{who} judgement of {s!r}: {field} must have shape {shape}, got {a.shape}")
            arrays.append(a)
        out.append(np.array(arrays).reshape(len(stimuli), *shape))
    return tuple(out)


def model_human_correlations(model: Mapping[str, Judgement], humans: Mapping[str, Judgement]) -> dict:
    """Pearson r between model and human probabilities over the stimuli both judged.

    Returns ``{"goals": {"r", "n"}, "relationship": {"r", "n"}, "strength": {"r", "n"}, "n_stimuli",
    "n_model_only", "n_human_only"}``; ``n`` is the number of values correlated (goals: stimuli x 2 agents
    x 12 labels; relationship: stimuli x 3; strength: one P(stronger) - P(weaker) per stimulus). ``r`` is
    NaN when either side is constant.
    """
    shared = [s for s in humans if s in model]
    if not shared:
        def some(d):
            names = list(d)[:3]
            return ", ".join(names) + (", ..." if len(d) > 3 else "") if names else "none"
        raise SettingsError(f"no stimulus is judged by both the model and the humans (model: {len(model)} stimuli, "
                         f"e.g. {some(model)}; humans: {len(humans)} stimuli, e.g. {some(humans)})")
    m = _measure_vectors(*_stack(model, shared, "model"))
    h = _measure_vectors(*_stack(humans, shared, "human"))
    out = {k: {"r": pearson(m[k], h[k]), "n": len(m[k])} for k in MEASURES}
    out.update(n_stimuli=len(shared), n_model_only=len(set(model) - set(humans)),
               n_human_only=len(set(humans) - set(model)))
    return out


def spearman_brown(r: float | np.ndarray) -> float | np.ndarray:
    """The reliability of the full sample from a split-half correlation: 2r / (1 + r)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return 2 * np.asarray(r) / (1 + np.asarray(r))


def inter_subject_correlations(responses: HumanResponses, *, n_boot: int = 1000, seed: int = 0) -> dict:
    """Bootstrapped split-half correlations, the noise ceiling of model-vs-human correlations.

    Each of ``n_boot`` times the subjects are split at random into two halves (sizes n//2 and n - n//2);
    each half's judgements are correlated with the other's over the stimuli both halves answered (the same
    three measures as ``model_human_correlations``) and Spearman-Brown corrected. Returns per measure
    ``{"mean", "low", "high", "n_valid"}`` (the mean and the 2.5 / 97.5 percentiles over the splits whose
    correlation is defined, and how many those are), plus ``n_boot``, ``n_subjects`` and ``seed``.
    """
    if n_boot < 1:
        raise SettingsError(f"n_boot must be >= 1, got {n_boot}")
    table = _table(responses)
    n = table.n_subjects
    if n < 2:
        raise SettingsError(f"split-half correlations need at least 2 subjects, got {n}")
    rng = np.random.default_rng(seed)
    values = {k: np.full(n_boot, np.nan) for k in MEASURES}
    for b in range(n_boot):
        in_first = np.zeros(n, dtype=bool)
        in_first[rng.permutation(n)[: n // 2]] = True
        first = in_first[table.subject_index].astype(float)
        *a, count_a = _aggregate(table, first)
        *c, count_c = _aggregate(table, 1.0 - first)
        both = (count_a > 0) & (count_c > 0)
        va = _measure_vectors(*(x[both] for x in a))
        vc = _measure_vectors(*(x[both] for x in c))
        for k in MEASURES:
            values[k][b] = spearman_brown(pearson(va[k], vc[k]))
    out = {}
    for k, v in values.items():
        v = v[np.isfinite(v)]
        if len(v):
            out[k] = {"mean": float(v.mean()), "low": float(np.percentile(v, 2.5)),
                      "high": float(np.percentile(v, 97.5)), "n_valid": len(v)}
        else:
            out[k] = {"mean": float("nan"), "low": float("nan"), "high": float("nan"), "n_valid": 0}
    out.update(n_boot=int(n_boot), n_subjects=int(n), seed=seed)
    return out


# ------------------------------------------------------------------------------------ simulated observers


def _noisy(p: np.ndarray, *, temperature: float, lapse: float) -> np.ndarray:
    """p^(1/temperature), renormalised, mixed with the uniform distribution at rate ``lapse`` (last axis)."""
    p = np.asarray(p, dtype=float)
    with np.errstate(divide="ignore"):
        logits = np.log(p / p.sum(axis=-1, keepdims=True)) / temperature
    q = np.exp(logits - logits.max(axis=-1, keepdims=True))
    q /= q.sum(axis=-1, keepdims=True)
    return (1 - lapse) * q + lapse / p.shape[-1]


def observer_judgement(judgement: Judgement, *, temperature: float = 1.0, lapse: float = 0.1) -> Judgement:
    """The tempered, lapsing distributions the simulated observers draw from, before ``simulate_observers``
    conditions the answers on not contradicting themselves. Where no answer drawn from them can (e.g. no
    probability on "help" and "hinder") and ``max_goals`` <= 2, it is exactly the expected response distribution
    (``human_judgements``) of many simulated observers."""
    return Judgement(*(_noisy(p, temperature=temperature, lapse=lapse) for p in judgement))


# A goal answer's stance towards the other agent: 0 none (no social label), +1 help, -1 hinder.
_HELP, _HINDER = GENERIC_LABELS.index("help"), GENERIC_LABELS.index("hinder")
_STANCES = (0, 1, -1)


def _implied_relationship(stances: Sequence[int]) -> str | None:
    """The relationship the two agents' stances imply (``pair_relationship``), or None when neither is social."""
    if not any(stances):
        return None
    return pair_relationship(float(stances[0]), float(stances[1]))


def response_contradiction(goals: Sequence[Iterable[str]], relationship: str) -> str | None:
    """Why one subject's answer to a stimulus contradicts itself, or None when it does not.

    ``goals``: the labels chosen for agent 0 and for agent 1; ``relationship``: the one chosen for the pair.
    The rule is the project's own (``flatland_ppl.vocabulary.pair_relationship``, by which the generator makes
    the ground truth): an agent answered "help" helps, "hinder" hinders, and the pair is adversarial if either
    hinders, else friendly if either helps. So "help" and "hinder" for one agent contradict each other, and a
    relationship other than the one the social labels imply contradicts them ("help" with "neutral" or, unless
    the other agent hinders, "adversarial"; "hinder" with "neutral" or "friendly"). Labels of personal goals
    (``self → red``, ``ball → blue``, ``approach ...``) say nothing about the relationship: a social agent has a
    personal goal too.
    """
    stances = []
    for agent, labels in enumerate(goals):
        labels = {str(label).replace("->", "→") for label in labels}
        if {"help", "hinder"} <= labels:
            return f"agent {agent} is said both to help and to hinder"
        stances.append(1 if "help" in labels else -1 if "hinder" in labels else 0)
    implied = _implied_relationship(stances)
    if implied is not None and implied != relationship.lower():
        said = "; ".join(f"agent {a} {'helps' if s > 0 else 'hinders'}" for a, s in enumerate(stances) if s)
        return f"{said}, which makes the pair {implied}, not {relationship.lower()}"
    return None


def _check_judgement(stimulus: str, j: Judgement) -> None:
    _stack({stimulus: j}, [stimulus], "source")
    for field, p in zip(Judgement._fields, j):
        p = np.asarray(p, dtype=float)
        if not np.all(np.isfinite(p)) or np.any(p < 0) or np.any(p.sum(axis=-1) <= 0):
            raise SettingsError(f"source judgement of {stimulus!r}: {field} must be finite, non-negative and not "
                             f"all zero")


def _sample(rng: np.random.Generator, q: np.ndarray, size: tuple[int, ...]) -> np.ndarray:
    """Indices drawn from the distribution ``q`` (inverse CDF), shape ``size``."""
    cdf = np.cumsum(q)
    return np.minimum(np.searchsorted(cdf, rng.random(size) * cdf[-1], side="right"), len(q) - 1)


def _stance_probabilities(q: np.ndarray, k: int) -> np.ndarray:
    """P(stance 0, +1, -1) of an answer made of ``k`` independent draws from the goal distribution ``q``: no
    social label, at least one "help" and no "hinder", at least one "hinder" and no "help" (the rest, both, is the
    contradictory answer)."""
    q = q / q.sum()
    personal = float(q.sum() - q[_HELP] - q[_HINDER])
    none = personal**k
    return np.array([none, (personal + q[_HELP]) ** k - none, (personal + q[_HINDER]) ** k - none]).clip(min=0.0)


def _draws_with_stance(rng: np.random.Generator, q: np.ndarray, k: int, stances: np.ndarray) -> np.ndarray:
    """For each subject, ``k`` goal draws from ``q`` conditioned on the answer having the subject's stance.

    Stance 0: every draw from ``q`` without the social labels. Stance +1 ("help", similarly -1 "hinder"): k draws
    from ``q`` without "hinder", at least one of them "help"; drawn exactly by the position j of the first "help",
    P(j) ∝ (1 - h)^j h with h the share of "help" in that distribution: the draws before j without "help" either,
    draw j "help", the draws after j free.
    """
    n = len(stances)
    personal = q.copy()
    personal[[_HELP, _HINDER]] = 0.0
    out = _sample(rng, personal, (n, k))
    for stance, label, other in ((1, _HELP, _HINDER), (-1, _HINDER, _HELP)):
        rows = np.flatnonzero(stances == stance)
        if not len(rows):
            continue
        allowed = q.copy()
        allowed[other] = 0.0
        share = allowed[label] / allowed.sum()
        first = _sample(rng, (1.0 - share) ** np.arange(k) * share, (len(rows),))
        after = _sample(rng, allowed, (len(rows), k))
        step = np.arange(k)[None, :]
        out[rows] = np.where(step < first[:, None], out[rows], np.where(step == first[:, None], label, after))
    return out


def simulate_observers(judgements: Mapping[str, Judgement], *, n_subjects: int, seed: int,
                       temperature: float = 1.0, lapse: float = 0.1, max_goals: int = 2) -> list[dict]:
    """Rows (the CSV columns as keys) of simulated subjects answering every stimulus from a model's judgements.

    Each subject answers each stimulus by drawing from ``observer_judgement`` (the judgement tempered by
    ``temperature`` and mixed with uniform at rate ``lapse``): one relationship for both agent rows; for each
    agent ``max_goals`` goal labels independently, naming the distinct ones (so one label when they coincide,
    more when the judgement is uncertain); and one strength comparison, written as opposite strengths on the two
    rows. The answer is drawn *conditioned on not contradicting itself* (``response_contradiction``: no "help"
    and "hinder" for one agent, no relationship but the one the social labels imply): the response distribution
    is the product of those marginals restricted to the consistent answers and renormalised. It is drawn
    exactly, without rejection: first the relationship and both agents' stances (no social label, "help",
    "hinder") with probability P(relationship) P(stance_0) P(stance_1) over the consistent combinations, then each
    agent's draws given its stance (``_draws_with_stance``). Where the judgement puts no probability on
    contradictory answers, this is the judgement's own sampling. The strength comparison is independent.
    Deterministic given ``seed``. Subjects are ``sim001``, ``sim002``, ...
    """
    if n_subjects < 1:
        raise SettingsError(f"n_subjects must be >= 1, got {n_subjects}")
    if not temperature > 0:
        raise SettingsError(f"temperature must be > 0, got {temperature}")
    if not 0 <= lapse <= 1:
        raise SettingsError(f"lapse must be in [0, 1], got {lapse}")
    if not 1 <= max_goals <= len(GENERIC_LABELS):
        raise SettingsError(f"max_goals must be in 1..{len(GENERIC_LABELS)}, got {max_goals}")
    if not judgements:
        raise SettingsError("no judgements to simulate observers from")
    combos = [(r, s0, s1) for r in range(len(RELATIONS)) for s0 in range(3) for s1 in range(3)
              if _implied_relationship((_STANCES[s0], _STANCES[s1])) in (None, RELATIONS[r])]
    rng = np.random.default_rng(seed)
    draws = {}
    for stimulus, j in judgements.items():
        _check_judgement(stimulus, j)
        q = observer_judgement(j, temperature=temperature, lapse=lapse)
        stance_p = [_stance_probabilities(q.goal_probs[a], max_goals) for a in range(2)]
        weights = np.array([q.relationship_probs[r] * stance_p[0][s0] * stance_p[1][s1] for r, s0, s1 in combos])
        if not weights.sum() > 0:
            raise SettingsError(f"source judgement of {stimulus!r}: every answer it allows contradicts itself (its "
                                "social goals and relationship disagree); simulate with a lapse > 0")
        chosen = np.array(combos)[_sample(rng, weights, (n_subjects,))]
        goals = [_draws_with_stance(rng, q.goal_probs[a], max_goals, np.array(_STANCES)[chosen[:, 1 + a]])
                 for a in range(2)]
        draws[stimulus] = (goals, chosen[:, 0], _sample(rng, q.comparison_probs, (n_subjects,)))
    width = max(3, len(str(n_subjects)))
    rows = []
    for i in range(n_subjects):
        for stimulus, (goals, rel, comp) in draws.items():
            strength = _STRENGTH_OF_COMPARISON[int(comp[i])]
            for agent in range(2):
                labels = ";".join(GENERIC_LABELS[g] for g in sorted(set(goals[agent][i].tolist())))
                rows.append({"stimulus": stimulus, "subject": f"sim{i + 1:0{width}d}", "agent": agent,
                             "goals": labels, "relationship": RELATIONS[int(rel[i])],
                             "strength": strength if agent == 0 else -strength})
    return rows


def write_human_csv(path: str | os.PathLike, rows: Iterable[Mapping], *, comment: str) -> Path:
    """Write rows (dicts with at least the CSV columns) as a synthetic response file, atomically.

    The first line is ``# SYNTHETIC: <comment>``, so the file can never pass for real data. ``goals`` may be
    a string (``;``-separated) or a sequence of labels; keys beyond the columns become extra columns. The
    rows are validated as ``load_human_csv`` would before anything is written; the text goes to a temporary
    file next to ``path`` which is then renamed over it.
    """
    path = Path(path)
    if not comment.strip() or "\n" in comment or "\r" in comment:
        raise SettingsError(f"write_human_csv: the comment must be one non-empty line (what the data are and how "
                         f"they were made), got {comment!r}")
    rows = list(rows)
    extra = list(dict.fromkeys(k for r in rows for k in r if k not in COLUMNS))
    header = list(COLUMNS) + extra
    buffer = io.StringIO()
    buffer.write(f"# SYNTHETIC: {comment.strip()}\n")
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for n, row in enumerate(rows):
        missing = [c for c in COLUMNS if c not in row]
        if missing:
            raise SettingsError(f"write_human_csv: row {n} has no {missing[0]!r}")
        goals = row["goals"]
        values = {**row, "goals": goals if isinstance(goals, str) else ";".join(goals)}
        writer.writerow([values.get(c, "") for c in header])
    text = buffer.getvalue()
    parse_human_csv(text, str(path))  # refuse what load_human_csv would refuse, naming the file and line
    with atomic_open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)
    return path


__all__ = ["COLUMNS", "HumanDataError", "Response", "HumanResponses", "load_human_csv", "parse_human_csv",
           "human_judgements",
           "model_human_correlations", "inter_subject_correlations", "spearman_brown", "observer_judgement",
           "response_contradiction", "simulate_observers", "write_human_csv"]
