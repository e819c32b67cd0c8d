# Two commands do all set-up on a fresh clone:
#   make demo   runs the main job: a 2v2 match, the trained policy vs the baseline (creates .venv on first use)
#   make test   runs the test suite (creates .venv on first use)
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
EXTRAS ?= train,tune,render,field,scale,ecosystem,native,dev

.PHONY: demo paper physics-demo native test test-pure test-slow test-all lint bench proto clean

# torch==2.13.0 goes in first: it is the CPU build on this machine's disk, and a
# plain or open-ended torch requirement would pull a multi-GB CUDA build.
# -qq: this machine's pip config names local indexes that lack most packages, and pip
# warns about each one; errors still show.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -qq --upgrade pip
	$(PY) -m pip install -qq torch==2.13.0
	$(PY) -m pip install -qq -e ".[$(EXTRAS)]"
	touch $(STAMP)

# The hot modules compiled with mypyc (ubot_compiled/): rebuilt only when they, a module
# they import, the interpreter or mypy changed; if the build cannot run, everything still
# works as plain Python.
native: $(STAMP)
	$(PY) -m ubot_cli.build_native --if-stale || true

demo: native
	$(PY) -m ubot_cli.play

paper: native
	$(PY) -m ubot_cli.reproduce_paper

physics-demo: native
	$(PY) -m ubot_cli.demo_physics

test: native
	$(PY) -m pytest -q -m "not slow"

# The same tests with the compiled modules ignored: both ways must pass.
test-pure: $(STAMP)
	UBOT_PURE_PYTHON=1 $(PY) -m pytest -q -m "not slow"

test-slow: native
	$(PY) -m pytest -q -m slow

test-all: test test-slow

lint: $(STAMP)
	$(PY) -m ruff check .

bench: native
	$(PY) -m ubot_cli.bench --json out/bench.json
	$(PY) -m ubot_cli.bench_firmware

# The SSL-Vision messages' Python module from our .proto (grpcio-tools' protoc, in the dev
# extra); the result is committed, and a test checks it matches.
proto: $(STAMP)
	$(PY) -m grpc_tools.protoc -Ifieldlink --python_out=fieldlink fieldlink/ssl_vision_wrapper.proto

clean:
	rm -rf $(VENV) out build .pytest_cache .ruff_cache .mypy_cache
