"""SMC against exact enumeration (stated tolerances), its kernels, streaming input, and the CLI."""

import json
import re
import threading

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from flatland_ppl.cli import main
from flatland_ppl.generate import GeneratorConfig, generate_one
from flatland_ppl.inference import smc
from flatland_ppl.online import offline_summary, run_online, stimulus_frames, transitions
from flatland_ppl.model_file import load_model_file
from physics.stimulus import load_stimulus, save_stimulus
from physics.stream import StreamError, read_stream, write_stream

SHAPE = (4, 3, 2, 4, 3, 2)


def synthetic_problem(seed=0, T=12, scale=0.6):
    rng = np.random.default_rng(seed)
    ll = rng.normal(size=(T,) + SHAPE) * scale
    prior = np.log(rng.dirichlet(np.ones(np.prod(SHAPE))).reshape(SHAPE))
    cumulative = prior + np.cumsum(ll, axis=0)
    log_ev = np.logaddexp.reduce(cumulative.reshape(T, -1), axis=1)
    post = np.exp(cumulative - log_ev.reshape((T,) + (1,) * len(SHAPE)))
    return prior, ll, post, log_ev


def marginals(grid):
    return [grid.sum(axis=tuple(a for a in range(grid.ndim) if a != k)) for k in range(grid.ndim)]


def test_smc_matches_enumeration_at_every_step():
    """Marginals within 0.03 and the running log evidence within 0.05 of exact, with 20000 particles (the Monte
    Carlo error is about 1/sqrt(ESS) ~ 0.01 for these marginals)."""
    prior, ll, post, log_ev = synthetic_problem()
    run = smc.run(jax.random.PRNGKey(0), prior, ll, n_particles=20000)
    assert np.asarray(run.resampled).any()  # the moves were exercised
    for t in range(len(ll)):
        for exact, approx in zip(marginals(post[t]), marginals(np.asarray(run.posteriors[t]))):
            np.testing.assert_allclose(approx, exact, atol=0.03)
    np.testing.assert_allclose(np.asarray(run.log_evidence), log_ev, atol=0.05)


def test_without_resampling_smc_is_importance_sampling_from_the_prior():
    """ess_threshold 0 never resamples: the estimate is then exactly log mean_n prod_t L_t(H_n)."""
    prior, ll, _, _ = synthetic_problem(T=5)
    key = jax.random.PRNGKey(3)
    run = smc.run(key, prior, ll, n_particles=500, ess_threshold=0.0)
    assert not np.asarray(run.resampled).any()
    particles = np.asarray(smc.init(jax.random.split(key)[0], prior, 500).particles)
    total = ll.sum(axis=0)[tuple(particles.T)]
    expected = np.logaddexp.reduce(total) - np.log(500)
    assert float(run.log_evidence[-1]) == pytest.approx(expected, abs=1e-9)


def test_gibbs_sweep_leaves_the_target_invariant():
    prior, ll, post, _ = synthetic_problem(seed=1, T=3)
    target = jnp.asarray(prior + ll.sum(axis=0))
    state = smc.init(jax.random.PRNGKey(0), target, 40000)  # exact draws from the target
    moved = smc.gibbs_sweep(jax.random.PRNGKey(1), state.particles, target)
    assert np.mean(np.any(np.asarray(moved) != np.asarray(state.particles), axis=1)) > 0.3
    after = np.zeros(target.size)
    np.add.at(after, np.ravel_multi_index(tuple(np.asarray(moved).T), SHAPE), 1 / 40000)
    for exact, approx in zip(marginals(post[-1]), marginals(after.reshape(SHAPE))):
        np.testing.assert_allclose(approx, exact, atol=0.015)


def test_init_draws_from_the_prior():
    prior, *_ = synthetic_problem()
    state = smc.init(jax.random.PRNGKey(5), prior, 50000)
    counts = np.zeros(prior.size)
    np.add.at(counts, np.ravel_multi_index(tuple(np.asarray(state.particles).T), SHAPE), 1)
    for exact, approx in zip(marginals(np.exp(prior)), marginals(counts.reshape(SHAPE) / 50000)):
        np.testing.assert_allclose(approx, exact, atol=0.01)


