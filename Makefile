# UniBYD developer commands. `make demo` and `make test` work on a fresh machine with only Python.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
SRC := src tests benchmarks
# torch first, so that the unpinned requirement in pyproject is already met (override for CUDA builds)
TORCH ?= torch==2.13.0
# test processes (pytest-xdist): one per core, at most 4 (each holds torch, MuJoCo and Warp); 0 runs serially
TEST_WORKERS ?= auto

.PHONY: venv demo test lint format type bench clean

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH)
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $@

demo: venv  ## hands, synthetic demos, retargeting, replays, task episodes -> out/demo; a trained policy -> runs/demo/report.md
	$(BIN)/unibyd demo

test: venv  ## the test suite (uses ../shared or $$UNIBYD_SHARED when present, skips without)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --maxprocesses 4 --dist loadfile --durations 15

lint: venv
	$(BIN)/ruff check $(SRC)
	$(BIN)/ruff format --check $(SRC)

format: venv
	$(BIN)/ruff format $(SRC)
	$(BIN)/ruff check --fix $(SRC)

type: venv  ## pyright; MuJoCo ships no stubs, so they are generated once into typings/
	test -d typings/mujoco || $(BIN)/pybind11-stubgen mujoco -o typings --ignore-all-errors > /dev/null
	cp stubs/mujoco/rollout.pyi typings/mujoco/rollout.pyi
	$(BIN)/pyright

bench: venv  ## speed figures, printed (not asserted)
	$(BIN)/python benchmarks/hands_step.py
	$(BIN)/python benchmarks/human_grab_stats.py
	$(BIN)/python benchmarks/retarget_speed.py
	$(BIN)/python benchmarks/sim_throughput.py --hand shadow --envs 256
	$(BIN)/python benchmarks/grasp_hold.py
	$(BIN)/python benchmarks/support_tracking.py
	$(BIN)/python benchmarks/task_env.py --hand shadow

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
