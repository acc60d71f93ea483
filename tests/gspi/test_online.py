"""Online GSPI: SMC through a real stimulus against exact enumeration (stated tolerances), streaming input,
and the command line."""

import json
import re
import threading

import jax
import numpy as np
import pytest

from flatland_ppl.gspi.contraction import mass_marginal_grid
from flatland_ppl.gspi.online import GIBBS_BLOCKS, SMCSettings, offline_exact, run_online, stimulus_frames, transitions
from flatland_ppl.gspi.run import run_exact
from flatland_ppl.physics.stimulus import load_stimulus
from flatland_ppl.physics.stream import StreamError, read_stream, write_stream
from flatland_ppl.results.summary import summarise
from flatland_ppl.settings import Execution, SearchBudget
from flatland_ppl.vocabulary import RELATIONS

BUDGET = SearchBudget(simulations=6, depth=2)
ONE_WORKER = Execution(workers=1, progress=False)


@pytest.fixture(scope="module")
def tiny(tiny_stimulus_path):
    return tiny_stimulus_path


def online(scene, params, frames):
    return run_online(scene, params, frames, rng_key=jax.random.PRNGKey(0), budget=BUDGET, execution=ONE_WORKER,
                      settings=SMCSettings(particles=20000))


@pytest.fixture(scope="module")
def online_tiny(tiny):
    stim = load_stimulus(tiny)
    return online(stim.scene, stim.params, stimulus_frames(stim))


def test_the_online_blocks_include_each_agents_sites_and_the_social_block():
    assert GIBBS_BLOCKS == ((0, 1, 2), (3, 4, 5), (0, 2, 3, 5))


def test_transitions_are_the_decision_states(tiny):
    stim = load_stimulus(tiny)
    trs = list(transitions(stimulus_frames(stim), stim.scene, stim.params))
    assert [tr.step for tr in trs] == list(range(stim.n_decisions))
    for tr in trs:
        for a, b in zip(tr.after, stim.decision_state(tr.step + 1)):
            assert np.array_equal(a, b)


def raw_marginals(grid: np.ndarray) -> dict[str, np.ndarray]:
    """Marginals of a posterior grid (G, F, K, G, F, K, *noise levels): each agent's (goal, alpha), the pair's
    forces (f_i, f_j) and stances (alpha_i, alpha_j), and each noise level."""
    def keep(*axes):
        return grid.sum(axis=tuple(a for a in range(grid.ndim) if a not in axes))

    out = {"goal_alpha_i": keep(0, 2), "goal_alpha_j": keep(3, 5), "forces": keep(1, 4), "alphas": keep(2, 5)}
    out.update({f"noise_{k}": keep(k) for k in range(6, grid.ndim)})
    return out


