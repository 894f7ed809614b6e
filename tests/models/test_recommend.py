"""Which shipped model a log gets: its vehicle's own, else the simulation-pretrained AI-IO
network with rotor speeds, else the IMU-only network."""

import numpy as np

from aeroio.log.types import Platform, Rotors
from aeroio.models.recommend import other_vehicle, recommend
from tests.conftest import analytic_log

SHIPPED = ["aiio-crazyflie", "aiio-dido", "aiio-indiflight", "aiio-sim", "airio-sim"]


def _log(source, name="unknown", rotors=1500.0):
    log = analytic_log(duration=3.0)
    r = None if rotors is None else Rotors(log.imu.t, np.full((log.imu.t.size, 4), rotors))
    return log.replace(source=source, rotors=r, platform=Platform(name=name))


def test_the_vehicles_own_model_first():
    assert recommend(_log("blackbox", "Indiflight"), SHIPPED).model == "aiio-indiflight"
    assert recommend(_log("crazyflie"), SHIPPED).model == "aiio-crazyflie"
    assert recommend(_log("dido"), SHIPPED).model == "aiio-dido"


def test_rotor_speeds_of_an_unknown_vehicle_get_the_pretrained_network():
    rec = recommend(_log("px4"), SHIPPED)
    assert rec.model == "aiio-sim" and "aeroio adapt" in rec.why
    # a vehicle whose own model is not shipped falls back the same way
    assert recommend(_log("blackbird"), SHIPPED).model == "aiio-sim"


def test_no_or_stationary_rotors_get_the_imu_only_network():
    assert recommend(_log("px4", rotors=None), SHIPPED).model == "airio-sim"
    rec = recommend(_log("blackbox", "Indiflight", rotors=0.0), SHIPPED)
    assert rec.model == "airio-sim" and "stationary" in rec.why


def test_motor_commands_get_the_imu_only_network_and_say_why():
    log = _log("px4")
    cmd = log.replace(rotors=Rotors(log.imu.t, np.full((log.imu.t.size, 4), 0.5), command=True))
    rec = recommend(cmd, [*SHIPPED, "aiio-sim-cmd"])
    assert rec.model == "airio-sim" and rec.why.startswith("motor commands, no rotor speeds")
    idle = cmd.replace(rotors=Rotors(log.imu.t, np.full((log.imu.t.size, 4), 0.01), command=True))
    assert "never lift" in recommend(idle, SHIPPED).why
    # 0.5 of full would be a stationary 0.5 rad/s as a speed: the kind decides the threshold
    still = log.replace(rotors=Rotors(log.imu.t, np.full((log.imu.t.size, 4), 0.5)))
    assert "stationary" in recommend(still, SHIPPED).why


def test_another_vehicles_model_is_warned_about_naming_the_logs_own():
    said = other_vehicle(_log("blackbox", "Indiflight"), "aiio-crazyflie", SHIPPED)
    assert said is not None
    assert "trained on crazyflie" in said and "from indiflight" in said
    assert "recommended for this log: aiio-indiflight" in said
    assert "aiio-sim" in other_vehicle(_log("px4"), "aiio-dido", SHIPPED)  # no model of its own
    # the log's own model, the generic ones and checkpoints of the user's: no warning
    assert other_vehicle(_log("blackbox", "Indiflight"), "aiio-indiflight", SHIPPED) is None
    assert other_vehicle(_log("px4"), "aiio-sim", SHIPPED) is None
    assert other_vehicle(_log("px4"), "airio-sim", SHIPPED) is None
    assert other_vehicle(_log("px4"), "runs/mine/best.pt", SHIPPED) is None
