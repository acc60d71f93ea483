"""The compiled transition (``physics/native/world.c``, built by ``pip install`` into ``_native``), bound to the
Chipmunk functions of pymunk's own shared library.

The C code is handed the addresses of those functions once (:func:`chipmunk_api`), and of the space, bodies and
shapes of each :class:`~physics.world.Simulator`; it restores a state, takes the decision boundary, holds the
actions for a decision step and reads the state back exactly as :class:`~physics.world.ReferenceSimulator` does
in Python, in the same order of floating-point operations, so every state is bit-identical (tested against the
reference on random action sequences, and through the likelihood-table fixture).

``AVAILABLE`` is False when the extension was not built (no C compiler when the package was installed): the
simulator then runs the Python reference, with one warning.
"""

from __future__ import annotations

import warnings

from pymunk._chipmunk import ffi as _pymunk_ffi
from pymunk._chipmunk import lib as _pymunk_lib

try:
    from ._native import ffi, lib
except ImportError as _err:  # pragma: no cover - a machine without a C compiler at install time
    ffi = lib = None
    AVAILABLE = False
    _REASON = str(_err)
else:
    AVAILABLE = True
    _REASON = ""

_CHIPMUNK = {  # field of struct fl_cp -> the Chipmunk function
    "BodySetPosition": "cpBodySetPosition", "BodySetVelocity": "cpBodySetVelocity",
    "BodySetAngle": "cpBodySetAngle", "BodySetAngularVelocity": "cpBodySetAngularVelocity",
    "BodyGetPosition": "cpBodyGetPosition", "BodyGetVelocity": "cpBodyGetVelocity",
    "BodyGetAngle": "cpBodyGetAngle", "BodyGetAngularVelocity": "cpBodyGetAngularVelocity",
    "BodySetForce": "cpBodySetForce", "BodyGetForce": "cpBodyGetForce", "SpaceStep": "cpSpaceStep",
    "SpaceRemoveShape": "cpSpaceRemoveShape", "SpaceAddShape": "cpSpaceAddShape",
    "SpaceSetShapeIDCounter": "cpSpaceSetShapeIDCounter", "SpaceSetTimestamp": "cpSpaceSetTimestamp",
    "PinJointNew": "cpPinJointNew", "PinJointSetDist": "cpPinJointSetDist",
    "ConstraintSetCollideBodies": "cpConstraintSetCollideBodies",
    "ConstraintSetErrorBias": "cpConstraintSetErrorBias", "SpaceAddConstraint": "cpSpaceAddConstraint",
    "SpaceRemoveConstraint": "cpSpaceRemoveConstraint", "ConstraintFree": "cpConstraintFree",
}
_READY = False
_WARNED = False


def address(cdata) -> int:
    """The address of a pymunk cffi object (a cpBody *, cpSpace *, ... or a function)."""
    return int(_pymunk_ffi.cast("uintptr_t", cdata))


def chipmunk_api() -> None:
    """Hand the C code the addresses of pymunk's Chipmunk functions (once per process)."""
    global _READY
    if _READY:
        return
    api = ffi.new("struct fl_cp *")
    for field, ftype in ffi.typeof("struct fl_cp").fields:
        setattr(api, field, ffi.cast(ftype.type, address(_pymunk_ffi.addressof(_pymunk_lib, _CHIPMUNK[field]))))
    lib.fl_set_chipmunk(api)
    _READY = True


def usable() -> bool:
    """Whether the compiled transition can be used (warns once when it cannot)."""
    global _WARNED
    if AVAILABLE:
        chipmunk_api()
        return True
    if not _WARNED:
        warnings.warn(f"Flatland's compiled transition is not built ({_REASON}); the Python reference runs, "
                      "many times slower. Reinstall with a C compiler: pip install -e .", RuntimeWarning,
                      stacklevel=3)
        _WARNED = True
    return False


def cast(ctype: str, cdata):
    """A pymunk pointer as a pointer of this extension's ffi."""
    return ffi.cast(ctype, address(cdata))


__all__ = ["AVAILABLE", "address", "cast", "chipmunk_api", "ffi", "lib", "usable"]
