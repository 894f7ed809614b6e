# aeroio developer entry points. `make demo` and `make test` are the README's two set-up commands.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: install demo test lint bench models real-model clean

$(BIN)/aeroio: pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# the pinned CPU torch first, so that no dependency pulls a CUDA build
	$(BIN)/pip install -q -c constraints.txt torch==2.13.0
	$(BIN)/pip install -q -c constraints.txt -e '.[dev]'
	# numba compiles the filter's and the simulator's kernels once into its cache (about a
	# minute), so that the first `aeroio run` does not
	$(BIN)/python -m aeroio.filter.jit
	touch $@

install: $(BIN)/aeroio

demo: install
	$(BIN)/aeroio demo

test: install
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check src tests bench .ci
	$(BIN)/mypy

bench: install
	$(BIN)/python -m bench

# Retrain the shipped models from scratch (CPU: about six hours on one core; see docs/models.md).
# Blackbird and DIDO: two seeds of the recipe combined into a deep ensemble; NeuroBEM: one network
# (a second seed did not pay on its validation split). Each is shipped with its record, then its
# filter settings are tuned on its validation split. Indiflight and Crazyflie: the recipe's seeds
# are trained on the train flights (the filter tuned on the val flights), then again on train and
# val (a final fit, shipped, with the filter settings chosen by the first ensemble on val).
models: install
	$(BIN)/aeroio simulate-dataset -o runs/simdata --n-flights 64 --duration 60 --seed 7 --workers 2
	$(BIN)/aeroio train configs/pretrain-sim.toml -o runs/aiio-sim
	$(BIN)/aeroio train configs/pretrain-sim-airio.toml -o runs/airio-sim
	$(BIN)/aeroio train configs/pretrain-sim-imo.toml -o runs/imo-sim
	$(BIN)/python -m aeroio.train.ship runs/aiio-sim aiio-sim "AI-IO pretrained on simulated flights"
	$(BIN)/python -m aeroio.train.ship runs/airio-sim airio-sim "AirIO-style baseline, simulated flights"
	$(BIN)/python -m aeroio.train.ship runs/imo-sim imo-sim "IMO-style baseline, simulated flights"
	$(BIN)/aeroio tune -m aiio-sim
	$(BIN)/python -m aeroio.realtime.export aiio-sim  # run and live use it (see below)
	$(BIN)/aeroio simulate-dataset -o runs/simdata-cmd --n-flights 64 --duration 60 --seed 7 \
	    --workers 2 --rotor-command
	$(BIN)/aeroio train configs/pretrain-sim-cmd-collective.toml -o runs/aiio-sim-cmd-collective
	$(BIN)/python -m aeroio.train.ship runs/aiio-sim-cmd-collective aiio-sim-cmd \
	    "AI-IO, collective motor-command input (any motor count), simulated command flights (10/50/250 Hz), from scratch"
	$(BIN)/aeroio tune -m aiio-sim-cmd
	$(MAKE) real-model NAME=aiio-blackbird CONFIG=configs/blackbird.toml \
	    NOTE="AI-IO on Blackbird clover+egg train (collective rotor input), ensemble of 2 seeds"
	$(MAKE) real-model NAME=aiio-dido CONFIG=configs/dido.toml \
	    NOTE="AI-IO on DIDO v_* flights, 70/15/15 in-flight split, ensemble of 2 seeds"
	$(BIN)/aeroio fit-platform ../shared/data/neurobem/bemnn20210218170320seg2.mat \
	    ../shared/data/neurobem/bemnn20210223104803seg2.mat --first 0.7 --base neurobem \
	    --beyond 3.5 -o runs/nb25b/platform.toml
	$(BIN)/aeroio simulate-dataset -o runs/nb25b/sim --platform runs/nb25b/platform.toml \
	    --n-flights 64 --duration 60 --seed 8 --workers 2
	$(BIN)/aeroio train configs/pretrain-fast-neurobem.toml -o runs/nb25b/pre-plain
	for s in 0 1; do $(BIN)/aeroio train configs/fast-neurobem.toml -o runs/nb25b/mix-s$$s \
	    --seed $$s --init-from runs/nb25b/pre-plain/best.pt; done
	$(BIN)/aeroio ensemble runs/nb25b/mix-s0/best.pt runs/nb25b/mix-s1/best.pt \
	    -o runs/nb25b/mix-ens/ensemble.pt
	$(BIN)/python -m aeroio.train.ship runs/nb25b/mix-ens/ensemble.pt aiio-neurobem \
	    "AI-IO on the 3.5 and 6.5 m/s NeuroBEM segments, ensemble of 2 seeds fine-tuned from flights of the fitted platform to 22.4 m/s, half of every epoch simulated"
	$(BIN)/aeroio tune -m aiio-neurobem
	for s in 1 2 3; do $(BIN)/aeroio train configs/indiflight.toml -o runs/aiio-indiflight-s$$s \
	    --seed $$s --init-from src/aeroio/models/weights/aiio-sim.pt; done
	$(BIN)/aeroio ensemble runs/aiio-indiflight-s1/best.pt runs/aiio-indiflight-s2/best.pt \
	    runs/aiio-indiflight-s3/best.pt -o runs/aiio-indiflight/ensemble.pt
	$(BIN)/aeroio tune -m runs/aiio-indiflight/ensemble.pt
	for s in 1 2 3; do $(BIN)/aeroio train configs/indiflight.toml --final-fit \
	    -o runs/aiio-indiflight-final-s$$s --seed $$s \
	    --init-from src/aeroio/models/weights/aiio-sim.pt; done
	$(BIN)/aeroio ensemble runs/aiio-indiflight-final-s1/best.pt \
	    runs/aiio-indiflight-final-s2/best.pt runs/aiio-indiflight-final-s3/best.pt \
	    -o runs/aiio-indiflight-final/ensemble.pt
	$(BIN)/python -m aeroio.train.ship runs/aiio-indiflight-final/ensemble.pt aiio-indiflight \
	    "AI-IO on Indiflight, ensemble of seeds 1-3 fine-tuned from aiio-sim on the 18 train and val flights (final fit), accSmooth with its filter delay taken out, IMU as interval means, 0.5 s window"
	$(BIN)/aeroio tune -m aiio-indiflight --choose-with runs/aiio-indiflight/ensemble.pt
	$(BIN)/aeroio train configs/crazyflie.toml -o runs/aiio-crazyflie-s1 --seed 1
	$(BIN)/aeroio train configs/crazyflie.toml -o runs/aiio-crazyflie-s2 --seed 2 \
	    --init-from src/aeroio/models/weights/aiio-sim.pt
	$(BIN)/aeroio ensemble runs/aiio-crazyflie-s1/best.pt runs/aiio-crazyflie-s2/best.pt \
	    -o runs/aiio-crazyflie/ensemble.pt
	$(BIN)/aeroio tune -m runs/aiio-crazyflie/ensemble.pt
	$(BIN)/aeroio train configs/crazyflie.toml --final-fit -o runs/aiio-crazyflie-final-s1 \
	    --seed 1
	$(BIN)/aeroio train configs/crazyflie.toml --final-fit -o runs/aiio-crazyflie-final-s2 \
	    --seed 2 --init-from src/aeroio/models/weights/aiio-sim.pt
	$(BIN)/aeroio ensemble runs/aiio-crazyflie-final-s1/best.pt \
	    runs/aiio-crazyflie-final-s2/best.pt -o runs/aiio-crazyflie-final/ensemble.pt
	$(BIN)/python -m aeroio.train.ship runs/aiio-crazyflie-final/ensemble.pt aiio-crazyflie \
	    "AI-IO on the Crazyflie benchmark runs, ensemble of a scratch and a fine-tuned seed, on the 13 train and val runs (final fit)"
	$(BIN)/aeroio tune -m aiio-crazyflie --choose-with runs/aiio-crazyflie/ensemble.pt
	# `aeroio run -m NAME` and live sessions run these exports (offline without torch)
	$(BIN)/python -m aeroio.realtime.export aiio-sim-cmd aiio-blackbird aiio-dido \
	    aiio-neurobem aiio-indiflight aiio-crazyflie

real-model: install
	$(BIN)/aeroio train $(CONFIG) -o runs/$(NAME)-s1 --seed 1
	$(BIN)/aeroio train $(CONFIG) -o runs/$(NAME)-s2 --seed 2
	$(BIN)/aeroio ensemble runs/$(NAME)-s1/best.pt runs/$(NAME)-s2/best.pt -o runs/$(NAME)/ensemble.pt
	$(BIN)/python -m aeroio.train.ship runs/$(NAME)/ensemble.pt $(NAME) "$(NOTE)"
	$(BIN)/aeroio tune -m $(NAME)

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
