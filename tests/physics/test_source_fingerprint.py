"""Which code computed a result: the source fingerprint, and the folders and caches that record it (a stimulus
folder of another generator, tables of another planner, judgements of another GSPI are never mixed in)."""

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest

from flatland_ppl.agents.generator import GENERATOR_CODE, GeneratorConfig, generate
from flatland_ppl.errors import SettingsError
from flatland_ppl.evaluation.batch import BatchError, run_batch
from flatland_ppl.physics.files import PACKAGE_ROOT, source_files, source_fingerprint

TINY = GeneratorConfig(duration=0.3, simulations=4, depth=2)


def _package_copy(tmp_path):
    root = tmp_path / "pkg"
    for part in ("agents", "physics"):
        shutil.copytree(PACKAGE_ROOT / part, root / part, symlinks=False,
                        ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    shutil.copy(PACKAGE_ROOT / "settings.py", root / "settings.py")
    return root


def test_the_fingerprint_changes_with_any_source_edit_and_only_then(tmp_path):
    root = _package_copy(tmp_path)
    parts = ("agents", "physics", "settings.py")
    first = source_fingerprint(parts, root)
    assert source_fingerprint.__wrapped__(parts, root) == first  # the same files, the same hash
    assert len(first) == 16 and int(first, 16) >= 0
    (root / "physics" / "notes.txt").write_text("not source")  # other files do not count
    assert source_fingerprint.__wrapped__(parts, root) == first
    world = root / "physics" / "native" / "world.c"
    world.write_text(world.read_text() + "\n/* a comment */\n")  # the C of the inner loop counts
    after_c = source_fingerprint.__wrapped__(parts, root)
    assert after_c != first
    (root / "agents" / "extra.py").write_text("")  # an added module counts
    assert source_fingerprint.__wrapped__(parts, root) not in (first, after_c)
    (root / "agents" / "extra.py").rename(root / "agents" / "extra2.py")  # so does a rename
    renamed = source_fingerprint.__wrapped__(parts, root)
    (root / "agents" / "extra2.py").rename(root / "agents" / "extra.py")
    assert renamed != source_fingerprint.__wrapped__(parts, root)


def test_the_fingerprint_covers_the_physics_c_and_every_planner_module():
    names = {p.relative_to(PACKAGE_ROOT).as_posix() for p in source_files(GENERATOR_CODE)}
    assert {"physics/native/world.c", "physics/native/search.c", "physics/world.py", "agents/generator.py",
            "agents/planner/mcts.py", "settings.py"} <= names
    assert not any("__pycache__" in n for n in names)


def test_a_missing_part_is_named():
    with pytest.raises(FileNotFoundError, match="no_such_wing: no such module or package"):
        source_fingerprint(("no_such_wing",))


def test_a_stimulus_folder_of_another_generator_version_is_refused(tmp_path):
    generate(tmp_path, n=1, seed=3, config=TINY, workers=1, progress=False)
    settings = tmp_path / "generator.json"
    recorded = json.loads(settings.read_text())
    assert recorded["code"] == source_fingerprint(GENERATOR_CODE)
    generate(tmp_path, n=1, seed=3, config=TINY, workers=1, progress=False)  # the same code resumes
    settings.write_text(json.dumps({**recorded, "code": "0123456789abcdef"}))
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(SettingsError, match=r"another version of the generator \(code 0123456789abcdef, this is "
                                            rf"code {recorded['code']}; see .*generator.json\); use another --out"):
        generate(tmp_path, n=2, seed=3, config=TINY, workers=1, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
    with pytest.raises(SettingsError, match="another version of the generator"):  # even with nothing left to do
        generate(tmp_path, n=1, seed=3, config=TINY, workers=1, progress=False)


def test_a_folder_from_before_the_code_was_recorded_loads_when_complete_and_is_refused_to_extend(tmp_path):
    generate(tmp_path, n=1, seed=3, config=TINY, workers=1, progress=False)
    settings = tmp_path / "generator.json"
    legacy = {k: v for k, v in json.loads(settings.read_text()).items() if k != "code"}
    settings.write_text(json.dumps(legacy))
    generate(tmp_path, n=1, seed=3, config=TINY, workers=1, progress=False)  # complete: nothing mixed
    with pytest.raises(SettingsError, match="a version from before the code was recorded"):
        generate(tmp_path, n=2, seed=3, config=TINY, workers=1, progress=False)
    assert not (tmp_path / "stim_00001.npz").exists()


def test_other_settings_are_still_named_as_settings(tmp_path):
    generate(tmp_path, n=1, seed=3, config=TINY, workers=1, progress=False)
    with pytest.raises(SettingsError, match="generated with other settings"):
        generate(tmp_path, n=1, seed=4, config=TINY, workers=1, progress=False)
    (tmp_path / "generator.json").write_text("[1, 2]")
    with pytest.raises(SettingsError, match="generated with other settings"):
        generate(tmp_path, n=1, seed=3, config=TINY, workers=1, progress=False)


def test_the_tables_cache_key_holds_the_code(monkeypatch):
    from flatland_ppl.agents.generator import generate_one
    from flatland_ppl.gspi import tables as tables_module
    from flatland_ppl.gspi.tables import TABLE_CODE, TableSettings, tables_key

    assert set(TABLE_CODE) >= {"physics", "agents", "gspi"}
    stim = generate_one(0, 3, TINY)
    settings = TableSettings()
    key = tables_key(stim, settings)
    assert tables_key(stim, settings) == key
    monkeypatch.setattr(tables_module, "source_fingerprint", lambda parts: "another version")
    assert tables_key(stim, settings) != key


def test_tables_cached_by_another_version_are_computed_again(tmp_path, monkeypatch):
    from flatland_ppl.agents.generator import generate_one
    from flatland_ppl.gspi import tables as tables_module
    from flatland_ppl.settings import Execution

    stim = generate_one(0, 3, TINY)
    settings = tables_module.TableSettings(budget=replace(tables_module.TableSettings().budget, simulations=4,
                                                          depth=2))
    execution = Execution(workers=1, cache_dir=tmp_path, progress=False)
    first = tables_module.compute_tables(stim, settings, execution)
    tables_module.wait_for_cache_writes()  # the cache is written in the background
    assert len(list(tmp_path.glob("tables_*.npz"))) == 1
    calls = []
    real = tables_module.run_step_jobs
    monkeypatch.setattr(tables_module, "run_step_jobs", lambda *a, **k: calls.append(1) or real(*a, **k))
    again = tables_module.compute_tables(stim, settings, execution)  # the same code: from the cache
    assert calls == [] and np.array_equal(again.distance, first.distance)
    monkeypatch.setattr(tables_module, "source_fingerprint", lambda parts: "another version")
    tables_module.compute_tables(stim, settings, execution)
    tables_module.wait_for_cache_writes()
    assert calls == [1] and len(list(tmp_path.glob("tables_*.npz"))) == 2


def test_a_results_folder_of_another_code_version_is_refused_and_says_so(tmp_path):
    def square(x):
        return {"x": x}

    run_batch(square, [("a", 1)], tmp_path, workers=1, progress=False, settings={"beta": 20, "gspi_code": "v1"})
    with pytest.raises(BatchError, match=r"other settings \(gspi_code differ, see .*batch.json; they came from "
                                         r"another version of the code\); use another output folder"):
        run_batch(square, [("a", 1)], tmp_path, workers=1, progress=False, settings={"beta": 20, "gspi_code": "v2"})
    with pytest.raises(BatchError, match=r"\(beta differ, see .*batch.json\); use another"):  # no such clause
        run_batch(square, [("a", 1)], tmp_path, workers=1, progress=False, settings={"beta": 10, "gspi_code": "v1"})


def test_an_evaluation_folder_records_the_code_its_judgements_come_from(tmp_path, monkeypatch):
    from flatland_ppl.evaluation import evaluate as ev

    generate(tmp_path / "test", n=1, seed=11, config=TINY, workers=1, progress=False)
    recorded = {}

    class Stop(Exception):
        pass

    def capture(fn, items, folder, *, settings, **kwargs):
        recorded.update(settings)
        raise Stop

    monkeypatch.setattr(ev, "_load_cue_models", lambda cues_dir: {})
    monkeypatch.setattr(ev, "check_held_out", lambda test, cues_dir: [])
    monkeypatch.setattr(ev, "run_batch", capture)
    with pytest.raises(Stop):
        ev.evaluate(tmp_path / "test", tmp_path / "cues", tmp_path / "out")
    assert recorded["gspi_code"] == source_fingerprint(ev.JUDGEMENT_CODE)
    assert {"physics", "agents", "gspi", "inference", "results", "evaluation"} <= set(ev.JUDGEMENT_CODE)
