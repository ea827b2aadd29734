# vineprune: `make mission` and `make test` each set up everything they need on a fresh Debian machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
REPORT ?= reports/latest
SEED ?= 0

.PHONY: mission test bench model lint system-deps clean

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "vineprune needs Python >= 3.11 (set PYTHON=...)")'
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --no-cache-dir -e ".[ros,dev]"
	@touch $(STAMP)

system-deps:
	@bash scripts/system-deps.sh

mission: system-deps $(STAMP)
	@# a report directory takes one mission: the latest replaces the report before it (and nothing that is no report)
	if [ -f "$(REPORT)/events.jsonl" ]; then rm -rf -- "$(REPORT)"; fi
	$(VENV)/bin/vineprune mission --seed $(SEED) --report $(REPORT) || [ $$? -eq 3 ]  # 3: ran to its end, with misses

PACKAGES := core cli bench mission trees behaviours perception planning hardware sim_hw

# The suite on every core (pytest-xdist; the tests of one xdist_group share a worker and its fixtures), then the
# tests marked serial alone: they time real-time threads, DDS and signals in wall time, which a busy neighbour would
# make flaky. `pytest` alone runs everything in one process.
TEST_WORKERS ?= auto
test: system-deps $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m mypy $(PACKAGES)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup -m "not serial"
	$(PY) -m pytest -m serial

bench: system-deps $(STAMP)
	$(VENV)/bin/vineprune bench render --json
	$(VENV)/bin/vineprune bench seg --json $$(test -f $(MODEL) && echo --model $(MODEL))
	$(VENV)/bin/vineprune bench planning --cases 200 --seed 0 --json
	$(VENV)/bin/vineprune bench fusion --regions 20 --seed 0 --json
	$(VENV)/bin/vineprune bench mission --vines 10 --seed 0 --json
	$(VENV)/bin/vineprune bench recorder --runs 3 --json

# The organ network's CPU configuration, trained from scratch on renders of seeds 0 (train) and 1 (held out), seeded:
# the same machine and thread count give the same file. Not part of `make test` (the tests train tiny ones).
MODEL ?= models/organs-cpu.pt
MODEL_STEPS ?= 1300
model: system-deps $(STAMP) $(MODEL)
$(MODEL):
	mkdir -p $(dir $(MODEL))
	$(VENV)/bin/vineprune dataset synth --out build/seg/train --n 400 --seed 0
	$(VENV)/bin/vineprune dataset synth --out build/seg/val --n 60 --seed 1
	$(VENV)/bin/vineprune seg train --data build/seg/train --val build/seg/val --out $(MODEL).partial --steps $(MODEL_STEPS) \
		--seed 0 --threads 2 --device cpu $$(test -f $(MODEL).partial && echo --resume)
	mv $(MODEL).partial $(MODEL)

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m mypy $(PACKAGES)

clean:
	rm -rf $(VENV) reports .pytest_cache .ruff_cache
