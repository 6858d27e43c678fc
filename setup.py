"""Build the C dynamics core (cobot7_env._c7); the project metadata lives in pyproject.toml."""
import sys

from setuptools import Extension, setup

THREADS = [] if sys.platform == "win32" else ["-pthread"]  # POSIX threads: compile and link flag

setup(
    ext_modules=[
        Extension(
            "cobot7_env._c7",
            sources=["cobot7_env/csrc/_c7module.c", "cobot7_env/csrc/_c7hot.c",
                     "cobot7_env/csrc/c7dyn.c", "cobot7_env/csrc/c7clik.c",
                     "cobot7_env/csrc/c7plant.c", "cobot7_env/csrc/c7task.c",
                     "cobot7_env/csrc/c7ctrl.c", "cobot7_env/csrc/c7mode.c",
                     "cobot7_env/csrc/_c7mode.c", "cobot7_env/csrc/c7pool.c",
                     "cobot7_env/csrc/c7ref.c"],
            depends=["cobot7_env/csrc/_c7args.h", "cobot7_env/csrc/c7dyn.h",
                     "cobot7_env/csrc/c7clik.h", "cobot7_env/csrc/c7geom.h",
                     "cobot7_env/csrc/c7plant.h", "cobot7_env/csrc/c7task.h",
                     "cobot7_env/csrc/c7ctrl.h", "cobot7_env/csrc/c7mode.h",
                     "cobot7_env/csrc/c7pool.h", "cobot7_env/csrc/c7ref.h"],
            # -O3: the RK4 tick is instruction-bound and -O3's inlining and unrolling cut it by a
            # quarter. Both levels keep IEEE semantics (no -ffast-math; ISO C mode, -std=c99,
            # also turns off FMA contraction), so the results are the same bits.
            extra_compile_args=["-O3", "-std=c99", *THREADS],
            extra_link_args=THREADS,
            # c7pool.c's threads (the native vector env); without C7_THREADS it runs serially
            define_macros=[("C7_THREADS", "1")],
        )
    ],
)
