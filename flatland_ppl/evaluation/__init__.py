"""Comparing judges in the paper's terms: the shared judgement form (``targets``), metrics (``metrics``),
the cue-based baselines (``cues/``), human responses (``humans``), the evaluation driver (``evaluate``),
resumable batch runs (``batch``) and simulation-based calibration (``calibration``).
"""
