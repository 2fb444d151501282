"""Row operations over a few lanes (one value per cell) as vector instructions, for numba kernels.

A kernel that adds a cell row (6 cells: 6 values) per spike spends its time in scalar loads, adds
and stores: numba leaves such short, unrolled row loops scalar, because LLVM's SLP vectoriser,
which would pack them, is off in numba (``NUMBA_SLP_VECTORIZE=0``, after miscompilations in
it), and switching it on would act on every kernel of the process. These intrinsics emit the
vector instructions themselves, for one row at a time: the row is cut into chunks of 4, then 2,
then 1 lanes, each loaded, converted, added and stored as one vector.

Each lane gets exactly the IEEE operations the scalar loop ``for j in range(n): y[j] += w[j]``
performs, in the same order, with no fast-math flags (no fused multiply-add, no reassociation),
so the results are bit for bit those of the scalar code (tests/network/test_lanes.py).

The number of lanes is the length of a tuple argument (``lanes``, a tuple of n zeros: the cell
count as a type, as the kernels already pass it), so each cell count compiles its own code. The
rows are the last dimension of C-contiguous arrays; the indices are not bounds-checked.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic

CHUNKS = (4, 2, 1)
"""vector widths a row is cut into, widest first"""


def chunks(n: int) -> list[tuple[int, int]]:
    """``(first lane, width)`` of each vector chunk of an ``n``-lane row."""
    out, start = [], 0
    for width in CHUNKS:
        while n - start >= width:
            out.append((start, width))
            start += width
    return out


def _check_rows(name: str, **arrays) -> None:
    for arg, ty in arrays.items():
        if not (isinstance(ty, types.Array) and ty.ndim == 2 and ty.layout == "C"
                and isinstance(ty.dtype, types.Float)):
            raise TypingError(f"{name}: {arg} must be a C-contiguous 2-d float array, got {ty}")


def _row_pointer(context, builder, aryty, ary, index, index_type):
    """Pointer to element 0 of row ``index`` (of type ``index_type``) of a C-contiguous 2-d array."""
    arr = context.make_array(aryty)(context, builder, ary)
    zero = context.get_constant(types.intp, 0)
    inds = [context.cast(builder, index, index_type, types.intp), zero]
    return cgutils.get_item_pointer(context, builder, aryty, arr, inds)


def _align(elem) -> int:
    """The element's own alignment (a row is element-aligned, not vector-aligned)."""
    return 8 if isinstance(elem, ir.DoubleType) else 4


def _convert(builder, value, src, dst, width: int):
    """A vector of ``width`` lanes from element type ``src`` to ``dst`` (float -> double is exact)."""
    if src == dst:
        return value
    target = ir.VectorType(dst, width)
    return builder.fpext(value, target) if isinstance(dst, ir.DoubleType) else builder.fptrunc(value, target)


def _wider(a, b):
    """The type numba computes ``a + b`` in: double if either is."""
    return a if isinstance(a, ir.DoubleType) else b


@intrinsic
def add_row(typingctx, y, t, w, i, lanes):
    """``y[t, :n] += w[i, :n]`` for the ``n = len(lanes)`` lanes, nothing when ``lanes`` is empty.

    Each lane is what numba's scalar ``y[t, j] += w[i, j]`` gives: the sum in float64 if either
    array is float64 (float32 widened exactly), stored in ``y``'s dtype."""
    if not isinstance(lanes, types.BaseTuple):
        raise TypingError(f"add_row: lanes must be a tuple, got {lanes}")
    n = len(lanes)
    if n:                          # with no lanes nothing is read: any array (an empty slice) will do
        _check_rows("add_row", y=y, w=w)
    for arg, ty in (("t", t), ("i", i)):
        if not isinstance(ty, types.Integer):
            raise TypingError(f"add_row: {arg} must be an integer, got {ty}")

    def codegen(context, builder, signature, args):
        yv, tv, wv, iv, _ = args
        if n == 0:
            return context.get_dummy_value()
        y_elem, w_elem = context.get_value_type(y.dtype), context.get_value_type(w.dtype)
        wide = _wider(y_elem, w_elem)
        y_row = _row_pointer(context, builder, y, yv, tv, t)
        w_row = _row_pointer(context, builder, w, wv, iv, i)
        for first, width in chunks(n):
            a = _convert(builder, _vload(builder, y_row, first, width, y_elem), y_elem, wide, width)
            b = _convert(builder, _vload(builder, w_row, first, width, w_elem), w_elem, wide, width)
            _vstore(builder, _convert(builder, builder.fadd(a, b), wide, y_elem, width), y_row, first, width, y_elem)
        return context.get_dummy_value()

    return types.void(y, t, w, i, lanes), codegen


