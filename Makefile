# The README's commands. `make demo` and `make test` each run `make setup` first.
VENV   := .venv
PY     := $(VENV)/bin/python
NETNS  := scripts/netns.sh
JOBS   ?= 2

.PHONY: setup build test test-cpp test-python test-integration demo clean

setup:
	@bash scripts/setup.sh

build: setup

test: setup
	@$(MAKE) --no-print-directory test-cpp test-python test-integration

test-cpp:
	cd build && ctest --output-on-failure --no-tests=error -j $(JOBS)

# pytest exits 5 when it collected nothing: that fails the target, as it should.
test-python:
	$(PY) -m pytest -q tests/python

# LCM tests run in a private network namespace so no packet leaves the machine.
test-integration:
	$(NETNS) $(PY) -m pytest -q tests/integration

demo: setup
	@bash scripts/demo.sh

clean:
	rm -rf build
