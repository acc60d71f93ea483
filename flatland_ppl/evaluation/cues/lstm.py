"""Cue-3: an LSTM over the per-frame cue sequence of each agent.

The cues (2, F, D) are averaged over windows of ``stride`` frames (default 3: one step per decision) and
standardised with the training set's per-cue mean and std. One LSTM cell, shared by both agents, encodes
each agent's sequence; its final hidden state h_k feeds the goal head (agent k's goal), and ``[h_0, h_1]``
feeds the relationship and comparison heads (small MLPs). The loss is the sum of the four cross-entropies
(two goals, relationship, comparison), minimised with AdamW (``learning_rate``, ``weight_decay``, gradient
clipping at 1) over ``epochs`` passes in shuffled mini-batches of ``batch_size``. Sequences of different
lengths are padded; the state stops updating after a sequence ends. Everything random flows from
``jax.random.key(seed)``, so training is deterministic given the seed.
"""

from __future__ import annotations

import functools
import zipfile
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from flatland_ppl.errors import CueModelError
from flatland_ppl.evaluation.cues.base import (
    HEADS,
    check_training_set,
    first_line,
    judgements,
    read_meta,
    target_arrays,
    training_labels,
    write_meta,
)
from flatland_ppl.evaluation.cues.features import cue_features
from flatland_ppl.evaluation.targets import GENERIC_LABELS, Judgement, Targets
from flatland_ppl.physics.stimulus import Stimulus


