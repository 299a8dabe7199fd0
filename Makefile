# Two commands do all the set-up on a fresh machine:
#   make demo   installs what is missing into .venv and plans SIGMA Case 2
#   make test   installs what is missing into .venv (and, as root with apt-get, Debian's
#               chromium and chromium-driver for the browser test) and runs the whole suite
# For development (docs/development.md):
#   make test-fast   the quick subset (pytest -m "not slow"), about a minute
#   make mutants     mutation testing of constraints/, planning/ and the CLI's options (mutmut)
#   make mutants-seidel   the same for planning/_seidel.py (the numba kernels) alone, with numba's
#                    JIT off, in a scratch copy (build/mutants-seidel) of its own configuration
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# whether the browser test's Debian packages are missing (the test skips without them)
NO_BROWSER := { ! command -v chromium > /dev/null && ! command -v chromium-browser > /dev/null; } \
	|| ! command -v chromedriver > /dev/null
BROWSER_NOTE := make test: the browser test (tests/test_animation.py) did not run: no chromium and \
chromedriver here; install Debian's chromium and chromium-driver (as root, make browser does) and run it again

.PHONY: demo test test-fast browser mutants mutants-seidel clean

$(BIN)/toppra-contact: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@

demo: $(BIN)/toppra-contact
	$(BIN)/toppra-contact plan robots/sigma/case2.toml

# Debian's headless browser, installed only when missing, and only where we can (root, apt-get):
# a browser that downloads its own build cannot be fetched on machines without internet.
browser:
	@if $(NO_BROWSER); then \
		if command -v apt-get > /dev/null && [ "$$(id -u)" = 0 ]; then \
			apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium chromium-driver \
				|| echo "make browser: apt-get could not install chromium and chromium-driver" >&2; \
		fi; \
	fi

# the whole suite on every core (pytest-xdist; each test file on one worker, so that its
# module fixtures are computed once). Bytecode is written even where the machine sets
# PYTHONDONTWRITEBYTECODE (an empty value unsets it): the suite starts some fifty interpreters
# (the command line, batch workers, simulators), and each compiled our modules anew without it.
test: $(BIN)/toppra-contact browser
	@status=0; PYTHONDONTWRITEBYTECODE= $(BIN)/python -m pytest -q -n auto --dist loadscope || status=$$?; \
	if $(NO_BROWSER); then echo "$(BROWSER_NOTE)"; fi; exit $$status

test-fast: $(BIN)/toppra-contact
	PYTHONDONTWRITEBYTECODE= $(BIN)/python -m pytest -q -n auto --dist loadscope -m "not slow"

mutants: $(BIN)/toppra-contact
	$(BIN)/python -m pip install --quiet -e ".[test,mutants]"
	$(BIN)/python scripts/mutants.py

# scripts/mutants.py --seidel sets NUMBA_DISABLE_JIT=1 and the scratch copy's [tool.mutmut] itself
mutants-seidel: $(BIN)/toppra-contact
	$(BIN)/python -m pip install --quiet -e ".[test,mutants]"
	$(BIN)/python scripts/mutants.py --seidel

clean:
	rm -rf $(VENV)
