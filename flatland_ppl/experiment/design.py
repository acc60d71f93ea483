"""The experiment's design: which stimuli each subject sees, in which order, and where the attention checks go.

Assignment is balanced across subjects (Latin-square style): the test stimuli are dealt into ``lists`` of
``per_subject`` stimuli each, every stimulus appearing in equally many lists; the server gives each new subject
the list fewest subjects have been given so far. Each subject's order of trials is a permutation drawn from the
subject's recorded seed, so a session can be replayed exactly. Everything here is pure and deterministic.
"""

from __future__ import annotations

import hashlib
import math
import random
from collections.abc import Sequence

from flatland_ppl.errors import UsageError

MAX_LISTS = 1000


def balanced_lists(stimuli: Sequence[str], per_subject: int, *, seed: int) -> list[list[str]]:
    """Deal ``stimuli`` into lists of ``per_subject`` distinct stimuli, each stimulus in the same number of lists.

    The number of lists is lcm(N, per_subject) / per_subject, so each stimulus appears lcm / N times; the deal
    is a sequence of seeded permutations of the stimuli, cut into consecutive lists (with a swap where a cut
    would put one stimulus twice into a list)."""
    stimuli = list(stimuli)
    n = len(stimuli)
    if per_subject < 1:
        raise UsageError(f"--per-subject must be >= 1, got {per_subject}")
    if n < per_subject:
        raise UsageError(f"{n} test stimuli cannot fill a list of {per_subject} per subject (give more stimuli or a "
                         f"smaller --per-subject)")
    n_lists = math.lcm(n, per_subject) // per_subject
    if n_lists > MAX_LISTS:
        raise UsageError(f"{n} stimuli with {per_subject} per subject need {n_lists} lists to balance (more than "
                         f"{MAX_LISTS}); choose a number of stimuli that shares a factor with --per-subject")
    rng = random.Random(f"lists:{seed}")
    deal: list[str] = []
    for _ in range(n_lists * per_subject // n):
        block = stimuli[:]
        rng.shuffle(block)
        deal.extend(block)
    lists = [deal[i * per_subject:(i + 1) * per_subject] for i in range(n_lists)]
    for i, chosen in enumerate(lists):  # a list spanning two permutations may hold a stimulus twice: swap it out
        for j, name in enumerate(chosen):
            if chosen.index(name) == j:
                continue
            for k in range(i + 1, len(lists)):
                swap = next((m for m, other in enumerate(lists[k]) if other not in chosen and name not in lists[k]),
                            None)
                if swap is not None:
                    chosen[j], lists[k][swap] = lists[k][swap], name
                    break
    return lists


def subject_seed(study_seed: int, subject: str) -> int:
    """A subject's seed: a 31-bit integer from the study's seed and the subject id (recorded with the subject)."""
    digest = hashlib.sha256(f"{study_seed}:{subject}".encode()).digest()
    return int.from_bytes(digest[:4], "big") & 0x7FFFFFFF


def subject_plan(stimuli: Sequence[str], *, seed: int, attention_checks: int) -> dict:
    """The order of a subject's test stimuli and the positions of the attention checks, from the subject's seed.

    Returns ``{"order": [...stimulus names...], "attention_after": [...test positions...], "attention_targets":
    [...colour names...]}``: attention check k follows the test trial at position ``attention_after[k]``
    (never the first trial) and asks the subject to choose ``attention_targets[k]``."""
    rng = random.Random(f"subject:{seed}")
    order = list(stimuli)
    rng.shuffle(order)
    n_checks = min(attention_checks, max(len(order) - 1, 0))
    after = sorted(rng.sample(range(1, len(order)), n_checks)) if n_checks else []
    targets = [rng.choice(ATTENTION_CHOICES) for _ in after]
    return {"order": order, "attention_after": after, "attention_targets": targets}


ATTENTION_CHOICES = ("red", "green", "blue", "yellow")

__all__ = ["ATTENTION_CHOICES", "MAX_LISTS", "balanced_lists", "subject_plan", "subject_seed"]
