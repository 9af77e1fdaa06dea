"""Physical constants shared by every layer (a leaf of ``core``)."""

#: Standard gravity [m/s^2], along -z of the world frame.
GRAVITY = 9.81
