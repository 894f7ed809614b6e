"""The filter's sensors: one module per sensor, each with its measurement model (``observe``,
compiled, called by :func:`aeroio.filter.kernel.observe`) and the function that turns the log's
stream into :class:`~aeroio.filter.measurements.Measurements` (``measurements``).

* :mod:`.network`: the network's body velocity;
* :mod:`.gps`: GPS position and velocity (with the receiver's delay);
* :mod:`.baro`: barometric height with a bias walk (the 16th error state);
* :mod:`.mag`: magnetometer heading or 3-axis field, calibrated from the log;
* :mod:`.standstill`: zero velocity and zero rate where the IMU and rotors say the vehicle is
  still.

Adding a sensor is the recipe in docs/sensors.md: a :class:`~aeroio.filter.kinds.Kind`, a module
here with ``observe`` and ``measurements``, one branch in the kernel's dispatch, its stream in the
log type and the readers that fill it, and its tests (the Jacobian against finite differences).
No existing update changes."""
