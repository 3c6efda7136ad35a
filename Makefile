# The companion's two set-up commands: `make book` and `make test`.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-from-lock
PROFILE ?= paper
ENGINE ?=
ADDRESS ?=
TEST_WORKERS ?= 2

.PHONY: book test lab browser chapters lock clean

UV := $(VENV)/bin/uv
UV_VERSION := 0.13.15
PIP := $(PY) -m pip --disable-pip-version-check

# Python writes the bytecode of what it imports (once: uv installs none), also where the environment
# sets PYTHONDONTWRITEBYTECODE: without it, every kernel, worker and command compiles torch, SciPy and
# the rest again at each import (13 s a process).
unexport PYTHONDONTWRITEBYTECODE
# ... and writes it once after the install, with numba's cache of the iLQR passes: the test suite
# starts a dozen processes at once (its workers, two chapters' kernels, the fault tests' commands),
# each of which would compile the same modules (and the passes: 25 s) until the first had written them.
# Two processes on the two cores: the imports (30 s) beside numba's compilation (28 s).
define WARM_IMPORTS
import importlib, pkgutil, dkrc_lib
for m in pkgutil.walk_packages(dkrc_lib.__path__, "dkrc_lib."):
    if not m.name.endswith("__main__"): importlib.import_module(m.name)
for name in ("papermill", "ipykernel.kernelapp", "myst_nb", "jupyter_book", "sphinx.application", "ray",
             "stable_baselines3", "selenium.webdriver", "jupyter_server.serverapp", "rliable", "pytest", "xdist"):
    importlib.import_module(name)
endef
define WARM_NUMBA
import dkrc_lib
from dkrc_lib.control import ilqr
ilqr.compile_passes()
endef
export WARM_IMPORTS WARM_NUMBA

# (Re)create the environment when the lock or the project file is newer than it: uv installs the
# lock's pins in seconds where pip takes minutes (with pip's find-links, from PIP_FIND_LINKS or pip's
# configuration); pip does when uv cannot.
$(STAMP): environment.lock pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@test -x $(UV) || $(PIP) install --quiet uv==$(UV_VERSION) || echo "could not install uv: pip installs the lock"
	@if test -x $(UV) && UV_FIND_LINKS="$${UV_FIND_LINKS:-$${PIP_FIND_LINKS:-$$($(PIP) config get global.find-links 2>/dev/null)}}" $(UV) pip install --quiet \
			--python $(PY) -r environment.lock; then echo "installed environment.lock with uv $(UV_VERSION)"; \
	else echo "installing environment.lock with pip"; $(PIP) install --quiet -r environment.lock; fi
	$(PIP) install --quiet --no-deps --no-build-isolation -e .
	@echo "writing the bytecode of what the chapters, the build and the tests import (once, not in every process at once)"
	@($(PY) -W ignore -c "$$WARM_NUMBA" || echo "could not compile the iLQR passes: numba compiles them at first use") & \
		($(PY) -W ignore -c "$$WARM_IMPORTS" || echo "could not import everything: the bytecode is written at first use"); wait
	@touch $(STAMP)

## Execute every chapter with papermill (profile $(PROFILE); ENGINE=ray [ADDRESS=host:port] for Ray) and build the book strictly.
book: $(STAMP)
	$(PY) -m dkrc_lib run --profile $(PROFILE) $(if $(ENGINE),--engine $(ENGINE)) $(if $(ADDRESS),--address $(ADDRESS))
	$(PY) -m dkrc_lib build

## The test suite: library tests, every chapter in the quick profile, a strict book build opened in Chromium
## (TEST_WORKERS processes on the two cores: the chapters' tests, one book, in one from the start; the other tests
## in the other: a third process adds more contention than it fills waits).
test: $(STAMP) browser
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup

## JupyterLab on the project's kernel, at the repository's root: notebooks/*.md open as notebooks (jupytext);
## a chapter run there with its defaults reads and writes the data folder that make book uses.
lab: $(STAMP)
	SDL_VIDEODRIVER=offscreen SDL_AUDIODRIVER=dummy $(PY) -m jupyter lab --no-browser \
		$(if $(filter 0,$(shell id -u)),--allow-root) --ServerApp.root_dir=$(CURDIR)

## Debian's Chromium and its driver for the browser test (installed when missing and we are root).
browser:
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		echo "installing Debian's chromium and chromium-driver for the browser test"; \
		(apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null) \
			|| echo "could not install chromium: the browser test will be skipped"; \
	else echo "chromium or chromedriver missing and not root: the browser test will be skipped"; fi

## Regenerate environment.lock from the direct requirements in pyproject.toml.
lock:
	@test -x .lockenv/bin/pip-compile || ($(PYTHON) -m venv .lockenv && .lockenv/bin/pip install --quiet pip-tools)
	.lockenv/bin/pip-compile --quiet --strip-extras --allow-unsafe --no-emit-index-url --no-emit-find-links \
		--output-file environment.lock pyproject.toml

clean:
	rm -rf book/_build book/chapters
