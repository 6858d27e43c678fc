"""Build the C dynamics core (cobot7_env._c7); the project metadata lives in pyproject.toml."""
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "cobot7_env._c7",
            sources=["cobot7_env/csrc/_c7module.c", "cobot7_env/csrc/c7dyn.c",
                     "cobot7_env/csrc/c7clik.c", "cobot7_env/csrc/c7plant.c"],
            depends=["cobot7_env/csrc/c7dyn.h", "cobot7_env/csrc/c7clik.h",
                     "cobot7_env/csrc/c7geom.h", "cobot7_env/csrc/c7plant.h"],
            extra_compile_args=["-O2", "-std=c99"],
        )
    ],
)
