# quad_rbf_ipid: bootstrap a Python venv with ROS 2 Jazzy (rclpy from PyPI
# wheels), install this ament_python package into it, run tests and the demo.
#
#   make venv          create .venv, install requirements and this package
#   make test          run the test suite (fails if no test is collected)
#   make test-fast     the pure tier (pytest -m "not dds and not cli and not slow": no DDS, no processes; seconds)
#   make test-peers    the cross-check against RotorPy 3.0.0 (pytest -m peers) in its own venv, .venv-peers
#   make demo          run `quadsil demo`
#   make colcon-check  colcon build into a temporary dir (outside the repo)
#   make install-check the wheel into a new venv with only the ROS wheels; the installed executables run (doc/install.md)
#   make docs          the documentation site into site/ (mkdocs --strict, offline; doc/, mkdocs.yml)
#   make readme-figure regenerate doc/img/demo_comparison.png (the README's picture) from `quadsil demo`
#   make clean         remove .venv and build products
#
# Two ways of getting rclpy:
#   * default: a plain venv; rclpy and the messages come from the pinned
#     ros-jazzy-* wheels in requirements.txt (+ requirements.lock constraints).
#   * ROS_DISTRO=jazzy in the environment (a sourced /opt/ros/jazzy): the venv
#     is created with --system-site-packages from the distro's python3 (the
#     interpreter the system rclpy was built for), and no ros-* wheels and no
#     numpy are installed, so the system rclpy, messages and numpy are used.
#     requirements.lock is not applied there either: it pins transitive
#     packages (numpy, EmPy, ...) that must come from the distro.
#
# The package is installed with a normal (non-editable) `pip install --no-deps
# .`, because an editable install does not lay out data_files (ament index
# marker, share/, lib/quad_rbf_ipid launchers) the way ament needs.  It is
# re-installed whenever a source file, or a source directory (a file added or
# removed), is newer than the stamp $(VENV)/.installed.

SHELL := /bin/bash
.DEFAULT_GOAL := test

VENV ?= .venv
VENV_PY := $(VENV)/bin/python
PIP := $(VENV_PY) -m pip
# pip's "a new release of pip is available" notice is noise in every make venv: not shown
export PIP_DISABLE_PIP_VERSION_CHECK := 1

ifeq ($(ROS_DISTRO),jazzy)
  # Sourced ROS 2 Jazzy: the distro's python3 (3.12 on Ubuntu 24.04).
  PYTHON ?= python3
  VENV_FLAGS := --system-site-packages
  # Drop ros-* wheels and numpy (ABI-coupled with the system rclpy/messages).
  REQ_FILTER := grep -viE '^(ros-|numpy([^a-z0-9_.-]|$$))'
  REQ_CONSTRAINTS :=
else
  # Interpreter used to create the venv: python3.11 if it runs, else python3
  # (checked by running it: a pyenv shim can exist without its version).
  PYTHON ?= $(shell for p in python3.11 python3; do "$$p" -c '' 2>/dev/null && command -v "$$p" && break; done)
  VENV_FLAGS :=
  REQ_FILTER := cat
  REQ_CONSTRAINTS := -c requirements.lock
endif

# Environment for anything that talks ROS: find this package through the
# ament index of the venv, keep DDS discovery on this machine.
# (ROS_LOCALHOST_ONLY is deprecated in Jazzy and makes rcl print warnings;
# ROS_AUTOMATIC_DISCOVERY_RANGE is its replacement.)
ROS_ENV := AMENT_PREFIX_PATH="$(abspath $(VENV))$(if $(AMENT_PREFIX_PATH),:$(AMENT_PREFIX_PATH))" \
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

# Everything that ends up in the installed package.
PKG_DIRS := quad_rbf_ipid sim_node config launch resource
PKG_SOURCES := setup.py setup.cfg package.xml \
	$(shell find $(PKG_DIRS) -name __pycache__ -prune -o \( -type d -o -name '*.py' -o -name '*.yaml' -o -name '*.xml' -o -name '*.json' -o -name '*.rviz' -o -path 'resource/*' \) -print 2>/dev/null)

.PHONY: venv test test-fast test-peers demo colcon-check install-check docs readme-figure clean

venv: $(VENV)/.installed

