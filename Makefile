# Flatland-PPL: `make demo` sets up and runs the main job; `make test` sets up and runs the tests.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-all bench setup clean figures

$(STAMP): pyproject.toml setup.py physics/native_build.py $(wildcard physics/native/*.c physics/native/*.h)
	@test -x $(PY) || "$$(tools/find-python)" -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/flatland demo --out demo_output

test: $(STAMP)
	$(PY) -m pytest -q

test-all: $(STAMP)
	$(PY) -m pytest -q -m ''

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) demo_output *.egg-info

figures: $(STAMP)
	$(VENV)/bin/flatland demo --out docs/demo
	$(VENV)/bin/flatland infer docs/demo/stimulus.npz --method smc --out docs/demo/smc
	$(VENV)/bin/flatland infer docs/demo/stimulus.npz --model models/gspi_continuous.py --method smc --out docs/demo/continuous