@dataclass(frozen=True)
class LSTMConfig:
    """Architecture and training settings of Cue-3.

    Defaults: 32 hidden units, 3-frame steps, 40 epochs of mini-batches of 32, AdamW with learning rate
    3e-3 and weight decay 1e-4 (about 20 s for 400 ten-second stimuli on 2 busy CPU cores).
    """

    hidden_size: int = 32
    stride: int = 3  # frames averaged into one step (3 frames = one decision at 30 fps)
    epochs: int = 40
    batch_size: int = 32
    learning_rate: float = 3e-3
    weight_decay: float = 1e-4

    def __post_init__(self):
        for name in ("hidden_size", "stride", "epochs", "batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise CueModelError(f"LSTM setting {name} must be an integer, got {value!r}")
        for name in ("learning_rate", "weight_decay"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise CueModelError(f"LSTM setting {name} must be a number, got {value!r}")
        for name in ("hidden_size", "stride", "epochs", "batch_size", "learning_rate"):
            if not getattr(self, name) > 0:
                raise CueModelError(f"LSTM setting {name} must be positive, got {getattr(self, name)!r}")
        if self.weight_decay < 0:
            raise CueModelError(f"LSTM setting weight_decay must be >= 0, got {self.weight_decay!r}")


def pool_frames(features: np.ndarray, stride: int) -> np.ndarray:
    """Average (A, F, D) cues over consecutive windows of ``stride`` frames: (A, max(1, F // stride), D)."""
    a, f, d = features.shape
    n = max(1, f // stride)
    width = min(stride, f)
    return features[:, :n * width].reshape(a, n, width, d).mean(axis=2)


def _pad(sequences: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Stack (2, T_i, D) sequences into (N, 2, T, D) float32 zero-padded and a (N, T) bool mask."""
    t = max(s.shape[1] for s in sequences)
    x = np.zeros((len(sequences), 2, t, sequences[0].shape[2]), dtype=np.float32)
    mask = np.zeros((len(sequences), t), dtype=bool)
    for i, s in enumerate(sequences):
        x[i, :, :s.shape[1]] = s
        mask[i, :s.shape[1]] = True
    return x, mask


class CueLSTM(eqx.Module):
    """A shared LSTM encoder with goal, relationship and comparison heads."""

    cell: eqx.nn.LSTMCell
    goal: eqx.nn.Linear
    relationship: eqx.nn.MLP
    comparison: eqx.nn.MLP

    def __init__(self, n_inputs: int, hidden: int, *, key, n_goal_labels: int = HEADS["goal"]):
        k = jax.random.split(key, 4)
        dtype = jnp.float32  # explicit, as other modules switch jax to 64-bit defaults
        self.cell = eqx.nn.LSTMCell(n_inputs, hidden, dtype=dtype, key=k[0])
        self.goal = eqx.nn.Linear(hidden, n_goal_labels, dtype=dtype, key=k[1])
        self.relationship = eqx.nn.MLP(2 * hidden, HEADS["relationship"], hidden, 1, dtype=dtype, key=k[2])
        self.comparison = eqx.nn.MLP(2 * hidden, HEADS["comparison"], hidden, 1, dtype=dtype, key=k[3])

    def encode(self, x, mask):
        """Final hidden state (H,) of one sequence x (T, D) with valid steps ``mask`` (T,)."""
        def step(state, inputs):
            xt, valid = inputs
            new = self.cell(xt, state)
            return jax.tree.map(lambda n, o: jnp.where(valid, n, o), new, state), None

        zeros = jnp.zeros(self.cell.hidden_size, dtype=x.dtype)
        (h, _), _ = jax.lax.scan(step, (zeros, zeros), (x, mask))
        return h

    def __call__(self, x, mask):
        """Logits of one stimulus x (2, T, D): goal (2, 12), relationship (3,), comparison (3,)."""
        h = jax.vmap(self.encode, in_axes=(0, None))(x, mask)
        pair = h.reshape(-1)
        return jax.vmap(self.goal)(h), self.relationship(pair), self.comparison(pair)


@eqx.filter_jit
def _batch_probabilities(net: CueLSTM, x, mask):
    return tuple(jax.nn.softmax(v, axis=-1) for v in jax.vmap(net)(x, mask))


def _probabilities(net: CueLSTM, x: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, ...]:
    """Head probabilities (N, 2, 12), (N, 3), (N, 3) of padded inputs, renormalised in float64."""
    with jax.enable_x64(False):
        probs = _batch_probabilities(net, jnp.asarray(x, dtype=jnp.float32), jnp.asarray(mask))
    return tuple(p / p.sum(axis=-1, keepdims=True) for p in (np.asarray(q, dtype=float) for q in probs))


@functools.lru_cache(maxsize=16)
def _optimiser(learning_rate: float, weight_decay: float) -> optax.GradientTransformation:
    """AdamW with gradient clipping; cached so that the jitted update is compiled once per setting."""
    return optax.chain(optax.clip_by_global_norm(1.0), optax.adamw(learning_rate, weight_decay=weight_decay))


def _loss(net: CueLSTM, x, mask, goal, relationship, comparison):
    """Summed cross-entropies of a batch, averaged over stimuli."""
    g, r, c = jax.vmap(net)(x, mask)
    ce = optax.softmax_cross_entropy_with_integer_labels
    return ce(g, goal).sum(-1).mean() + ce(r, relationship).mean() + ce(c, comparison).mean()


@eqx.filter_jit
def _update(net: CueLSTM, opt_state, batch, optimiser):
    loss, grads = eqx.filter_value_and_grad(_loss)(net, *batch)
    updates, opt_state = optimiser.update(grads, opt_state, eqx.filter(net, eqx.is_array))
    return eqx.apply_updates(net, updates), opt_state, loss


def train_network(x: np.ndarray, mask: np.ndarray, labels, config: LSTMConfig, *, seed: int,
                  progress: bool = True, n_goal_labels: int = HEADS["goal"]) -> tuple[CueLSTM, np.ndarray]:
    """Fit a fresh network to x (N, 2, T, D), mask (N, T) and ``TargetArrays`` labels; return (net, losses).

    ``losses`` (epochs,) is the mean training loss per epoch. Runs in 32-bit mode whatever the global jax
    setting (``flatland_ppl.gspi.contraction`` switches 64-bit on), so that the result depends on the seed alone.
    """
    with jax.enable_x64(False):
        return _train(x, mask, labels, config, seed=seed, progress=progress, n_goal_labels=n_goal_labels)


def _train(x, mask, labels, config: LSTMConfig, *, seed: int, progress: bool,
           n_goal_labels: int) -> tuple[CueLSTM, np.ndarray]:
    from tqdm import tqdm

    init_key, shuffle_key = jax.random.split(jax.random.key(seed))
    net = CueLSTM(x.shape[-1], config.hidden_size, key=init_key, n_goal_labels=n_goal_labels)
    optimiser = _optimiser(config.learning_rate, config.weight_decay)
    opt_state = optimiser.init(eqx.filter(net, eqx.is_array))
    data = (jnp.asarray(x, dtype=jnp.float32), jnp.asarray(mask), *(jnp.asarray(v, dtype=jnp.int32) for v in labels))
    n = x.shape[0]
    losses = []
    bar = tqdm(range(config.epochs), desc="cue3 lstm", unit="epoch", disable=not progress)
    for epoch in bar:
        order = jax.random.permutation(jax.random.fold_in(shuffle_key, epoch), n)
        total = 0.0
        for start in range(0, n, config.batch_size):
            idx = order[start:start + config.batch_size]
            net, opt_state, loss = _update(net, opt_state, tuple(d[idx] for d in data), optimiser)
            total += float(loss) * len(idx)
        losses.append(total / n)
        bar.set_postfix(loss=f"{losses[-1]:.3f}")
    return net, np.array(losses)


class LSTMCueModel:
    """Cue-3: an LSTM over standardised, pooled per-frame cues with goal, relationship and comparison heads."""

    kind = "lstm"

    def __init__(self, config: LSTMConfig = LSTMConfig(), *, net=None, mean: np.ndarray | None = None,
                 scale: np.ndarray | None = None, goal_labels=GENERIC_LABELS):
        self.config, self.net, self.mean, self.scale = config, net, mean, scale
        self.goal_labels = tuple(goal_labels)  # the label set of its goal head (set by fitting)
        self.losses: np.ndarray | None = None

    def _sequences(self, features: Sequence[np.ndarray]) -> list[np.ndarray]:
        return [pool_frames(np.asarray(f, dtype=float), self.config.stride) for f in features]

    def fit_features(self, features: Sequence[np.ndarray], targets: Sequence[Targets], *, seed: int,
                     progress: bool = True) -> LSTMCueModel:
        check_training_set(features, targets)
        self.goal_labels = training_labels(targets)
        seqs = self._sequences(features)
        stacked = np.concatenate([s.reshape(-1, s.shape[-1]) for s in seqs])
        self.mean = stacked.mean(axis=0)
        std = stacked.std(axis=0)
        self.scale = np.where(std > 1e-12, std, 1.0)
        x, mask = _pad([(s - self.mean) / self.scale for s in seqs])
        self.net, self.losses = train_network(x, mask, target_arrays(targets), self.config, seed=seed,
                                              progress=progress, n_goal_labels=len(self.goal_labels))
        return self

    def fit(self, stimuli: Sequence[Stimulus], targets: Sequence[Targets], *, seed: int,
            progress: bool = True) -> LSTMCueModel:
        return self.fit_features([cue_features(s) for s in stimuli], targets, seed=seed, progress=progress)

    def judge_features(self, features: Sequence[np.ndarray]) -> list[Judgement]:
        if self.net is None:
            raise CueModelError("the cue model is not fitted")
        sequences = self._sequences(features)
        if any(seq.shape[-1] != self.mean.shape[0] for seq in sequences):
            raise CueModelError(f"{getattr(self, 'source', 'cue model')}: fitted on {self.mean.shape[0]} cues per "
                                f"frame; these stimuli give {sequences[0].shape[-1]} (a scene with another number "
                                "of objects, or a corrupt model)")
        x, mask = _pad([(s - self.mean) / self.scale for s in sequences])
        return judgements(*_probabilities(self.net, x, mask))

    def predict(self, stim: Stimulus) -> Judgement:
        return self.judge_features([cue_features(stim)])[0]

    def save(self, directory: str | Path) -> Path:
        if self.net is None:
            raise CueModelError("the cue model is not fitted")
        directory = Path(directory)
        write_meta(directory, self.kind, {"config": asdict(self.config), "n_inputs": int(self.mean.shape[0]),
                                          "goal_labels": list(self.goal_labels)})
        np.savez(directory / "scaler.npz", mean=self.mean, scale=self.scale)
        eqx.tree_serialise_leaves(directory / "weights.eqx", self.net)
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> LSTMCueModel:
        meta = read_meta(directory, cls.kind)
        directory = Path(directory)
        try:
            config = LSTMConfig(**meta["config"])
            n_inputs = int(meta["n_inputs"])
            goal_labels = tuple(str(x) for x in meta.get("goal_labels", GENERIC_LABELS))  # 12 before 0.3
            with np.load(directory / "scaler.npz", allow_pickle=False) as data:
                mean, scale = data["mean"], data["scale"]
            if mean.shape != (n_inputs,) or scale.shape != (n_inputs,):
                raise CueModelError("scaler shapes do not match n_inputs")
            skeleton = CueLSTM(n_inputs, config.hidden_size, key=jax.random.key(0), n_goal_labels=len(goal_labels))
            net = eqx.tree_deserialise_leaves(directory / "weights.eqx", skeleton)
        except (OSError, EOFError, KeyError, TypeError, ValueError, RuntimeError, zipfile.BadZipFile) as exc:
            raise CueModelError(f"{directory}: corrupt cue model ({first_line(exc)})") from None
        model = cls(config, net=net, mean=mean, scale=scale, goal_labels=goal_labels)
        model.source = directory  # named in its errors
        return model


__all__ = ["CueLSTM", "LSTMConfig", "LSTMCueModel", "pool_frames", "train_network"]
