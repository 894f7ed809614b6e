"""Error-state EKF with learned body-velocity updates, its initialisation, and the IMU
preintegration / strapdown baseline."""
