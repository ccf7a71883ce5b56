# vehicle_sim: `make demo` (live demo) and `make test` (whole suite), from a fresh clone.
# Setup is idempotent: pip runs again only when setup.py / setup.cfg / pyproject.toml /
# package.xml change (stamp file), so a second run starts straight away. The interface
# packages the ROS wheels lack (interfaces/: tf2_msgs, ackermann_msgs, autoware_control_msgs)
# are built into the venv once, and again only when their .msg files change (second stamp).
# Everything that starts DDS participants runs under tools/hermetic (loopback only).

PYTHON  ?= python3
VENV    ?= .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.installed-stamp
IFACE_STAMP := $(VENV)/.interfaces-stamp
IFACE_SRC := interfaces/packages.yaml tools/build_interfaces.py $(wildcard interfaces/*/msg/*.msg)
HERMETIC := sh tools/hermetic
EXTRAS  := ros,msgbuild,plot,test,fast

.PHONY: all setup sysdeps demo test test-stress clean

# The suite runs on TEST_WORKERS pytest-xdist workers (one DDS domain each, test/conftest.py),
# work-stealing so the long validation runs do not leave a worker idle; the 10 slowest tests
# are listed at the end.
TEST_WORKERS ?= 2
PYTEST_ARGS := -q -n $(TEST_WORKERS) --dist worksteal --durations=10

all: test

setup: $(STAMP) $(IFACE_STAMP)

# System tools the setup and tools/hermetic need; installed only if missing, only as root
# (CI runs as root on a fresh Debian 12). cmake, a C/C++ compiler and the Python headers build
# the interface packages.
sysdeps:
	@missing=""; \
	command -v ip >/dev/null 2>&1 || missing="$$missing iproute2"; \
	command -v unshare >/dev/null 2>&1 || missing="$$missing util-linux"; \
	$(PYTHON) -c 'import ensurepip, venv' >/dev/null 2>&1 || missing="$$missing python3-venv"; \
	command -v cmake >/dev/null 2>&1 || missing="$$missing cmake"; \
	command -v c++ >/dev/null 2>&1 || missing="$$missing g++"; \
	$(PYTHON) -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' \
	    || missing="$$missing python3-dev"; \
	if [ -n "$$missing" ]; then \
	    if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	        echo "installing:$$missing"; \
	        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	    else \
	        echo "warning: missing system packages:$$missing (install them as root)" >&2; \
	    fi; \
	fi

$(PY):
	@$(MAKE) --no-print-directory sysdeps
	$(PYTHON) -m venv $(VENV)

$(STAMP): setup.py setup.cfg pyproject.toml package.xml | $(PY)
	@$(MAKE) --no-print-directory sysdeps
	$(PY) -m pip install -q --upgrade 'setuptools>=70.1' wheel
	$(PY) -m pip install -q -e '.[$(EXTRAS)]'
	@echo "compiling the model kernels (numba cache, once)"
	@$(PY) -c "from vehicle_sim.model import VehicleModel; VehicleModel('sedan_macpherson').step()"
	@touch $@

$(IFACE_STAMP): $(IFACE_SRC) | $(STAMP)
	@$(MAKE) --no-print-directory sysdeps
	$(PY) tools/build_interfaces.py
	@touch $@

demo: setup
	@if [ -f vehicle_sim/demo.py ]; then \
	    $(HERMETIC) --keep-discovery $(PY) -m vehicle_sim.demo; \
	else \
	    echo "vehicle_sim/demo.py does not exist yet. What is installed:"; \
	    echo "  commands: $$($(PY) -c 'from vehicle_sim.cli import available_commands as a; print(" ".join(a()) or "(none)")')"; \
	    echo "  scripts:  $(VENV)/bin/vehicle-sim, $(VENV)/bin/vehicle_sim_node"; \
	fi

test: setup
	$(HERMETIC) $(PY) -m pytest test $(PYTEST_ARGS)

# The whole suite three times in a row while another process keeps one core busy: the suite
# must not need an idle machine (tools/stress-test).
test-stress: setup
	$(HERMETIC) env PY=$(PY) sh tools/stress-test 3 $(PYTEST_ARGS)

clean:
	rm -rf build install log *.egg-info .pytest_cache
