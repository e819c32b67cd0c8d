# Two commands do all set-up on a fresh clone:
#   make demo   runs the main job: a 2v2 match, the trained policy vs the baseline (creates .venv on first use)
#   make test   runs the test suite (creates .venv on first use)
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
EXTRAS ?= train,tune,render,field,scale,ecosystem,native,dev
# Other Pythons (make test-py PY_VERSION=3.12): every extra but those that need torch, whose
# CPU build on this machine's disk is for 3.11 only; the tests that need torch skip there.
PY_VERSION ?= 3.12
NO_TORCH_EXTRAS ?= tune,render,field,native,dev

.PHONY: demo paper physics-demo native test test-pure test-slow test-all test-py test-floors wheel-check lint bench peers bench-peers proto clean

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

# The default suite on another Python, in .venv-$(PY_VERSION), plain Python (the compiled
# build is this interpreter's): the interpreter is pyenv's $(PY_VERSION).x or
# python$(PY_VERSION) on PATH, and its absence is an error, not a skip.
test-py:
	@root=$$(pyenv root 2>/dev/null || echo "$$HOME/.pyenv"); \
	py=$$(ls -d "$$root"/versions/$(PY_VERSION).*/bin/python 2>/dev/null | sort -V | tail -1); \
	test -n "$$py" || py=$$(command -v python$(PY_VERSION) || true); \
	if [ -z "$$py" ]; then echo "error: no Python $(PY_VERSION) here (pyenv install $(PY_VERSION), or put python$(PY_VERSION) on PATH)" >&2; exit 1; fi; \
	venv=.venv-$(PY_VERSION); \
	if [ ! -f $$venv/.installed-stamp ] || [ pyproject.toml -nt $$venv/.installed-stamp ]; then \
	  echo "$$venv from $$py ($$($$py --version))"; \
	  $$py -m venv $$venv && $$venv/bin/python -m pip install -qq --upgrade pip && \
	  $$venv/bin/python -m pip install -qq -e ".[$(NO_TORCH_EXTRAS)]" && touch $$venv/.installed-stamp; \
	fi; \
	UBOT_PURE_PYTHON=1 $$venv/bin/python -m pytest -q -m "not slow" -p no:cacheprovider

# The default suite on the lowest versions pyproject.toml admits (uv's lowest-direct
# resolution: every direct dependency at its floor), plain Python, every extra but those that
# need torch (its floor, 2.3, has no CPU build on this machine's disk), in .venv-floors: a
# floor that does not work fails here instead of in a user's environment.
test-floors: $(STAMP)
	@if [ ! -f .venv-floors/.installed-stamp ] || [ pyproject.toml -nt .venv-floors/.installed-stamp ]; then \
	  rm -rf .venv-floors && $(VENV)/bin/uv venv -q -p $(PY) .venv-floors && \
	  $(VENV)/bin/uv pip install -q --python .venv-floors/bin/python \
	    --resolution lowest-direct -e ".[$(NO_TORCH_EXTRAS)]" && \
	  touch .venv-floors/.installed-stamp; \
	fi
	UBOT_PURE_PYTHON=1 .venv-floors/bin/python -m pytest -q -m "not slow" -p no:cacheprovider

# The wheel as a user installs it: built, installed into a fresh venv with no extra, then
# with the train and render extras, each running the main job outside the source tree.
wheel-check:
	bash .ci/wheel_check

lint: $(STAMP)
	$(PY) -m ruff check .

bench: native
	$(PY) -m ubot_cli.bench --json out/bench.json
	$(PY) -m ubot_cli.bench_firmware

# The peers (rSoccer, VMAS), each in a venv of its own under $(PEERS) (docs/performance.md),
# and the 2v2 env measured beside them in one run.
PEERS ?= out/peers
peers:
	benchmarks/peers/build_peers.sh $(PEERS)

bench-peers: native peers
	$(PY) -m ubot_cli.bench_peers --rsoccer-python $(PEERS)/rsoccer-venv/bin/python \
	    --vmas-python $(PEERS)/vmas-venv/bin/python --json out/bench_peers.json

# The SSL-Vision and SSL game-controller messages' Python modules from our .protos
# (grpcio-tools' protoc, in the dev extra); the results are committed, and a test checks
# they match.
PROTOS = fieldlink/ssl_vision_wrapper.proto fieldlink/ssl_gc_referee_message.proto
proto: $(STAMP)
	$(PY) -m grpc_tools.protoc -Ifieldlink --python_out=fieldlink $(PROTOS)

clean:
	rm -rf $(VENV) .venv-3.* out build dist .pytest_cache .ruff_cache .mypy_cache