def test_same_key_same_run_and_bad_options():
    prior, ll, _, _ = synthetic_problem(T=4)
    a = smc.run(jax.random.PRNGKey(9), prior, ll, n_particles=300)
    b = smc.run(jax.random.PRNGKey(9), prior, ll, n_particles=300)
    assert np.array_equal(np.asarray(a.final.particles), np.asarray(b.final.particles))
    with pytest.raises(ValueError, match="unknown resampler 'best'"):
        smc.run(jax.random.PRNGKey(0), prior, ll, resampler="best")
    with pytest.raises(ValueError, match=r"ess_threshold must be in \[0, 1\]"):
        smc.run(jax.random.PRNGKey(0), prior, ll, ess_threshold=1.5)
    with pytest.raises(ValueError, match="at least one decision step"):
        smc.run(jax.random.PRNGKey(0), prior, ll[:0])


@pytest.mark.parametrize("resampler", sorted(smc.RESAMPLERS))
def test_every_resampler_agrees_with_enumeration(resampler):
    prior, ll, post, log_ev = synthetic_problem(seed=2, T=6)
    run = smc.run(jax.random.PRNGKey(1), prior, ll, n_particles=8000, resampler=resampler, ess_threshold=0.9)
    for exact, approx in zip(marginals(post[-1]), marginals(np.asarray(run.posteriors[-1]))):
        np.testing.assert_allclose(approx, exact, atol=0.04)
    assert float(run.log_evidence[-1]) == pytest.approx(log_ev[-1], abs=0.08)


# -- on a real stimulus -------------------------------------------------------------------------------------------

TINY = dict(simulations=6, depth=2, workers=1)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("stim") / "tiny.npz"
    save_stimulus(path, generate_one(2, 11, GeneratorConfig(duration=0.6, n_simulations=12, max_depth=2)))
    return path


@pytest.fixture(scope="module")
def online_tiny(tiny):
    stim = load_stimulus(tiny)
    return run_online(stim.scene, stim.params, stimulus_frames(stim), rng_key=jax.random.PRNGKey(0),
                      n_particles=20000, **TINY)


def test_transitions_are_the_decision_states(tiny):
    stim = load_stimulus(tiny)
    trs = list(transitions(stimulus_frames(stim), stim.scene, stim.params))
    assert [tr.step for tr in trs] == list(range(stim.n_decisions))
    for tr in trs:
        for a, b in zip(tr.after, stim.decision_state(tr.step + 1)):
            assert np.array_equal(a, b)


def test_online_smc_agrees_with_exact_enumeration_on_a_real_stimulus(tiny, online_tiny):
    """Goal-label, relationship and strength marginals within 0.03 of the exact answer after every step, and
    log evidence within 0.1, with 20000 particles; the offline answer equals `flatland infer --method enum`."""
    from flatland_ppl.infer import run_gspi

    mf = load_model_file(None)
    offline, exact_ev = offline_summary(online_tiny, mf)
    online = online_tiny.summary
    np.testing.assert_allclose(online.timeline_probs, offline.timeline_probs, atol=0.03)
    np.testing.assert_allclose(online.relationship_probs, offline.relationship_probs, atol=0.03)
    np.testing.assert_allclose(online.strength_probs, offline.strength_probs, atol=0.03)
    np.testing.assert_allclose(np.asarray(online_tiny.run.log_evidence), exact_ev, atol=0.1)
    enum, _, _ = run_gspi(load_stimulus(tiny), progress=False, **TINY)
    np.testing.assert_allclose(offline.goal_label_probs, enum.goal_label_probs, atol=1e-9)
    assert offline.log_evidence == pytest.approx(enum.log_evidence, abs=1e-9)


def test_a_stream_being_written_gives_the_same_answer(tiny, online_tiny, tmp_path):
    stim = load_stimulus(tiny)
    path = tmp_path / "live.jsonl"
    path.write_text("")  # the reader opens the file before the writer has written the header
    writer = threading.Thread(target=write_stream, args=(path, stim), kwargs={"frame_seconds": 0.005})
    writer.start()
    header, frames = read_stream(path, follow=True, timeout=20)
    live = run_online(header.scene, header.params, frames, rng_key=jax.random.PRNGKey(0), n_particles=20000, **TINY)
    writer.join()
    assert header.scene == stim.scene
    np.testing.assert_array_equal(np.asarray(live.run.posteriors), np.asarray(online_tiny.run.posteriors))
    np.testing.assert_array_equal(live.stimulus.frames.positions, stim.frames.positions)


