"""The cffi build of Flatland's compiled inner loop (``flatland_ppl.physics._native``), run by ``pip install``
(``setup.py``'s ``cffi_modules``). It needs a C compiler; it links against nothing: the Chipmunk functions come
from pymunk's own shared library at import time (``physics/native.py``)."""

from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent / "native"
HEADERS = [(HERE / name).read_text() for name in ("world.h", "search.h")]
SOURCES = [(HERE / name).read_text() for name in ("world.c", "search.c")]

ffibuilder = FFI()
ffibuilder.cdef("\n".join(line for h in HEADERS for line in h.splitlines() if not line.startswith("#")))
ffibuilder.set_source(
    "flatland_ppl.physics._native",
    '#include "world.h"\n#include "search.h"\n' + "\n".join(
        src.replace('#include "world.h"', "").replace('#include "search.h"', "") for src in SOURCES),
    include_dirs=[str(HERE)],
    extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"],
    libraries=["m"],
)

if __name__ == "__main__":  # a build in place, for development: python physics/native_build.py
    ffibuilder.compile(tmpdir=str(Path(__file__).resolve().parent.parent), verbose=True)
