"""The body of a plain numeric export parsed straight into float64 columns, in one pass
over the bytes (numba), block by block: what a long log costs to read.

Only the layout the writer produces and most exports have is accepted: every line has
the plan's number of fields and ends in LF or CRLF; a used cell is empty (NaN) or
``-?D+[<decimal mark>D+][(e|E)[+-]D+]`` (the other mark too, unless it is the delimiter:
counted, for the reader's warning); a framing or ignored cell holds anything but a quote.
Anything else (a blank line, a lone CR, a quote, a ``+``, ``nan``, a text cell, a
trailing delimiter, a short or long row) gives up on the whole file: the caller then
reads it the general way, which accepts more and names the line of every bad cell.

Why the values are exact (bit for bit those of pyarrow's and Python's correctly rounded
parsers): a cell of at most 18 digits is the integer ``m`` of its digits times ``10**e``;
when ``m <= 2**53`` and ``|e| <= 22`` both ``m`` and ``10**|e|`` are exact doubles, so one
IEEE multiplication or division rounds the exact decimal value once, correctly (Clinger's
fast path; no fused or reordered operation, as numba compiles without fastmath). Every
other cell (more digits, a larger exponent) is noted and parsed by Python's ``float`` from
its text. An export's cells (a sensor's few digits) all take the fast path; a file of
17-digit ``repr`` values leaves more than ``_SLOW_CAP`` cells of a block to Python and is
read by Arrow instead.

Why it is fast: the digits are read 8 at a time as one little-endian word (SWAR, as in
fast_float), so a cell costs no branch per digit. For the 1 M-row exports of
benchmarks/bench_import.py (21 columns, 144 MB) it took 0.68–0.77 s where pandas' C
parser took 1.07–1.16 s and Arrow's on one thread 1.25–1.27 s (medians of 7 alternating
runs in one process, 2 shared cores at load 3).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from numba.cpython.unsafe.numbers import trailing_zeros

from ..._aot import compiled

BLOCK = 8 << 20  # bytes read and parsed at a time: the text is never held whole
_SLOW_CAP = 1 << 16  # cells per block left to Python's float; more: the general reader is as fast
_P10 = np.array([10.0 ** k for k in range(23)])  # exact doubles up to 1e22
_TWO53 = 1 << 53

_OK, _GIVE_UP, _FULL = 0, 1, 2


_ASCII_ZEROS = np.uint64(0x3030303030303030)
_SEVENTY_SIX = np.uint64(0x7676767676767676)
_HIGH_BITS = np.uint64(0x8080808080808080)
_POW10 = np.array([10 ** k for k in range(9)], dtype=np.int64)


@intrinsic
def _load8(typingctx, array, pos):
    """The 8 bytes at ``array[pos:]`` as one little-endian uint64 (one unaligned load)."""
    def codegen(context, builder, signature, args):
        data = context.make_array(signature.args[0])(context, builder, args[0]).data
        ptr = builder.bitcast(builder.gep(data, [args[1]]), ir.IntType(64).as_pointer())
        return builder.load(ptr, align=1)

    return types.uint64(array, pos), codegen


@njit(cache=True, inline="always")
def _digits(buf, pos):
    """(count, value) of the decimal digits at ``buf[pos:]``, up to 8 of them, without a
    branch per digit (SWAR: the 8 bytes as one uint64, as in fast_float). ``buf`` has 8
    readable bytes after every position a scan can reach."""
    x = _load8(buf, pos) ^ _ASCII_ZEROS  # a digit's byte is now 0…9
    # a byte's high bit is set where it is not a digit; a carry only reaches bytes after it
    stop = ((x + _SEVENTY_SIX) | x) & _HIGH_BITS
    count = 8 if stop == 0 else np.int64(trailing_zeros(stop)) >> 3
    if count == 0:
        return 0, np.int64(0)
    x <<= np.uint64(64 - 8 * count)  # the digits to the top bytes: leading zeros below
    x = x * np.uint64(10) + (x >> np.uint64(8))
    x = (((x & np.uint64(0x000000FF000000FF)) * np.uint64(0x000F424000000064)
          + ((x >> np.uint64(16)) & np.uint64(0x000000FF000000FF)) * np.uint64(0x0000271000000001))
         >> np.uint64(32))
    return count, np.int64(x & np.uint64(0xFFFFFFFF))


@njit(cache=True, nogil=True)
def _parse_block(buf, pos, end, table, row0, col_of_field, delim, decimal, alt, p10, slow, mixed):
    """Parse the lines of ``buf[pos:end]`` into ``table[:, row0:]``.

    buf           (m,) uint8, the block's bytes; ``buf[:end]`` is whole lines, the last
                  one ending in LF (the caller adds one after a file's unterminated last
                  line): every scan stops at it, so no scan checks ``end``
    table         (k, n) float64, the columns; ``col_of_field`` (fields,) int64 the row
                  of ``table`` each field goes to, -1 for a field that is skipped
    alt           the other decimal mark, read too (a stray cell of an export that mixes
                  them), -1 where it is the delimiter
    slow          (cap, 4) int64: (row, table row, start, stop) of each cell left to Python
    mixed         (2,) int64: cells read with ``alt`` so far, and the row of the first
    Returns (status, rows parsed, slow cells, where it stopped): ``_FULL`` when ``table``
    has no room for the next line, which starts there.
    """
    nfields = col_of_field.shape[0]
    n_rows = table.shape[1]
    row = row0
    nslow = 0
    while pos < end:
        if row >= n_rows:
            return _FULL, row - row0, nslow, pos
        for field in range(nfields):
            col = col_of_field[field]
            if col < 0:  # a skipped field: anything up to the delimiter but a quote or a line break
                c = buf[pos]
                while c != delim and c != 10 and c != 13:
                    if c == 34:
                        return _GIVE_UP, row - row0, nslow, pos
                    pos += 1
                    c = buf[pos]
            else:
                start = pos
                neg = buf[pos] == 45  # '-'
                pos += neg
                count, m = _digits(buf, pos)
                pos += count
                nint = count
                while count == 8:  # (m wraps after 18 digits: such a cell is left to Python below)
                    count, more = _digits(buf, pos)
                    m = m * _POW10[count] + more
                    pos += count
                    nint += count
                nfrac = 0
                c = buf[pos]
                if (c == decimal or c == alt) and nint > 0:  # noqa: SIM109 (numba: two compares)
                    if c == alt:
                        if mixed[0] == 0:
                            mixed[1] = row
                        mixed[0] += 1
                    pos += 1
                    count = 8
                    while count == 8:
                        count, more = _digits(buf, pos)
                        m = m * _POW10[count] + more
                        pos += count
                        nfrac += count
                    if nfrac == 0:
                        return _GIVE_UP, row - row0, nslow, pos
                exp10 = -nfrac
                if nint == 0:
                    c = buf[pos]
                    if neg or (c != delim and c != 10 and c != 13):
                        return _GIVE_UP, row - row0, nslow, pos
                    table[col, row] = np.nan  # an empty cell, as the general reader reads it
                else:
                    c = buf[pos]
                    if c == 101 or c == 69:  # 'e' 'E'
                        pos += 1
                        eneg = buf[pos] == 45
                        if eneg or buf[pos] == 43:
                            pos += 1
                        e = 0
                        p2 = pos
                        d = np.int64(buf[pos]) - 48
                        while 0 <= d <= 9:
                            if e < 100000:
                                e = e * 10 + d
                            pos += 1
                            d = np.int64(buf[pos]) - 48
                        if pos == p2:
                            return _GIVE_UP, row - row0, nslow, pos
                        exp10 += -e if eneg else e
                    # at most 18 digits (leading zeros too): m is exact in an int64
                    if nint + nfrac <= 18 and m <= _TWO53 and -22 <= exp10 <= 22:
                        v = float(m) * p10[exp10] if exp10 >= 0 else float(m) / p10[-exp10]
                        table[col, row] = -v if neg else v
                    else:
                        if nslow >= slow.shape[0]:
                            return _GIVE_UP, row - row0, nslow, pos
                        slow[nslow, 0] = row
                        slow[nslow, 1] = col
                        slow[nslow, 2] = start
                        slow[nslow, 3] = pos
                        nslow += 1
            # the field's end: the delimiter, or the line's end after the last field
            c = buf[pos]
            if field < nfields - 1:
                if c != delim:
                    return _GIVE_UP, row - row0, nslow, pos
                pos += 1
            elif c == 10:
                pos += 1
            elif c == 13 and buf[pos + 1] == 10:
                pos += 2
            else:
                return _GIVE_UP, row - row0, nslow, pos
        row += 1
    return _OK, row - row0, nslow, pos


@njit(cache=True, nogil=True)
def _close_gaps(flat, n, cap, k):
    """Move row i of a (k, cap) table (flat) to ``flat[i*n:(i+1)*n]``, in order: each
    destination lies before its source, so a forward copy never reads what it wrote."""
    for i in range(1, k):
        src = i * cap
        dst = i * n
        for j in range(n):
            flat[dst + j] = flat[src + j]


def read_numbers(path: Path, offset: int, col_of_field: np.ndarray, k: int, delimiter: str,
                 decimal: str, mixed: np.ndarray | None = None) -> np.ndarray | None:
    """The (k, n) float64 columns of the file's body from byte ``offset``: one array, each
    column contiguous, exactly n rows (so that three adjacent columns are an (n, 3) view);
    None when the body is not the plain layout above. A cell with the other decimal mark
    (unless that is the delimiter) is read too; ``mixed`` (2,) int64, when given, gets
    their count and the row of the first."""
    body = path.stat().st_size - offset
    if body <= 0 or sys.byteorder != "little":  # (the digits are read as little-endian words)
        return None
    buf = bytearray(BLOCK + 16)  # room for the LF after an unterminated last line, and 8 bytes to read past it
    view = memoryview(buf)
    array = np.frombuffer(buf, dtype=np.uint8)
    slow = np.empty((_SLOW_CAP, 4), dtype=np.int64)
    delim, dec = ord(delimiter), ord(decimal)
    alt = ord("." if decimal == "," else ",")
    alt = -1 if alt == delim else alt
    counts = np.zeros(2, dtype=np.int64)
    table = None
    parse = compiled(_parse_block)  # its ahead-of-time build when installed (yawtune._aot)
    have = row = done = 0  # done: the body's bytes parsed in earlier blocks
    final = False
    with open(path, "rb", buffering=0) as fh:
        fh.seek(offset)
        while not final:
            got = fh.readinto(view[have:BLOCK])
            final = got == 0
            have += got
            if final and have and buf[have - 1] != 10:
                buf[have] = 10  # the unterminated last line ends like the others (the buffer has room)
                have += 1
            end = buf.rfind(b"\n", 0, have) + 1
            if end <= 0:
                if have == BLOCK:
                    return None  # a line longer than a block: not an export's
                continue
            if table is None:  # the lines of the first block give the length, with room to spare
                rows = int(body * buf.count(b"\n", 0, end) / end * 1.05) + 1024
                table = np.empty((k, rows))
            pos = 0
            while True:
                status, parsed, nslow, pos = parse(array, pos, end, table, row, col_of_field, delim, dec, alt,
                                                   _P10, slow, counts)
                if status == _GIVE_UP:
                    return None
                for r, c, a, b in slow[:nslow]:
                    text = bytes(buf[a:b])
                    table[c, r] = float(text.replace(b",", b".") if delim != 44 else text)
                row += parsed
                if status == _OK:
                    break
                # the estimate was short: the lines so far give a new one (the old and the new
                # table are held together once, so the new one should be the last)
                grown = np.empty((k, max(int(body * row / (done + pos) * 1.05), row) + 1024))
                grown[:, :row] = table[:, :row]
                table = grown
            view[:have - end] = buf[end:have]  # the cut line moves to the front
            have -= end
            done += end
    if table is None or row == 0:
        return None
    if mixed is not None:
        mixed[:] = counts
    if row < table.shape[1]:
        compiled(_close_gaps)(table.reshape(-1), row, table.shape[1], k)
        table.resize((k, row), refcheck=False)  # realloc: the unused tail goes back
    return table