def test_stream_errors_are_one_line(tiny, tmp_path):
    stim = load_stimulus(tiny)
    good = write_stream(tmp_path / "good.jsonl", stim)
    lines = good.read_text().splitlines()
    cases = {
        "missing": (None, "no such stream file"),
        "empty": ("", "empty stream file"),
        "format": ('{"format": "other"}\n', "not a flatland-stream/1 stream"),
        "json": (lines[0] + "\n{not json\n", ":2: not JSON"),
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


def test_cli_smc_writes_online_and_offline_outputs(tiny, tmp_path, capsys):
    out = tmp_path / "smc"
    assert main(["infer", str(tiny), "--method", "smc", "--out", str(out), "--particles", "3000", "--simulations", "6",
                 "--depth", "2", "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "steps/s" in printed and "log evidence: SMC" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "smc" and len(summary["smc"]["ess"]) == load_stimulus(tiny).n_decisions
    assert abs(summary["log_evidence"] - summary["offline"]["log_evidence"]) < 0.3
    for name in ("posterior.nc", "posterior.png", "timeline.png", "smc_diagnostics.png"):
        assert (out / name).stat().st_size > 0
    import arviz as az

    dt = az.from_netcdf(out / "posterior.nc")
    assert dt["posterior"]["goal_orange"].shape == (1, 3000) and "ess" in dt["smc"]
    dt.close()
    # the tables the online run computed are the ones enumeration uses: a second run hits the cache
    assert len(list((out / "cache").glob("tables_*.npz"))) == 1
    assert main(["infer", str(tiny), "--out", str(out), "--simulations", "6", "--depth", "2", "--workers", "1",
                 "--draws", "100"]) == 0
    enum = json.loads((out / "summary.json").read_text())
    assert enum["log_evidence"] == pytest.approx(summary["offline"]["log_evidence"], abs=1e-9)


@pytest.mark.parametrize("args, message", [
    (["--particles", "0"], "must be positive"),
    (["--ess-threshold", "2"], "must be in [0, 1]"),
    (["--resampler", "best"], "invalid choice"),
])
def test_cli_smc_bad_options(args, message, tiny, tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        main(["infer", str(tiny), "--method", "smc", "--out", str(tmp_path), *args])
    assert err.value.code == 2
    assert message in capsys.readouterr().err


def test_cli_enum_refuses_a_stream_file(tiny, tmp_path, capsys):
    path = write_stream(tmp_path / "s.jsonl", load_stimulus(tiny))
    assert main(["infer", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "a stream file is read by --method smc" in capsys.readouterr().err


@pytest.mark.parametrize("blocks", [((0, 1, 2), (3, 4, 5)), ((0, 1, 2), (3, 4, 5), (0, 2, 3, 5))],
                         ids=["agent blocks", "online GIBBS_BLOCKS (overlapping)"])
def test_block_gibbs_leaves_the_target_invariant(blocks):
    from flatland_ppl.online import GIBBS_BLOCKS

    assert blocks[:2] == GIBBS_BLOCKS[:2] and (len(blocks) == 2 or blocks == GIBBS_BLOCKS)
    prior, ll, post, _ = synthetic_problem(seed=4, T=3)
    target = jnp.asarray(prior + ll.sum(axis=0))
    state = smc.init(jax.random.PRNGKey(2), target, 40000)
    moved = smc.gibbs_sweep(jax.random.PRNGKey(3), state.particles, target, blocks)
    after = np.zeros(target.size)
    np.add.at(after, np.ravel_multi_index(tuple(np.asarray(moved).T), SHAPE), 1 / 40000)
    for exact, approx in zip(marginals(post[-1]), marginals(after.reshape(SHAPE))):
        np.testing.assert_allclose(approx, exact, atol=0.015)
    # one block covering everything is an exact draw from the target whatever the start
    start = jnp.zeros((40000, len(SHAPE)), dtype=jnp.int32)
    whole = smc.gibbs_sweep(jax.random.PRNGKey(4), start, target, (tuple(range(len(SHAPE))),))
    counts = np.zeros(target.size)
    np.add.at(counts, np.ravel_multi_index(tuple(np.asarray(whole).T), SHAPE), 1 / 40000)
    np.testing.assert_allclose(counts, post[-1].ravel(), atol=0.01)
