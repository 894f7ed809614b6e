"""Quadrotor flight simulator with the AI-IO rotor aerodynamics (paper eq. 2), IMU and
rotor-telemetry models. Output is a :class:`aeroio.log.types.FlightLog` like any reader's."""