# 1. the interpreter and the bare venv
$(VENV)/.created:
	@v=$$("$(PYTHON)" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null) || { \
	  echo "error: cannot run Python interpreter '$(PYTHON)' (default: python3.11, else python3); set PYTHON=/path/to/python3.11" >&2; exit 1; }; \
	case "$$v" in 3.11|3.12) ;; *) \
	  echo "error: $(PYTHON) is Python $$v; the pinned ROS 2 Jazzy wheels need Python 3.11 or 3.12 (3.11 recommended); set PYTHON=/path/to/python3.11" >&2; exit 1;; esac
	"$(PYTHON)" -m venv $(VENV_FLAGS) $(VENV)
	@# keep colcon from crawling into the venv (share/*/package.xml of ROS wheels)
	touch $(VENV)/COLCON_IGNORE
	touch $@

# 2. third-party requirements (pinned; resolved for Python 3.11)
#    Ray (an optional extra for users) is installed too, so the suite's
#    local-Ray reproducibility test runs instead of skipping.
#    The documentation site's tools (requirements-docs.txt) too, for `make docs`.
$(VENV)/.deps: $(VENV)/.created requirements.txt requirements-ray.txt requirements-docs.txt requirements.lock
	$(REQ_FILTER) requirements.txt > $(VENV)/requirements.txt
	$(PIP) install -r $(VENV)/requirements.txt -r requirements-ray.txt -r requirements-docs.txt $(REQ_CONSTRAINTS)
	touch $@

# 3. this package (non-editable); stale build/lib would leak deleted modules
#    into the wheel, so it is removed first.  --use-pep517: a wheel build even where the venv has no
#    `wheel` package (pip would fall back to `setup.py install`, which follows setup.cfg's colcon
#    install_scripts and leaves no .venv/bin/quadsil: `make demo` failed from a fresh clone).
#    Then the compiled kernel is built ahead of time (numba.pycc, ~10 s) so a headless run needs
#    no numba import (sim_node/experiments/kernel_aot.py); if that fails, numba's JIT serves.  The same
#    command fills numba's cache with every JIT entry point a command uses (one-core and parallel;
#    ~30 s the first time), so no user command compiles on first use.
$(VENV)/.installed: $(VENV)/.deps $(PKG_SOURCES)
	rm -rf build/lib build/bdist.* quad_rbf_ipid.egg-info
	$(PIP) install --no-deps --force-reinstall --use-pep517 .
	cd $(VENV) && ./bin/python -m sim_node.experiments.kernel_aot || true
	touch $@

# pytest's own exit codes are passed through, including 5 (no tests
# collected), so a run that collects nothing fails instead of passing.
# Two lanes side by side (test/conftest.py, LANE_MODULE_SECONDS): lane 0 = half of -m dds, the
# modules with realtime loops first (output live); lane 1 = -m "not dds" (the pure tier and the
# headless commands, `cli`: CPU work of about 100 s), then the other half of -m dds on domain ids
# + 100 (output after).  The dds tier alone took 286 s (2026-12-15); the two lanes 3.5 min.  Any
# of the three failing fails the target.
test: venv
	@t=$$(mktemp -d); \
	( $(ROS_ENV) $(VENV_PY) -m pytest test -q -m "not dds" --basetemp="$$t/pure"; p=$$?; \
	  QUAD_TEST_LANE=1/2 QUAD_TEST_DOMAIN_OFFSET=100 $(ROS_ENV) $(VENV_PY) -m pytest test -q -m dds \
	    --basetemp="$$t/dds1"; d=$$?; echo "$$p $$d" > "$$t/lane1.rc" ) > "$$t/lane1.log" 2>&1 & lane1=$$!; \
	QUAD_TEST_LANE=0/2 $(ROS_ENV) $(VENV_PY) -m pytest test -q -m dds --basetemp="$$t/dds0"; d0=$$?; \
	wait $$lane1; echo "--- lane 1: pure tier (-m 'not dds'), then dds tier, lane 1 ---"; cat "$$t/lane1.log"; \
	read p d1 < "$$t/lane1.rc"; rm -rf "$$t"; \
	echo "make test: pure tier exit $$p, dds tier exit $$d0 (lane 0) and $$d1 (lane 1)"; \
	echo "make test: the RotorPy cross-check (-m peers) skips here without RotorPy in .venv; make test-peers runs it"; \
	[ $$p -eq 0 ] && [ $$d0 -eq 0 ] && [ $$d1 -eq 0 ]

