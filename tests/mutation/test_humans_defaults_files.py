"""Simulated observers' documented defaults, and a synthetic response file that is UTF-8 with \\n line ends
whatever the machine's locale and line separator."""

import numpy as np

from flatland_ppl.evaluation import humans
from flatland_ppl.evaluation.targets import Judgement


def judgements(n=3):
    rng = np.random.default_rng(1)
    return {f"stim_{i:05d}": Judgement(rng.dirichlet(np.ones(12) * 0.5, size=2), rng.dirichlet(np.ones(3)),
                                       rng.dirichlet(np.ones(3))) for i in range(n)}


def test_simulated_observers_default_to_temperature_1_lapse_0_1_and_two_goals():
    source = judgements()
    default = humans.simulate_observers(source, n_subjects=6, seed=4)
    assert default == humans.simulate_observers(source, n_subjects=6, seed=4, temperature=1.0, lapse=0.1,
                                                max_goals=2)
    assert default != humans.simulate_observers(source, n_subjects=6, seed=4, temperature=2.0)


def test_the_response_file_is_utf8_with_newline_line_ends_on_any_machine(tmp_path, monkeypatch):
    real = humans.atomic_open

    def other_machine(path, mode="wb", **kwargs):  # where the locale is ASCII and text files end lines in \r\n
        if kwargs.get("encoding") is None:
            kwargs["encoding"] = "ascii"
        if kwargs.get("newline") is None:
            kwargs["newline"] = "\r\n"
        return real(path, mode, **kwargs)

    monkeypatch.setattr(humans, "atomic_open", other_machine)
    rows = [{"stimulus": "stim_00001", "subject": "s1", "agent": agent, "goals": ["ball → blue"],
             "relationship": "friendly", "strength": 1 - 2 * agent} for agent in (0, 1)]
    path = humans.write_human_csv(tmp_path / "out.csv", rows, comment="arrows → written by hand")
    data = path.read_bytes()
    assert b"\r" not in data
    assert data.decode("utf-8").split("\n")[:2] == ["# SYNTHETIC: arrows → written by hand", ",".join(humans.COLUMNS)]
    assert humans.load_human_csv(path).responses[0].stimulus == "stim_00001"
