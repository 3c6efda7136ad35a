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

.PHONY: book test browser chapters lock clean

# (Re)create the environment when the lock or the project file is newer than it.
$(STAMP): environment.lock pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r environment.lock
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@touch $(STAMP)

## Execute every chapter with papermill (profile $(PROFILE); ENGINE=ray [ADDRESS=host:port] for Ray) and build the book strictly.
book: $(STAMP)
	$(PY) -m dkrc_lib run --profile $(PROFILE) $(if $(ENGINE),--engine $(ENGINE)) $(if $(ADDRESS),--address $(ADDRESS))
	$(PY) -m dkrc_lib build

## The test suite: library tests, every chapter in the quick profile, a strict book build opened in Chromium.
test: $(STAMP) browser
	$(PY) -m pytest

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
