"""Layer 4, plants: what the controller drives at 1 kHz (the PyBullet URDF, the MuJoCo model,
the model's own RK4, the FMU through FMPy). Every engine implements :class:`cobot7_env.plants.base.Plant`;
``plants.base.make_plant(name, model, dt=...)`` builds a registered one (``plants.base.plant_names()``)."""

from ..export.mujoco import headless_gl

# MuJoCo reads MUJOCO_GL once, when it is first imported: on a headless Linux machine without it
# set, choose EGL (else OSMesa) now, before anything imports mujoco (its default, GLFW, needs a
# display); a variable already set is left alone (docs/cameras.md).
headless_gl()