def test_online_smc_agrees_with_exact_enumeration_on_a_real_stimulus(tiny, online_tiny):
    """The particle posterior's raw marginals (each agent's (goal, alpha), the pair's forces and alphas, the
    noise levels) within 0.03 of the exact filtered posterior after every step, and log evidence within 0.35
    (4 sd: over 30 seeds the first step's estimate alone has sd 0.086 on the default model's 518,400
    hypotheses) with 20000 particles; the offline answer equals `flatland infer --method enum`."""
    exact, exact_ev = offline_exact(online_tiny)
    mf = online_tiny.prepared.model
    steps = np.cumsum(exact.step_log_likelihoods, axis=0)
    if mf.mass_factors:  # the default sums each agent's mass out: the steps so far mixed over the masses
        steps = np.stack([mass_marginal_grid(c, mf.mass_shifts, mf.mass_prior) for c in steps])
    cumulative = exact.log_prior + steps
    particles = np.asarray(online_tiny.smc.posteriors)
    assert particles.shape == cumulative.shape
    for t in range(len(cumulative)):
        filtered = np.exp(cumulative[t] - np.logaddexp.reduce(cumulative[t].ravel()))
        want = raw_marginals(filtered)
        for name, got in raw_marginals(particles[t]).items():
            np.testing.assert_allclose(got, want[name], atol=0.03, err_msg=f"step {t}: {name}")
    np.testing.assert_allclose(np.asarray(online_tiny.smc.log_evidence), exact_ev, atol=0.35)
    # the relationship reported online, against the rule applied by hand to the exact (alpha_i, alpha_j) marginal
    alphas = np.asarray(online_tiny.prepared.model.alphas)
    pa = raw_marginals(np.exp(exact.log_joint - np.logaddexp.reduce(exact.log_joint.ravel())))["alphas"]
    either_hinders = (alphas[:, None] < 0) | (alphas[None, :] < 0)
    either_helps = ~either_hinders & ((alphas[:, None] > 0) | (alphas[None, :] > 0))
    by_hand = {"neutral": pa[~either_hinders & ~either_helps].sum(), "friendly": pa[either_helps].sum(),
               "adversarial": pa[either_hinders].sum()}
    online = summarise(online_tiny)
    assert dict(zip(RELATIONS, online.relationship_probs)) == pytest.approx(by_hand, abs=0.03)
    enum = run_exact(load_stimulus(tiny), budget=BUDGET, execution=ONE_WORKER)
    offline_ev, enum_ev = (np.logaddexp.reduce(r.log_joint.ravel()) for r in (exact, enum))
    np.testing.assert_allclose(np.exp(exact.log_joint - offline_ev), np.exp(enum.log_joint - enum_ev), atol=1e-9)
    assert offline_ev == pytest.approx(enum_ev, abs=1e-9)


def test_a_stream_being_written_gives_the_same_answer(tiny, online_tiny, tmp_path):
    stim = load_stimulus(tiny)
    path = tmp_path / "live.jsonl"
    path.write_text("")  # the reader opens the file before the writer has written the header
    writer = threading.Thread(target=write_stream, args=(path, stim), kwargs={"frame_seconds": 0.005})
    writer.start()
    header, frames = read_stream(path, follow=True, timeout=20)
    live = online(header.scene, header.params, frames)
    writer.join()
    assert header.scene == stim.scene
    np.testing.assert_array_equal(np.asarray(live.smc.posteriors), np.asarray(online_tiny.smc.posteriors))
    np.testing.assert_array_equal(live.stimulus.frames.positions, stim.frames.positions)


def test_stream_errors_are_one_line(tiny, tmp_path):
    stim = load_stimulus(tiny)
    good = write_stream(tmp_path / "good.jsonl", stim)
    lines = good.read_text().splitlines()
    cases = {
        "missing": (None, "no such stream file"),
        "empty": ("", "empty stream file"),
        "format": ('{"format": "other"}\n', "not a flatland-stream/1 stream"),
        "json": (lines[0] + "\n{not json\n", ":2: not valid JSON"),
        "order": (lines[0] + "\n" + lines[2] + "\n", ":2: expected frame 0, got 1"),
        "shape": (lines[0] + "\n" + json.dumps({**json.loads(lines[1]), "positions": [[1, 2]]}) + "\n",
                  "'positions' must be finite with shape (3, 2)"),
        "truncated": (lines[0] + "\n" + lines[1][:20], "truncated line"),
    }
    for name, (text, message) in cases.items():
        path = tmp_path / f"{name}.jsonl"
        if text is not None:
            path.write_text(text)
        with pytest.raises(StreamError, match=re.escape(message)):
            header, frames = read_stream(path, follow=False)
            list(frames)
    stalled = tmp_path / "stalled.jsonl"
    stalled.write_text("\n".join(lines[:4]) + "\n")  # no end marker, and nobody writing
    header, frames = read_stream(stalled, follow=True, timeout=0.1, poll=0.02)
    with pytest.raises(StreamError, match="no new frame for 0.1 s and no end marker"):
        list(frames)
