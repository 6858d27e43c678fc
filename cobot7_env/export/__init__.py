"""Layer 3, generated artefacts of the model: the URDF (``urdf``) and the FMU builder (``fmu``).
They need the model only, never a plant."""
