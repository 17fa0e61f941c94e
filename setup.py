"""Build of the optional compiled node loop and QP kernels (ffplanner/native/*.cpp); everything else
is in pyproject.toml. The extension is compiled against the ``pin`` wheel that pip puts
into the build environment (pyproject.toml, [build-system]); without it, or without a
C++ compiler, the package installs without the extension and runs its Python loops."""

from __future__ import annotations

import importlib.metadata
import sys
from pathlib import Path

from setuptools import Extension, setup

BOOST_PYTHON = f"boost_python{sys.version_info[0]}{sys.version_info[1]}"


def _native() -> list[Extension]:
    try:
        import numpy

        prefix = Path(str(importlib.metadata.distribution("libpinocchio").locate_file("cmeel.prefix")))
        version = importlib.metadata.version("pin")
    except Exception as exc:  # no pin in the build environment: no extension
        print(f"ffplanner: building without the compiled node loop ({exc})", file=sys.stderr)
        return []
    return [
        Extension(
            "ffplanner.native.nodes_ext",
            [
                "ffplanner/native/nodes.cpp",
                "ffplanner/native/band.cpp",
                "ffplanner/native/basis.cpp",
                "ffplanner/native/scheme.cpp",
                "ffplanner/native/estimate.cpp",
            ],
            include_dirs=[str(prefix / "include"), str(prefix / "include" / "eigen3"), numpy.get_include()],
            define_macros=[
                ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
                ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
                ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
                ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
                ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
                # the basis QP kernels take up to 22 arrays (ffplanner/native/basis.cpp)
                ("BOOST_PYTHON_MAX_ARITY", "24"),
                ("FFP_PINOCCHIO_VERSION", version),
            ],
            library_dirs=[str(prefix / "lib")],
            libraries=["pinocchio_default", BOOST_PYTHON, "eigenpy"],
            # no fused multiply-adds: the kernels repeat numpy's roundings (scheme.cpp)
            extra_compile_args=["-std=c++17", "-O3", "-ffp-contract=off", "-Wno-deprecated-declarations"],
            language="c++",
            optional=True,
        )
    ]


setup(ext_modules=_native())
