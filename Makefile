# aeroio developer entry points. `make demo` and `make test` are the README's two set-up commands.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: install demo test lint bench models clean

$(BIN)/aeroio: pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# the pinned CPU torch first, so that no dependency pulls a CUDA build
	$(BIN)/pip install -q -c constraints.txt torch==2.13.0
	$(BIN)/pip install -q -c constraints.txt -e '.[dev]'
	touch $@

install: $(BIN)/aeroio

demo: install
	$(BIN)/aeroio demo

test: install
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check src tests bench
	$(BIN)/ruff format --check src tests bench

bench: install
	$(BIN)/python -m bench

# Retrain the shipped models from scratch (CPU: about an hour; see docs/models.md)
models: install
	$(BIN)/aeroio simulate-dataset -o runs/simdata --n-flights 64 --duration 60 --seed 7 --workers 2
	$(BIN)/aeroio train configs/pretrain-sim.toml -o runs/aiio-sim
	$(BIN)/aeroio train configs/pretrain-sim-airio.toml -o runs/airio-sim
	$(BIN)/aeroio train configs/pretrain-sim-imo.toml -o runs/imo-sim
	$(BIN)/aeroio train configs/finetune-dido.toml -o runs/aiio-dido --init-from runs/aiio-sim/best.pt
	$(BIN)/aeroio train configs/finetune-blackbird.toml -o runs/aiio-blackbird --init-from runs/aiio-sim/best.pt
	$(BIN)/aeroio train configs/finetune-neurobem.toml -o runs/aiio-neurobem --init-from runs/aiio-sim/best.pt
	$(BIN)/python -m aeroio.models.shipped runs/aiio-sim aiio-sim "AI-IO pretrained on simulated flights"
	$(BIN)/python -m aeroio.models.shipped runs/airio-sim airio-sim "AirIO-style baseline, simulated flights"
	$(BIN)/python -m aeroio.models.shipped runs/imo-sim imo-sim "IMO-style baseline, simulated flights"
	$(BIN)/python -m aeroio.models.shipped runs/aiio-dido aiio-dido "AI-IO fine-tuned on DIDO v_* (70/15/15)"
	$(BIN)/python -m aeroio.models.shipped runs/aiio-blackbird aiio-blackbird "AI-IO fine-tuned on Blackbird clover train"
	$(BIN)/python -m aeroio.models.shipped runs/aiio-neurobem aiio-neurobem "AI-IO fine-tuned on the slower NeuroBEM segments"

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