@intrinsic
def sum_rows(typingctx, q, rows, start, stop, lanes):
    """For each lane ``j < n = len(lanes)``: ``lanes[j] + q[rows[start], j] + ... + q[rows[stop - 1], j]``,
    summed left to right in vector registers, as a tuple of ``lanes``' dtype.

    ``lanes`` is the starting value (the kernels pass zeros) and sets the accumulator's dtype:
    float64, or ``q``'s own; float32 rows of ``q`` are widened exactly, as the scalar loop
    ``acc = tuple_setitem(acc, j, acc[j] + q[rows[m], j])`` does."""
    empty = isinstance(lanes, types.BaseTuple) and len(lanes) == 0
    if not (empty or isinstance(lanes, types.UniTuple) and isinstance(lanes.dtype, types.Float)):
        raise TypingError(f"sum_rows: lanes must be a tuple of floats, got {lanes}")
    _check_rows("sum_rows", q=q)
    if not empty and lanes.dtype != q.dtype and lanes.dtype != types.float64:
        raise TypingError(f"sum_rows: lanes must be float64 or q's dtype ({q.dtype}), got {lanes.dtype}")
    if not (isinstance(rows, types.Array) and rows.ndim == 1 and isinstance(rows.dtype, types.Integer)):
        raise TypingError(f"sum_rows: rows must be a 1-d integer array, got {rows}")
    for arg, ty in (("start", start), ("stop", stop)):
        if not isinstance(ty, types.Integer):
            raise TypingError(f"sum_rows: {arg} must be an integer, got {ty}")
    n = len(lanes)
    out = lanes if empty else types.UniTuple(lanes.dtype, n)

    def codegen(context, builder, signature, args):
        qv, rv, start_v, stop_v, lanes_v = args
        if n == 0:
            return context.make_tuple(builder, out, [])
        q_elem, acc_elem = context.get_value_type(q.dtype), context.get_value_type(lanes.dtype)
        intp, i32 = context.get_value_type(types.intp), ir.IntType(32)
        rows_arr = context.make_array(rows)(context, builder, rv)
        first_m = context.cast(builder, start_v, start, types.intp)
        stop_m = context.cast(builder, stop_v, stop, types.intp)
        parts = chunks(n)
        initial = []                                  # the lanes' values, packed into the chunks' vectors
        for first, width in parts:
            vec = ir.Constant(ir.VectorType(acc_elem, width), ir.Undefined)
            for k in range(width):
                vec = builder.insert_element(vec, builder.extract_value(lanes_v, first + k), ir.Constant(i32, k))
            initial.append(vec)

        entry = builder.basic_block
        head = builder.append_basic_block("sum_rows.head")
        body = builder.append_basic_block("sum_rows.body")
        done = builder.append_basic_block("sum_rows.done")
        builder.branch(head)

        builder.position_at_end(head)
        m = builder.phi(intp, "m")
        m.add_incoming(first_m, entry)
        accs = []
        for vec in initial:
            acc = builder.phi(vec.type)
            acc.add_incoming(vec, entry)
            accs.append(acc)
        builder.cbranch(builder.icmp_signed("<", m, stop_m), body, done)

        builder.position_at_end(body)
        row = builder.load(cgutils.get_item_pointer(context, builder, rows, rows_arr, [m]))      # rows[m]
        q_row = _row_pointer(context, builder, q, qv, row, rows.dtype)
        new = [builder.fadd(acc, _convert(builder, _vload(builder, q_row, first, width, q_elem), q_elem, acc_elem,
                                          width))
               for acc, (first, width) in zip(accs, parts)]
        m_next = builder.add(m, ir.Constant(intp, 1))
        body_end = builder.basic_block
        builder.branch(head)
        m.add_incoming(m_next, body_end)
        for acc, value in zip(accs, new):
            acc.add_incoming(value, body_end)

        builder.position_at_end(done)
        values = [builder.extract_element(acc, ir.Constant(i32, k)) for acc, (_, width) in zip(accs, parts)
                  for k in range(width)]
        return context.make_tuple(builder, out, values)

    return out(q, rows, start, stop, lanes), codegen


def _vload(builder, ptr, start: int, width: int, elem):
    """Lanes ``start:start + width`` of the row at ``ptr`` (elements ``elem``) as one vector."""
    at = builder.gep(ptr, [ir.Constant(ir.IntType(64), start)])
    return builder.load(builder.bitcast(at, ir.VectorType(elem, width).as_pointer()), align=_align(elem))


def _vstore(builder, value, ptr, start: int, width: int, elem) -> None:
    """Store the vector ``value`` into lanes ``start:start + width`` of the row at ``ptr``."""
    at = builder.gep(ptr, [ir.Constant(ir.IntType(64), start)])
    builder.store(value, builder.bitcast(at, ir.VectorType(elem, width).as_pointer()), align=_align(elem))
