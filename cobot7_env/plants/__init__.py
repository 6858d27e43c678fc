"""Layer 4, plants: what the controller drives at 1 kHz (the PyBullet URDF, the MuJoCo model,
the model's own RK4, the FMU through FMPy). Every engine implements :class:`cobot7_env.plants.base.Plant`;
``plants.base.make_plant(name, model, dt=...)`` builds a registered one (``plants.base.plant_names()``)."""
