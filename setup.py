"""Builds the optional C kernels; everything else is in pyproject.toml."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "buvc._kernels",
            ["src/buvc/_kernels.c"],
            extra_compile_args=["-O3"],
            optional=True,  # no compiler: buvc installs and runs on numpy alone
        )
    ]
)
