"""The paper's cue-based baselines: Cue-1/Cue-2 (logistic regression on cue statistics) and Cue-3 (an LSTM)."""

from flatland_ppl.evaluation.cues.base import HEADS, accuracy
from flatland_ppl.evaluation.cues.features import TOUCH_TOLERANCE, cue_features, feature_names
from flatland_ppl.evaluation.cues.logistic import LogisticCueModel, chunk_statistics, fit_logistic, logistic_probs
from flatland_ppl.evaluation.cues.lstm import LSTMConfig, LSTMCueModel
from flatland_ppl.evaluation.cues.train import CUE_MODELS, load_cue_models, train_cue_models

__all__ = ["CUE_MODELS", "HEADS", "TOUCH_TOLERANCE", "LSTMConfig", "LSTMCueModel", "LogisticCueModel", "accuracy",
           "chunk_statistics", "cue_features", "feature_names", "fit_logistic", "load_cue_models", "logistic_probs",
           "train_cue_models"]
