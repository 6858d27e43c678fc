"""Layer 3, generated artefacts of the model: the URDF (``urdf``), the MuJoCo model (``mujoco``),
the FMU builder (``fmu``) and the SSP of the FMU loop (``ssp``). They need the model only, never a
plant."""
