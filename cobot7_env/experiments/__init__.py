"""Layer 7, experiments: the paper reproduced (``reproduce``, ``figures``) and the FMU
co-simulation (``cosim``)."""
