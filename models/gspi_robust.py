"""GSPI's default model: the paper's hypothesis structure, with an observer that infers how noisy the motion is.

What it changes from the paper's model (``models/gspi.py``, kept for exact reproduction):

- **The observer's noise is inferred, not assumed.** ``beta`` (the sharpness of the physics kernel), the
  agents' ``action_temperature``, their ``lapse``, the ``objective_temperature`` of their choice between a
  personal and a social objective, and the ``force_scale`` of the world's pushes are latent sites over the
  levels below (uniform priors), enumerated exactly with the goals, strengths and relationships. The first
  four do not change the planner's tables, so they cost only the contraction; the force scale reuses the
  physics predictions the tables keep (``flatland_ppl.gspi.contraction.physics_distance``). Motion noisier
  than the paper's observer expects (agents that act more randomly, physics that differs from the
  observer's engine, a noisy recording) moves their posterior instead of making every deviation decisive
  evidence. The force scales are (1, 3), not a finer grid: with (1, 2, 4) a strength of 20 pushed twice as
  hard looks like 45, and strength becomes unidentifiable.
- **The physics kernel is a density over the observed state** (``kernel="laplace"``: K = beta^D exp(-beta d),
  D the state's dimensions), which a latent beta needs: the paper's exp(-beta d) always favours the
  smallest beta.
- **A social agent keeps its personal goal** (Eq. 1 with a weight on it: R_i = w R(s, g_i) + alpha_ij
  R(s, g_j) - C, w = 0.25), so its personal goal is identifiable and is no longer a free variable that hands
  help and hinder ten times the prior mass of any personal goal. The generator's social agents follow the
  same rule (``GeneratorConfig.social_own_weight``). With w = 1 a social agent pursued its own goal on about
  70 % of the steps and many helpers and hinderers were indistinguishable from neutral agents (relation
  accuracy .67 on 12 matched stimuli of the tuning seed); with w = 0.25 it was .92.
- **Each agent's mass is unknown to the observer** (``MASS_FACTORS``: 1/1.5, 1 or 1.5 times the nominal mass,
  ``MASS_PRIOR`` 1/4, 1/2, 1/4). A push of force f on a body m times heavier moves it like f / m, so on this
  geometric strength grid (ratio 1.5) hypothesis (f_k, m) reads the planner's tables at level k - log_1.5(m),
  clipped: no extra tables. The likelihood sums the masses out, so a body heavier or lighter than it looks is
  not read as a weaker or stronger agent (``benchmarks/robustness.py``: confident errors under perturbed
  physics 7.5 % -> 3.3 % on seed 2027, none of them a strength comparison).
- **A prior over the pair's social structure: at most one agent is social**, as the generator draws them.
  P(neutral pair) = P(friendly) = P(adversarial) = 1/3, and within a social pair either agent is the social
  one with P = 1/2 (``FIRST_ALPHA`` and the second agent's alpha conditional on the first's, below).

Use it as ``flatland infer STIMULUS`` (it is the default) or copy it and edit the levels or priors. A model file
is Python that runs with your rights. The contract is the one of ``models/gspi.py`` plus the noise levels
(``BETAS``, ``ACTION_TEMPERATURES``, ``LAPSES``, ``OBJECTIVE_TEMPERATURES``, ``FORCE_SCALES``: each a latent
site of that name, passed to the likelihood by keyword) and ``OBSERVER`` for the fields that stay fixed.
"""

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

from flatland_ppl import Observer

STRENGTHS = (20.0, 30.0, 45.0)
ALPHAS = (-1.0, 0.0, 1.0)
OBSERVER = Observer(kernel="laplace", own_weight_when_social=0.25)
BETAS = (10.0, 20.0, 40.0, 80.0)
ACTION_TEMPERATURES = (0.05, 0.3)
LAPSES = (0.05, 0.2)
OBJECTIVE_TEMPERATURES = (0.05, 0.5)
FORCE_SCALES = (1.0, 3.0)
MASS_FACTORS = (1 / 1.5, 1.0, 1.5)  # each agent's mass, as a factor of its nominal one (summed out)
MASS_PRIOR = (0.25, 0.5, 0.25)

ENUM = {"enumerate": "parallel"}
NEUTRAL = ALPHAS.index(0.0)
FIRST_ALPHA = jnp.array([1 / 6, 2 / 3, 1 / 6])  # hinder, neutral, help: the first agent social with P 1/3
SECOND_ALPHA_IF_FIRST_NEUTRAL = jnp.array([1 / 4, 1 / 2, 1 / 4])  # the second social with P 1/3 overall
SECOND_ALPHA_IF_FIRST_SOCIAL = jnp.eye(len(ALPHAS))[NEUTRAL]  # at most one social agent


def uniform(n):
    return dist.Categorical(probs=jnp.ones(n) / n)


def hypothesis_sites(likelihood):
    """Each agent's goal, strength and alpha sites (the pair at most one social agent); (goals, strengths, alphas)."""
    goals, strengths, alphas = [], [], []
    for k, name in enumerate(likelihood.agent_names):
        goals.append(numpyro.sample(f"goal_{name}", uniform(likelihood.n_goals), infer=ENUM))
        strengths.append(numpyro.sample(f"strength_{name}", uniform(len(STRENGTHS)), infer=ENUM))
        if k == 0:
            prior = FIRST_ALPHA
        else:
            first_neutral = (alphas[0] == NEUTRAL)[..., None]
            prior = jnp.where(first_neutral, SECOND_ALPHA_IF_FIRST_NEUTRAL, SECOND_ALPHA_IF_FIRST_SOCIAL)
        alphas.append(numpyro.sample(f"alpha_{name}", dist.Categorical(probs=prior), infer=ENUM))
    return goals, strengths, alphas


def model(likelihood):
    goals, strengths, alphas = hypothesis_sites(likelihood)
    noise = {"beta": numpyro.sample("beta", uniform(len(BETAS)), infer=ENUM),
             "action_temperature": numpyro.sample("action_temperature", uniform(len(ACTION_TEMPERATURES)),
                                                  infer=ENUM),
             "lapse": numpyro.sample("lapse", uniform(len(LAPSES)), infer=ENUM),
             "objective_temperature": numpyro.sample("objective_temperature", uniform(len(OBJECTIVE_TEMPERATURES)),
                                                     infer=ENUM),
             "force_scale": numpyro.sample("force_scale", uniform(len(FORCE_SCALES)), infer=ENUM)}
    numpyro.factor("trajectory", likelihood(goals, strengths, alphas, **noise))
