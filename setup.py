"""The compiled inner loop (issue #16): ``pip install`` builds ``flatland_ppl.physics._native`` from
``physics/native/world.c`` with cffi (a C compiler is needed; everything else is in ``pyproject.toml``)."""

from setuptools import setup

setup(cffi_modules=["physics/native_build.py:ffibuilder"])
