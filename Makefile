# Two commands do all the set-up on a fresh machine:
#   make demo   creates .venv if missing, installs, runs the main job
#   make test   creates .venv if missing, installs, runs lint and the test suite
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-dev
OUT    ?= out

.PHONY: demo experiment test lint bench install clean

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip

$(STAMP): pyproject.toml | $(VENV)/bin/python
	$(PY) -m pip install -e ".[dev]"
	$(PY) -m morphgym.warmup
	touch $@

$(VENV)/.installed-bench: $(STAMP)
	$(PY) -m pip install -e ".[dev,bench]"
	touch $@

install: $(STAMP)

# the package demo, then the lqr and pid controllers (on MorphingGullWing-v1) and the
# shipped antisymmetric PPO learned from scratch on v1 (when present; on its own env
# settings: rate actions at 10 Hz, 35 s episodes) over the default turns, with the
# strict criterion: table in $(OUT)/agents/table.txt, one episode figure per agent beside it
DEMO_MODEL := agents/pretrained/ppo_antisymmetric_v1.zip
demo: $(STAMP)
	$(PY) -m morphgym.demo --out $(OUT)
	mkdir -p $(OUT)/agents
	$(PY) eval.py $(if $(wildcard $(DEMO_MODEL)),--model $(DEMO_MODEL)) --controller lqr \
		--controller pid --episodes 5 --seed 100000 --env-kwargs actuation=antisymmetric \
		--json $(OUT)/agents/eval.json --plots $(OUT)/agents > $(OUT)/agents/table.txt
	cat $(OUT)/agents/table.txt

# the controller-vs-learned comparison (scripts/experiment.py): trains the missing runs
# (3 seeds per RL row), evaluates everything, writes agents/results/*.json and table.md
experiment: $(STAMP)
	$(PY) scripts/experiment.py --train

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# the suite on every core (pytest-xdist; TEST_JOBS=0 runs it in one process)
TEST_JOBS ?= auto
test: $(STAMP) lint
	$(PY) -m pytest tests -n $(TEST_JOBS)

# no thread variables: the benchmarks measure what a user gets with the defaults;
# bench/report.py then writes docs/performance.md from their JSON (and bench/results/)
bench: $(VENV)/.installed-bench
	$(PY) bench/vlm.py --json $(OUT)/bench_vlm.json
	$(PY) bench/sim.py --json $(OUT)/bench_sim.json
	$(PY) bench/env.py --json $(OUT)/bench_env.json
	$(PY) bench/report.py --bench-dir $(OUT)

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info
