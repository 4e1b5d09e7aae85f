"""Raw float64* / int64* from an address (int64), for the compiled robot step's address table.

The fused step (robots.fused, robots.fused_loop) reads Pinocchio's Data in place through addresses:
numba's dispatch costs about 0.1 µs per array argument, so one table of addresses is cheaper than
many arrays.
"""

from __future__ import annotations

from typing import Any

from numba import types
from numba.extending import intrinsic


@intrinsic
def _f64_pointer(typingctx, addr):
    """A float64* from an address (int64)."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


# (alike _f64_pointer by shape: one @intrinsic per pointer type, a fixed typing signature each, kept explicit)
@intrinsic
def _i64_pointer(typingctx, addr):
    """An int64* from an address (int64)."""
    sig = types.CPointer(types.int64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int64)))

    return sig, codegen


f64: Any = _f64_pointer  # (typed Any: called from compiled code only, as f64(address))
i64: Any = _i64_pointer
