"""The compiled engine kernels; everything else about the package is in pyproject.toml."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "gridmap.engine._kernels",
            ["gridmap/engine/_kernels.c"],
            # No fused multiply-add: the kernels must round exactly as the naive reference does.
            extra_compile_args=["-O3", "-ffp-contract=off", "-fno-math-errno"],
        )
    ]
)
