# Two commands do all the set-up on a fresh machine:
#   make demo   installs what is missing into .venv and plans SIGMA Case 2
#   make test   installs what is missing into .venv and runs the tests
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test bench clean

$(BIN)/toppra-contact: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@

demo: $(BIN)/toppra-contact
	$(BIN)/toppra-contact plan robots/sigma/case2.toml

test: $(BIN)/toppra-contact
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV)