# the pure tier: tests that start no DDS participant and no process (conftest.py enforces it)
# and are not marked slow (seconds each)
test-fast: venv
	$(ROS_ENV) $(VENV_PY) -m pytest test -q -m "not dds and not cli and not slow"

# The peer simulator (RotorPy, requirements-peers.txt) in a venv of its own that also sees .venv's packages.
PEERS_VENV ?= .venv-peers
PEERS_PY := $(PEERS_VENV)/bin/python
$(PEERS_VENV)/.installed: $(VENV)/.deps requirements-peers.txt
	rm -rf $(PEERS_VENV)
	"$(PYTHON)" -m venv $(VENV_FLAGS) $(PEERS_VENV)
	$(VENV_PY) -c 'import sysconfig; p = sysconfig.get_paths(); print(p["purelib"]); print(p["platlib"])' \
	  > "$$($(PEERS_PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/quad_rbf_ipid_venv.pth"
	$(PEERS_PY) -m pip install -q -r requirements-peers.txt $(REQ_CONSTRAINTS)
	touch $@

test-peers: venv $(PEERS_VENV)/.installed
	$(ROS_ENV) $(PEERS_PY) -m pytest test/test_peers_*.py -q -m peers

demo: venv
	$(ROS_ENV) $(VENV)/bin/quadsil demo

# The documentation site (mkdocs.yml; doc/hooks/ generate the reference pages from the installed
# package and render the maths to MathML): strict, so a broken link, a missing page or a formula
# that does not render fails the build.  Nothing is fetched at build time.
docs: venv
	NO_MKDOCS_2_WARNING=1 $(ROS_ENV) $(VENV)/bin/mkdocs build --strict --clean --site-dir site

# The README's picture: the attitude comparison of `quadsil demo` (proposed vs PID, paper profile),
# shrunk to a small palette PNG.  Starts DDS nodes (about two minutes idle).  Refuses to replace the
# image when a run did not complete all its samples (the rig's wall-clock limit on a loaded machine).
readme-figure: venv
	@t=$$(mktemp -d) && trap 'rm -rf "$$t"' EXIT && \
	$(ROS_ENV) $(VENV)/bin/quadsil demo --runs-dir "$$t" > "$$t/demo.log" 2>&1 && \
	{ awk '/ samples in /{split($$2, a, "/"); n++; if (a[1] != a[2]) bad = 1} END {exit (bad || n < 2)}' "$$t/demo.log" || \
	  { grep ' samples in ' "$$t/demo.log"; echo "readme-figure: a run did not complete (machine too loaded?); image kept" >&2; exit 1; }; } && \
	$(VENV_PY) -c 'import sys; from PIL import Image; im = Image.open(sys.argv[1]); im.thumbnail((900, 900)); \
	im.convert("P", palette=Image.ADAPTIVE, colors=64).save(sys.argv[2], optimize=True)' \
	  "$$t"/compare-*/attitude.png doc/img/demo_comparison.png && echo "wrote doc/img/demo_comparison.png"

# colcon build of this package into a temporary directory (nothing written
# into the source tree), then run one of the installed executables.
colcon-check: venv
	@tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
	PATH="$(abspath $(VENV))/bin:$$PATH" colcon --log-base "$$tmp/log" build \
	  --base-paths "$(CURDIR)" --build-base "$$tmp/build" --install-base "$$tmp/install" && \
	ls -l "$$tmp/install/quad_rbf_ipid/lib/quad_rbf_ipid" && \
	( . "$$tmp/install/local_setup.bash" && "$$tmp/install/quad_rbf_ipid/lib/quad_rbf_ipid/quadsil" --help >/dev/null ) && \
	echo "colcon-check: OK"

# the package as a user installs it (test/install_check.sh; starts DDS participants in a network
# namespace of their own when run as root, else on this machine's loopback)
install-check: venv
	test/install_check.sh $$( [ "$$(id -u)" = 0 ] && command -v unshare >/dev/null && echo --netns )

clean:
	rm -rf $(VENV) $(PEERS_VENV) build install log quad_rbf_ipid.egg-info .pytest_cache site
	find . -path ./.git -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
