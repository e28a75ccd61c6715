# Two commands: `make test` and `make demo` each set up .venv when missing, install, and run.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
KERNELS := $(VENV)/.kernels
BYTECODE := $(VENV)/.bytecode
SOURCES := $(shell find rasmc_offboard sim_bridge -name '*.py')

.PHONY: test demo lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# The plants' kernels compiled ahead of time (sim_bridge/compiled.py): each process that steps a plant then
# starts 0.25-0.5 s sooner (docs/speed.md). Without a C compiler it says so, and the plants use Numba's JIT.
$(KERNELS): $(STAMP) sim_bridge/kernels.py sim_bridge/compiled.py
	$(BIN)/python -m sim_bridge.compiled
	touch $(KERNELS)

# Our own modules' bytecode. pip writes it for what it installs, but not for an editable install, and where
# PYTHONDONTWRITEBYTECODE is set (CI here) each process that imports the node or the bridge compiled about 50
# modules from source, 0.15 s of every start (docs/speed.md). Python checks each file's timestamp, so a
# stale one is never used; this rule rewrites what changed.
$(BYTECODE): $(STAMP) $(SOURCES)
	$(BIN)/python -m compileall -q rasmc_offboard sim_bridge
	touch $(BYTECODE)

test: $(KERNELS) $(BYTECODE)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup

demo: $(KERNELS) $(BYTECODE)
	$(BIN)/python -m rasmc_offboard.lab.demo

bench: $(KERNELS) $(BYTECODE)
	$(BIN)/rasmc-offboard bench --json out/bench.json

.PHONY: results
results: $(KERNELS) $(BYTECODE)
	$(BIN)/python -m rasmc_offboard.lab.results_doc

# Opt-in, not part of `make test` or .ci/run: the node against real ArduCopter and PX4 SITL, in real
# time (about 20 min). ARDUPILOT_DIR and PX4_DIR name the built trees; a missing one skips its tests
# and says how to build it (docs/real-sitl.md). Run it in its own network namespace on a shared machine.
.PHONY: test-real-sitl
# ARGS: more pytest options, e.g. ARGS="-k node_that_dies -rP" (-rP shows what passed tests printed)
test-real-sitl: $(KERNELS) $(BYTECODE)
	$(BIN)/python -m pytest -v -rs $(ARGS) tests_real_sitl

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache sim_bridge/_aot

# --- the onboard service (docs/deployment.md) -------------------------------------------------
# Paths and the user are the unit's (systemd/rasmc-offboard.service): change them together.
PREFIX := /opt/rasmc-offboard
ETCDIR := /etc/rasmc-offboard
UNITDIR := /etc/systemd/system
SERVICE_USER := rasmc
EXTRAS ?= mavsdk

.PHONY: check-unit install

# systemd-analyze verify (clean: no warning at all) and the security exposure (<= 3.0).
check-unit:
	sh scripts/check_unit.sh systemd/rasmc-offboard.service

# As root on Raspberry Pi OS / Ubuntu (Python 3.11+ with venv: apt install python3-venv).
# Installs; enables and starts nothing. Files already in $(ETCDIR) are kept.
install:
	@test "$$(id -u)" -eq 0 || { echo "make install: run as root: sudo make install"; exit 1; }
	test -x $(PREFIX)/bin/python || $(PYTHON) -m venv $(PREFIX)
	$(PREFIX)/bin/python -m pip install --quiet --upgrade pip
	$(PREFIX)/bin/python -m pip install --quiet '$(CURDIR)$(if $(EXTRAS),[$(EXTRAS)])'
	install -D -m 0644 docs/deployment.md $(PREFIX)/share/doc/rasmc-offboard/deployment.md
	id -u $(SERVICE_USER) >/dev/null 2>&1 || useradd --system --user-group --groups dialout \
		--home-dir /nonexistent --no-create-home --shell /usr/sbin/nologin $(SERVICE_USER)
	install -d -m 0750 -o root -g $(SERVICE_USER) $(ETCDIR) $(ETCDIR)/scenarios
	test -e $(ETCDIR)/config.yaml || install -m 0640 -o root -g $(SERVICE_USER) config/f450.yaml $(ETCDIR)/config.yaml
	for f in config/scenarios/*.yaml; do test -e $(ETCDIR)/scenarios/$${f##*/} || \
		install -m 0640 -o root -g $(SERVICE_USER) $$f $(ETCDIR)/scenarios/; done
	test -e $(ETCDIR)/env || printf '%s\n' \
		'# Read by rasmc-offboard.service; see $(PREFIX)/share/doc/rasmc-offboard/deployment.md' \
		'#RASMC_CONNECT=serial:///dev/serial0:921600' \
		'#RASMC_CONFIG=$(ETCDIR)/config.yaml' \
		'#RASMC_SCENARIO=$(ETCDIR)/scenarios/hover.yaml' \
		'#RASMC_ARGS=--controller rasmc' >$(ETCDIR)/env
	install -m 0644 systemd/rasmc-offboard.service $(UNITDIR)/rasmc-offboard.service
	systemctl daemon-reload
	@echo
	@echo "Installed. Next:"
	@echo "  sudoedit $(ETCDIR)/env $(ETCDIR)/config.yaml   # the link, the vehicle profile"
	@echo "  sudo systemctl enable --now rasmc-offboard"
	@echo "  journalctl -u rasmc-offboard -f"
