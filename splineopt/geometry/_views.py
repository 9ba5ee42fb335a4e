"""Views of the compiled driver's packed buffers (numba): the arrays of a float or integer buffer ``F`` / ``I``
at the offsets and shapes of a layout table ``lay`` (one row per array: offset, then up to three dimensions), as
C-contiguous views without copies.  Used by :mod:`._sweep_driver` and :mod:`._query_kernels` on the same
buffers."""

from __future__ import annotations

from numba import njit, types

try:  # numba's array-construction internals (stable since 0.50; a numba without them takes reshape)
    from numba.core import cgutils
    from numba.core.imputils import impl_ret_borrowed
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array, populate_array
except ImportError:  # pragma: no cover
    intrinsic = None

__all__ = ["_f1", "_f2", "_f3"]


@njit(cache=True, inline="always")
def _reshaped(a, shape):  # pragma: no cover
    """The C-contiguous view of shape ``shape`` of the contiguous 1-D array ``a`` by numba's reshape."""
    return a.reshape(shape)


if intrinsic is not None:
    @intrinsic
    def _c_view(typingctx, a, shape):
        """The C-contiguous view of shape ``shape`` (a tuple of integers) of the contiguous 1-D array ``a``, whose
        size the caller has checked to be the shape's product (a reshape without numba's call into its C helper,
        which costs about 50 ns)."""
        if not (isinstance(a, types.Array) and a.ndim == 1 and a.layout == "C" and isinstance(shape, types.UniTuple)
                and isinstance(shape.dtype, types.Integer)):
            return None
        retty = a.copy(ndim=len(shape), layout="C")

        def codegen(context, builder, sig, args):
            aryty, shapety = sig.args
            ary = make_array(aryty)(context, builder, args[0])
            out = make_array(sig.return_type)(context, builder)
            dims = [context.cast(builder, d, shapety.dtype, types.intp) for d in cgutils.unpack_tuple(builder, args[1])]
            stride = ary.itemsize
            strides = []
            for d in reversed(dims):
                strides.insert(0, stride)
                stride = builder.mul(stride, d)
            populate_array(out, data=ary.data, shape=dims, strides=strides, itemsize=ary.itemsize, meminfo=ary.meminfo,
                           parent=ary.parent)
            return impl_ret_borrowed(context, builder, sig.return_type, out._getvalue())

        return retty(a, shape), codegen
else:  # pragma: no cover
    _c_view = _reshaped


@njit(cache=True)
def _f1(F, lay, i):  # pragma: no cover
    """Array ``i`` of the layout table ``lay`` (1-D) in the buffer ``F``."""
    o = lay[i, 0]
    return F[o:o + lay[i, 1]]


@njit(cache=True)
def _f2(F, lay, i):  # pragma: no cover
    """Array ``i`` of the layout table ``lay`` (2-D, C order) in the buffer ``F``."""
    o = lay[i, 0]
    n0, n1 = lay[i, 1], lay[i, 2]
    x = F[o:o + n0 * n1]
    if x.shape[0] != n0 * n1 or n0 < 0 or n1 < 0:
        raise ValueError("the layout table does not fit the buffer")
    return _c_view(x, (n0, n1))


@njit(cache=True)
def _f3(F, lay, i):  # pragma: no cover
    """Array ``i`` of the layout table ``lay`` (3-D, C order) in the buffer ``F``."""
    o = lay[i, 0]
    n0, n1, n2 = lay[i, 1], lay[i, 2], lay[i, 3]
    x = F[o:o + n0 * n1 * n2]
    if x.shape[0] != n0 * n1 * n2 or n0 < 0 or n1 < 0 or n2 < 0:
        raise ValueError("the layout table does not fit the buffer")
    return _c_view(x, (n0, n1, n2))
