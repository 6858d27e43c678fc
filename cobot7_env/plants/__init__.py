"""Layer 4, plants: what the controller drives at 1 kHz (the PyBullet URDF, the model's own RK4,
the FMU through FMPy)."""
