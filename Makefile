# Flatland-PPL: `make demo` sets up and runs the main job; `make test` sets up and runs the tests.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
WEB := flatland_ppl/experiment/web
JSPSYCH := $(WEB)/node_modules/.package-lock.json

.PHONY: demo test test-all bench setup bytecode clean figures

$(STAMP): pyproject.toml setup.py physics/native_build.py $(wildcard physics/native/*.c physics/native/*.h)
	@test -x $(PY) || "$$(tools/find-python)" -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

# jsPsych 8 and its plugins for 'flatland experiment build', as package-lock.json pins them (needs Node.js and npm)
$(JSPSYCH): $(WEB)/package.json $(WEB)/package-lock.json
	@command -v npm >/dev/null || { echo "make: the experiment's jsPsych comes from npm: install Node.js and npm"; exit 1; }
	npm ci --prefix $(WEB) --no-audit --no-fund --loglevel=error
	@touch $(JSPSYCH)

# the project's bytecode, compiled ahead: an editable install compiles none, and where PYTHONDONTWRITEBYTECODE is
# set (as in many containers) every process, each worker included, compiled the sources again (0.7 s a command)
bytecode: $(STAMP)
	@$(PY) -m compileall -q flatland_ppl physics

setup: $(STAMP) $(JSPSYCH) bytecode

demo: setup
	$(VENV)/bin/flatland demo --out demo_output

# the experiment's browser test drives the system's Chromium (tools/ensure-chromium installs Debian's package)
test: setup
	chromium="$$(tools/ensure-chromium)" && FLATLAND_CHROMIUM="$$chromium" $(PY) -m pytest -q

test-all: setup
	chromium="$$(tools/ensure-chromium)" && FLATLAND_CHROMIUM="$$chromium" $(PY) -m pytest -q -m ''

bench: bytecode
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) demo_output *.egg-info $(WEB)/node_modules

figures: $(STAMP)
	$(VENV)/bin/flatland demo --out docs/demo
	$(VENV)/bin/flatland infer docs/demo/stimulus.npz --method smc --out docs/demo/smc
	$(VENV)/bin/flatland infer docs/demo/stimulus.npz --model models/gspi_continuous.py --method smc --out docs/demo/continuous
