"""Compilation helpers of the kernels: :func:`borrowing`, numba's ``njit`` without reference
counting, and :func:`c_view`, a reshape without checks.

Numba counts references to every array a compiled function holds: each view it makes and each
array of a structure it passes on costs an atomic increment and decrement (the step kernel's
compiled code held 476 increment and 860 decrement sites; moving one random walker took 194 ns
with them and 97 ns without). A function that
allocates nothing and returns no array only ever borrows arrays its caller owns, so it needs
none of those counts.
"""

from __future__ import annotations

from typing import Any, Callable, Optional

import numba
from numba import njit
from numba.core import cgutils, types
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array


def _c_view_python(a, shape):
    """:func:`c_view` without the JIT (``NUMBA_DISABLE_JIT=1``): ``a.reshape(shape)``."""
    return a.reshape(shape)


@intrinsic
def _c_view(typingctx, a, shape):
    """:func:`c_view` in compiled code: a view of ``a``'s data with the C strides of ``shape``."""
    if not (
        isinstance(a, types.Array)
        and a.ndim == 1
        and a.layout == "C"
        and isinstance(shape, types.BaseTuple)
        and all(isinstance(t, types.Integer) for t in shape.types)
    ):
        return None
    nd = shape.count
    ret = a.copy(ndim=nd, layout="C")

    def codegen(context, builder, sig, args):
        src = make_array(sig.args[0])(context, builder, args[0])
        intp = context.get_value_type(types.intp)
        dims = [
            context.cast(builder, v, t, types.intp)
            for v, t in zip(cgutils.unpack_tuple(builder, args[1], nd), shape.types)
        ]
        step = src.itemsize
        strides = [step] * nd
        for k in range(nd - 1, 0, -1):
            step = builder.mul(step, dims[k])
            strides[k - 1] = step
        out = make_array(ret)(context, builder)
        populate_array(
            out,
            data=src.data,
            shape=cgutils.pack_array(builder, dims, intp),
            strides=cgutils.pack_array(builder, strides, intp),
            itemsize=src.itemsize,
            meminfo=src.meminfo,
            parent=src.parent,
        )
        return impl_ret_borrowed(context, builder, ret, out._getvalue())

    return ret(a, shape), codegen


#: The 1D C-contiguous array ``a`` (exactly ``prod(shape)`` items) seen as a C-contiguous array of
#: ``shape`` (a tuple of ints): what ``a.reshape(shape)`` gives. Compiled, it is the intrinsic
#: :func:`_c_view`, which skips reshape's checks (a compiled ``reshape`` costs about 30 ns, this view
#: nothing beyond the array it builds); with ``NUMBA_DISABLE_JIT=1`` it is ``a.reshape(shape)``.
#: (An ``@overload`` of a Python function that calls the intrinsic, inlined, corrupted the views.)
c_view = _c_view_python if numba.config.DISABLE_JIT else _c_view  # type: ignore[attr-defined]


def borrowing(fn: Optional[Callable] = None, *, inline: bool = False, signature: Optional[str] = None) -> Any:
    """``njit(cache=True)`` compiled without reference counting (numba's ``_nrt=False``), for
    kernels that allocate nothing and return no array: every array they touch is borrowed from
    a caller that holds it. An allocation inside one fails at compile time, never at run time.
    ``inline``: inline into the caller in numba's IR (``inline="always"``); ``signature``: an
    explicit signature, compiled at import. Use as ``@borrowing`` or ``@borrowing(inline=True)``."""
    opts: dict[str, Any] = {"cache": True, "_nrt": False}
    if inline:
        opts["inline"] = "always"

    def wrap(f: Callable) -> Any:
        return njit(signature, **opts)(f) if signature is not None else njit(**opts)(f)

    return wrap(fn) if fn is not None else wrap
