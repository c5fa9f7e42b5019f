"""The C emitter: ``fuzzy_tables.h`` and ``fuzzy_tables.c`` from a :class:`~codegen.tables.TableSet`.

The C is integer-only C99 that SDCC (pic14, pic16) and XC8 accept: ``stdint.h`` types,
``const`` tables (program memory on the PIC), braces always, ``static`` helpers, no
division anywhere: the cell comes from shifts and masks (:mod:`codegen.grid`).  The
interpolation comes in two variants that compute the same exact result
(:mod:`codegen.model`): on pic14 (no multiplier) the products with the 4-bit fractions
are Horner shift-adds on file-scope state that ``FIS_RAM_AT`` may place at fixed addresses,
in inline assembly on SDCC's pic14 (``RETLW`` table reads through a jump helper; the C
``fis_mul4`` form for other compilers); on the PIC18 (``__SDCC_pic16``, ``_PIC18``, or
``-DFIS_USE_HW_MULTIPLY`` for host tests) only 8x8 -> 16 bit products, one ``MULWF`` each,
on SDCC's pic16 in inline assembly: the whole ``fis_eval_q`` for 17-node axes, else each
cell row and the final step (the C form for every other compiler).
An output whose nodes are another's mirrored in the first input (:func:`mirror_sources`)
reads that output's table with the rows reversed instead of storing its own.

Entry points, for prefix ``fis`` (the default) and a rule base with inputs ``a``, ``b``
and outputs ``y1..yN``::

    void fis_eval_q(<int8_t|uint8_t> a_q, <int8_t|uint8_t> b_q);   /* into fis_out_q[] */
    void fis_eval(<int8_t|uint8_t> a_q, <int8_t|uint8_t> b_q, int8_t *y1_q, ..., int8_t *yN_q);
    void fis_eval_n(<int8_t|uint8_t> a_q, <int8_t|uint8_t> b_q, int8_t out_q[FIS_N_OUTPUTS]);

The last two are wrappers, left out with ``-DFIS_EVAL_Q_ONLY``.  For the ball controller
the second is
``void fis_eval(int8_t x_offset_q, uint8_t box_size_q, int8_t *left_rate_q, int8_t *right_rate_q);``.

Just under 1,000 lines, kept as one module on purpose: it is one concept (the C text of
one table set), and its helpers only make sense read next to the ``emit_c`` that strings
them together (the two interpolation variants share the banner, tables and entry points).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.grid import BLOCK_CODES, BLOCK_SHIFTS, FRAC_BITS, Axis
from codegen.model import NODE_BIAS
from codegen.report import ErrorReport
from codegen.tables import TableSet
from fuzzy.version import fuzzytrack_version

__all__ = ["CSources", "comment_text", "emit_c", "generator_version", "mirror_sources", "write_c"]

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def generator_version() -> str:
    """``fuzzytrack <version>`` of the installed distribution (:func:`fuzzy.version.fuzzytrack_version`)."""
    return f"fuzzytrack {fuzzytrack_version()}"


@dataclass(frozen=True, slots=True)
class CSources:
    """The emitted header and source text, and their file names."""

    header_name: str
    header: str
    source_name: str
    source: str


def _times_const(var: str, n: int, ctype: str = "uint16_t") -> str:
    """``var * n`` as shift-adds in ``ctype`` (SDCC's pic14 multiply is a slow library call)."""
    terms = [
        f"({ctype})({var} << {b})" if b else f"({ctype}){var}" for b in range(n.bit_length()) if n >> b & 1
    ]
    terms.reverse()
    return " + ".join(terms) if terms else "0u"


def _axis_doc(axis: Axis, name: str) -> str:
    s = axis.uniform_shift
    if s is not None:
        return f"{name}: {axis.n_nodes} nodes, uniform span {1 << s} codes"
    shifts = axis.block_shifts or ()
    spans = "/".join(str(1 << k) for k in shifts)
    return f"{name}: {axis.n_nodes} nodes, spans per 32-code block {spans}"


def _locate_c(axis: Axis, u: str, i: str, f: str, table: str) -> list[str]:
    """C lines setting ``i`` (cell) and ``f`` (4-bit fraction) from unsigned code ``u``."""
    s = axis.uniform_shift
    if s is not None:
        lines = [f"    {i} = (uint8_t)({u} >> {s});" if s < 8 else f"    {i} = 0u;"]
        mask = (1 << s) - 1
        if s <= FRAC_BITS:
            frac = (
                f"(uint8_t)(({u} & {mask}u) << {FRAC_BITS - s})"
                if s < FRAC_BITS
                else f"(uint8_t)({u} & {mask}u)"
            )
        else:
            frac = f"(uint8_t)(({u} & {mask}u) >> {s - FRAC_BITS})"
        lines.append(f"    {f} = {frac};")
        return lines
    block_shift = BLOCK_CODES.bit_length() - 1
    lines = [
        f"    e = {table}[{u} >> {block_shift}];",
        f"    w = (uint8_t)({u} & {BLOCK_CODES - 1}u);",
        "    switch (e & 3u) {",
    ]
    for code, sh in enumerate(BLOCK_SHIFTS):
        label = f"case {code}u:" if code < len(BLOCK_SHIFTS) - 1 else "default:"
        mask = (1 << sh) - 1
        if sh < FRAC_BITS:
            frac = f"(uint8_t)((w & {mask}u) << {FRAC_BITS - sh})"
        elif sh == FRAC_BITS:
            frac = f"(uint8_t)(w & {mask}u)"
        else:
            frac = f"(uint8_t)((w & {mask}u) >> {sh - FRAC_BITS})"
        lines += [
            f"    {label}",
            f"        {i} = (uint8_t)((e >> 2) + (w >> {sh}));",
            f"        {f} = {frac};",
            "        break;",
        ]
    lines.append("    }")
    return lines


def _block_bytes(axis: Axis) -> list[int]:
    shifts = axis.block_shifts
    assert shifts is not None
    out: list[int] = []
    base = 0
    for s in shifts:
        out.append(base << 2 | BLOCK_SHIFTS.index(s))
        base += BLOCK_CODES >> s
    return out


def _format_table(values: np.ndarray, row_comments: Sequence[str], indent: str = "    ") -> str:
    rows = []
    for r, comment in zip(values, row_comments, strict=True):
        rows.append(f"{indent}{', '.join(f'{int(x):3d}' for x in r)}, /* {comment_text(comment)} */")
    return "\n".join(rows)


def _banner(tables: TableSet, file_name: str, report: ErrorReport | None, command: str | None) -> str:
    q = tables.quant
    src = tables.source
    lines = [
        f"{file_name}: fixed-point lookup tables of a two-input fuzzy rule base.",
        f"Generated by {generator_version()} (codegen.emit_c). DO NOT EDIT: regenerate instead.",
    ]
    if command:
        lines.append(f"Command: {command}")
    if src is not None:
        lines += [f"Rule file: {src.path}", f"Rule file sha256: {src.sha256}"]
    lines.append(f"Grid: {tables.grid.label}, fit {tables.method}, {tables.table_bytes} table bytes")
    n_nodes = tables.grid.shape[0] * tables.grid.shape[1]
    for b, a in mirror_sources(tables).items():
        lines.append(
            f"  {b} = {a} mirrored in {q.inputs[0].name} (exactly, on every node): stored once, "
            f"{tables.table_bytes - n_nodes} bytes in the C"
        )
    lines += [
        "  " + _axis_doc(tables.grid.axes[0], q.inputs[0].name),
        "  " + _axis_doc(tables.grid.axes[1], q.inputs[1].name),
        "Q formats (round_half_away rounds halves away from zero):",
    ]
    lines += ["  " + qi.describe() for qi in q.inputs]
    lines += ["  " + qo.describe() for qo in q.outputs]
    lines += [
        f"Tables hold node + {NODE_BIAS} (0..{2 * NODE_BIAS}); bilinear interpolation with 4-bit cell",
        "fractions in uint16_t, exact (no intermediate overflow), output rounded half up.",
    ]
    if report is not None:
        for o in report.outputs:
            lines.append(
                f"Error vs the rule base over all 65536 codes: {o.name} max {o.max_error:.6g} "
                f"({o.max_error_pct:.3f} % of range), rms {o.rms_error:.6g} ({o.rms_error_pct:.3f} %)"
            )
    # Every banner line carries text from the rule file (names, its path, the command line).
    body = "\n".join(f" * {comment_text(ln)}".rstrip() for ln in lines)
    return f"/*\n{body}\n */\n"


def comment_text(text: str) -> str:
    """``text`` made safe inside a C block comment: it cannot end the comment or open another.

    A rule file's names reach the generated C only inside comments (code uses
    :func:`codegen.fixedpoint.c_identifier`), so a name such as ``x */ int injected = 1; /*``
    must not close the comment: ``*/`` and ``/*`` get a space between the two characters,
    and characters outside printable ASCII (newlines, NUL, non-ASCII, which SDCC and XC8 may
    reject) are written as ``\\xNN``/``\\uNNNN`` escapes.

    Parameters
    ----------
    text : str
        Any text.
    """
    out = "".join(
        ch if " " <= ch <= "~" else (f"\\x{ord(ch):02x}" if ord(ch) < 0x100 else f"\\u{ord(ch):04x}")
        for ch in text
    )
    out = re.sub(r"\*(?=/)", "* ", out)
    return re.sub(r"/(?=\*)", "/ ", out)


def _hw_condition(prefix: str) -> str:
    """The preprocessor test that selects the 8x8-multiply variant (PIC18, or forced for host tests)."""
    return f"defined({prefix.upper()}_USE_HW_MULTIPLY) || defined(__SDCC_pic16) || defined(_PIC18)"


def mirror_sources(tables: TableSet) -> dict[str, str]:
    """Outputs whose nodes are another output's mirrored in the first input.

    Output ``b`` mirrors output ``a`` when ``nodes[b] == nodes[a][::-1, :]`` exactly (e.g.
    ``right_rate(x, box) == left_rate(-x, box)`` of a symmetric rule base, see
    :func:`codegen.tables.build_tables`).  The C then stores only ``a``'s table and reads
    it with the rows reversed for ``b``; the interpolation is the same arithmetic on the
    same node values, so the result is bit-exact with :mod:`codegen.model`.

    Returns
    -------
    dict of str -> str
        ``{b: a}`` for every mirrored output ``b`` (``a`` is stored, earlier in order).
    """
    out: dict[str, str] = {}
    names = [o.name for o in tables.quant.outputs]
    for j, b in enumerate(names):
        for a in names[:j]:
            if a not in out and np.array_equal(tables.nodes[b], tables.nodes[a][::-1, :]):
                out[b] = a
                break
    return out


#: Bytes of file-scope state of the emitted interpolation (``<P>_RAM_AT`` offsets).
#: On the PIC18 the rows are inline assembly that the compiler cannot see: the
#: variables it reads (ka, kb) and writes (ra, rb) are volatile, so that no store or load
#: of them is dropped or cached across the asm.
_RAM_COMMON = (("uint8_t", "f0", 0), ("uint8_t", "f1", 1))
_RAM_HW = (
    ("volatile uint16_t", "ka", 2),
    ("volatile uint16_t", "kb", 4),
    ("uint8_t", "g0", 6),
    ("uint8_t", "g1", 7),
    ("volatile uint16_t", "ra", 8),
    ("volatile uint16_t", "rb", 10),
    ("volatile uint16_t", "lo", 12),
    ("volatile uint8_t", "hi", 14),
)
#: The same holds for SDCC's pic14 cell in assembly: it reads ka and kb (which the C writes
#: twice, once per output, with no C read in between) and writes w (read by the C).
_RAM_SA = (
    ("volatile uint16_t", "ka", 2),
    ("volatile uint16_t", "kb", 4),
    ("uint16_t", "acc", 6),
    ("uint16_t", "r0", 8),
    ("uint16_t", "d", 10),
    ("uint8_t", "f", 12),
    ("volatile uint8_t", "w", 13),
)
_RAM_BYTES = 15


def _mul4_c(prefix: str) -> list[str]:
    """The pic14 multiply-accumulate by a 4-bit fraction (shifts and adds on file-scope state)."""
    p = prefix
    lines = [
        "/* acc = 16 * acc + f * d modulo 2^16 for the 4-bit fraction in the top nibble of f:",
        " * Horner over its bits, MSB first, each test one compare. Shifts and adds only (the",
        " * pic14 has no multiplier); every statement works on one variable in place, the form",
        " * SDCC's pic14 code needs no temporaries for. */",
        f"static void {p}_mul4(void)",
        "{",
    ]
    for bit in range(4):
        if bit:
            lines.append(f"    {p}_f += {p}_f;")
        lines += [
            f"    {p}_acc += {p}_acc;",
            f"    if ({p}_f >= 0x80u) {{",
            f"        {p}_acc += {p}_d;",
            "    }",
        ]
    return [*lines, "}", ""]


def _short(prefix: str, table: str) -> str:
    return table.removeprefix(prefix + "_").removesuffix("_nodes")


def _pair_sa_c(prefix: str, table: str) -> list[str]:
    """pic14: one row of a cell, ``16 w + f1 (w' - w)`` for the nodes at ``ka`` and ``ka + 1``."""
    p = prefix
    return [
        f"/* acc = 16 * w + f1 * (w' - w) for w = {table}[ka], w' = the next node (the model's",
        " * r0 or r1); ka moves on by one. */",
        f"static void {p}_row_{_short(p, table)}(void)",
        "{",
        f"    {p}_w = {table}[{p}_ka];",
        f"    {p}_acc = {p}_w;",
        f"    {p}_ka++;",
        f"    {p}_d = (uint16_t)((uint16_t){table}[{p}_ka] - {p}_w);",
        f"    {p}_f = {p}_f1;",
        f"    {p}_mul4();",
        "}",
        "",
    ]


def _col_sa_c(prefix: str) -> list[str]:
    """pic14: the last step of an output, between the rows, and its rounding."""
    p = prefix
    return [
        "/* With r1 in acc and r0 in r0: acc = 16 r0 + f0 (r1 - r0) (256 x the interpolant), and",
        f" * w = (acc + 128) >> 8, the output code + {NODE_BIAS} rounded half up. */",
        f"static void {p}_col(void)",
        "{",
        f"    {p}_d = (uint16_t)({p}_acc - {p}_r0);",
        f"    {p}_acc = {p}_r0;",
        f"    {p}_f = {p}_f0;",
        f"    {p}_mul4();",
        f"    {p}_w = (uint8_t)((uint16_t)({p}_acc + 128u) >> 8);",
        "}",
        "",
    ]


def _cell_sa_c(prefix: str, table: str) -> list[str]:
    """pic14: one output from rows ``ka`` (weight 16 - f0) and ``kb`` (f0), result in ``w``."""
    p = prefix
    row = f"{p}_row_{_short(p, table)}();"
    return [
        f"    {row}",
        f"    {p}_r0 = {p}_acc;",
        f"    {p}_ka = {p}_kb;",
        f"    {row}",
        f"    {p}_col();",
    ]


#: SDCC's pic14 port: the cell in inline assembly (the shift-add C above for other pic14 compilers).
_PIC14_ASM = "defined(__SDCC_pic14)"


def _rd_p14_c(prefix: str, k: str) -> list[str]:
    """pic14 (SDCC): the table read through ``k``, which holds the node's program address.

    A ``const`` table is a run of ``RETLW`` words; this helper jumps to the one at ``k``
    (``PCLATH:PCL``), whose ``RETLW`` returns to the caller with the node in W. SDCC's own
    read goes through ``__gptrget1`` (a generic pointer's tag test, the address passed in
    ``STK00``/``STK01``) after 16-bit address arithmetic through temporaries.  One call
    level, the same as ``__gptrget1``.  The caller has selected ``k``'s bank.
    """
    p = prefix
    return [
        f"/* W = the node at program address {p}_{k} (a RETLW of the table: jump there, it returns). */",
        f"static void {p}_rd_{k}(void) __naked",
        "{",
        "    __asm",
        f"        MOVF    _{p}_{k} + 1, W",
        "        MOVWF   PCLATH",
        f"        MOVF    _{p}_{k}, W",
        "        MOVWF   PCL",
        "    __endasm;",
        "}",
        "",
    ]


def _horner_p14(prefix: str, acc: str, f: str, d: str, label: str) -> list[str]:
    """pic14 assembly: ``acc = 16 acc + f d`` (mod 2^16) over the 4 bits of ``f`` (Horner, MSB
    first): per bit a 16-bit shift and, when the bit is set, a 16-bit add (11 cycles at most)."""
    p = prefix
    out: list[str] = []
    for bit in range(FRAC_BITS - 1, -1, -1):
        skip = f"{label}_{bit}"
        out += [
            "        BCF     STATUS, 0",
            f"        RLF     _{p}_{acc}, F",
            f"        RLF     _{p}_{acc} + 1, F",
            f"        BTFSS   _{p}_{f}, {bit}",
            f"        GOTO    {skip}",
            f"        MOVF    _{p}_{d}, W",
            f"        ADDWF   _{p}_{acc}, F",
            "        BTFSC   STATUS, 0",
            f"        INCF    _{p}_{acc} + 1, F",
            f"        MOVF    _{p}_{d} + 1, W",
            f"        ADDWF   _{p}_{acc} + 1, F",
            f"{skip}:",
        ]
    return out


def _row_p14(prefix: str, table: str, k: str, acc: str, label: str) -> list[str]:
    """pic14 assembly: ``acc = 16 w + f1 (w' - w)`` for ``w = table[k]``, ``w'`` the next node."""
    p = prefix
    return [
        f"        MOVLW   LOW(_{table})",
        f"        ADDWF   _{p}_{k}, F",
        f"        MOVLW   HIGH(_{table})",
        "        BTFSC   STATUS, 0",
        "        ADDLW   1",
        f"        ADDWF   _{p}_{k} + 1, F",
        f"        PAGESEL _{p}_rd_{k}",
        f"        CALL    _{p}_rd_{k}",
        "        PAGESEL $",
        f"        MOVWF   _{p}_w",
        f"        MOVWF   _{p}_{acc}",
        f"        CLRF    _{p}_{acc} + 1",
        f"        INCF    _{p}_{k}, F",
        "        BTFSC   STATUS, 2",
        f"        INCF    _{p}_{k} + 1, F",
        f"        PAGESEL _{p}_rd_{k}",
        f"        CALL    _{p}_rd_{k}",
        "        PAGESEL $",
        f"        MOVWF   _{p}_d",
        f"        MOVF    _{p}_w, W",
        f"        SUBWF   _{p}_d, F",
        f"        CLRF    _{p}_d + 1",
        "        BTFSS   STATUS, 0",
        f"        DECF    _{p}_d + 1, F",
        *_horner_p14(p, acc, "f1", "d", label),
    ]


def _cell_p14_c(prefix: str, table: str, label: str) -> list[str]:
    """pic14 (SDCC): one output in assembly, rows ``ka`` -> r0 and ``kb`` -> acc, then the column
    ``acc = 16 r0 + f0 (acc - r0)`` and ``w = (acc + 128) >> 8``; the arithmetic of the C form.

    All the state is in one bank (one ``BANKSEL``); each table read leaves ``PCLATH`` at the
    table's page, so ``PAGESEL $`` follows it before the next ``GOTO``.
    """
    p = prefix
    return [
        "    __asm",
        f"        BANKSEL _{p}_ka",
        *_row_p14(p, table, "ka", "r0", f"{label}a"),
        *_row_p14(p, table, "kb", "acc", f"{label}b"),
        f"        MOVF    _{p}_r0, W",
        f"        SUBWF   _{p}_acc, W",
        f"        MOVWF   _{p}_d",
        f"        MOVF    _{p}_r0 + 1, W",
        "        BTFSS   STATUS, 0",
        f"        INCF    _{p}_r0 + 1, W",
        f"        SUBWF   _{p}_acc + 1, W",
        f"        MOVWF   _{p}_d + 1",
        f"        MOVF    _{p}_r0, W",
        f"        MOVWF   _{p}_acc",
        f"        MOVF    _{p}_r0 + 1, W",
        f"        MOVWF   _{p}_acc + 1",
        *_horner_p14(p, "acc", "f0", "d", f"{label}c"),
        "        MOVLW   0x80",
        f"        ADDWF   _{p}_acc, F",
        "        BTFSC   STATUS, 0",
        f"        INCF    _{p}_acc + 1, F",
        f"        MOVF    _{p}_acc + 1, W",
        f"        MOVWF   _{p}_w",
        "    __endasm;",
    ]


def _row_hw_c(prefix: str, table: str, k: str, r: str, step: int | None = None) -> list[str]:
    """``r = g1 * table[k] + f1 * table[k + 1]`` (the model's r0/r1), on SDCC's pic16 in assembly.

    SDCC loads the 21-bit table pointer for every indexed read and moves every product
    through temporaries; the two nodes of a row are adjacent (one pointer load, two
    ``TBLRD*+``) and each product is one ``MULWF``.  PIC18 registers by address, the
    same on every PIC18: TABLAT 0xFF5, TBLPTRL/H/U 0xFF6..0xFF8, PRODL/H 0xFF3/0xFF4; the
    18F4550's program memory is below 64 KiB, so TBLPTRU is 0.  Every operand is < 256
    and ``r <= 16 * 254``, so the C form has no overflow either.
    """
    p = prefix
    if step is None:
        load = [
            f"        MOVLW   LOW(_{table})",
            f"        BANKSEL _{p}_{k}",
            f"        ADDWF   _{p}_{k}, W, B",
            "        MOVWF   0xFF6, A",
            f"        MOVLW   HIGH(_{table})",
            f"        ADDWFC  _{p}_{k} + 1, W, B",
            "        MOVWF   0xFF7, A",
            "        CLRF    0xFF8, A",
        ]
    else:
        # The table pointer is 2 past the previous row's first node: move it on by the rows'
        # distance (kb - ka, a constant of the grid) minus 2, modulo 2^16.
        off = (step - 2) & 0xFFFF
        load = [
            f"        MOVLW   0x{off & 0xFF:02X}",
            "        ADDWF   0xFF6, F, A",
            f"        MOVLW   0x{off >> 8:02X}",
            "        ADDWFC  0xFF7, F, A",
        ]
    return [
        "#if defined(__SDCC_pic16)",
        "    __asm",
        *load,
        "        TBLRD*+",
        "        MOVF    0xFF5, W, A",
        f"        BANKSEL _{p}_g1",
        f"        MULWF   _{p}_g1, B",
        f"        MOVFF   0xFF3, _{p}_{r}",
        f"        MOVFF   0xFF4, _{p}_{r} + 1",
        "        TBLRD*+",
        "        MOVF    0xFF5, W, A",
        f"        BANKSEL _{p}_f1",
        f"        MULWF   _{p}_f1, B",
        "        MOVF    0xFF3, W, A",
        f"        BANKSEL _{p}_{r}",
        f"        ADDWF   _{p}_{r}, F, B",
        "        MOVF    0xFF4, W, A",
        f"        ADDWFC  _{p}_{r} + 1, F, B",
        "    __endasm;",
        "#endif",
        "#if !defined(__SDCC_pic16)",
        f"    {p}_{r} = (uint16_t)({p}_g1 * {table}[{p}_{k}]);",
        f"    {p}_{r} += (uint16_t)({p}_f1 * {table}[(uint16_t)({p}_{k} + 1u)]);",
        "#endif",
    ]


def _cell_hw_c(prefix: str, table: str, out_idx: int, step: int) -> list[str]:
    """PIC18: one output from ``table`` at ``ka``/``kb`` with 8x8 -> 16 bit products (MULWF).

    ``step`` is ``kb - ka`` (the grid's row distance, negative for a mirrored output): on SDCC's
    pic16 the second row's pointer is the first's moved on, not loaded from ``kb``.
    """
    p = prefix
    return [
        *_row_hw_c(p, table, "ka", "ra"),
        *_row_hw_c(p, table, "kb", "rb", step),
        "    /* acc = g0 r0 + f0 r1 = 256 hi + lo with hi = g0 r0h + f0 r1h <= 240 (high bytes",
        "     * <= 15) and lo = g0 r0l + f0 r1l <= 4080, so (acc + 128) >> 8 = hi + ((lo + 128) >> 8) */",
        "#if defined(__SDCC_pic16)",
        "    __asm",
        f"        BANKSEL _{p}_g0",
        f"        MOVF    _{p}_g0, W, B",
        f"        BANKSEL _{p}_ra",
        f"        MULWF   _{p}_ra + 1, B",
        f"        MOVFF   0xFF3, _{p}_hi",
        f"        BANKSEL _{p}_g0",
        f"        MOVF    _{p}_g0, W, B",
        f"        BANKSEL _{p}_ra",
        f"        MULWF   _{p}_ra, B",
        f"        MOVFF   0xFF3, _{p}_lo",
        f"        MOVFF   0xFF4, _{p}_lo + 1",
        f"        BANKSEL _{p}_f0",
        f"        MOVF    _{p}_f0, W, B",
        f"        BANKSEL _{p}_rb",
        f"        MULWF   _{p}_rb + 1, B",
        "        MOVF    0xFF3, W, A",
        f"        BANKSEL _{p}_hi",
        f"        ADDWF   _{p}_hi, F, B",
        f"        BANKSEL _{p}_f0",
        f"        MOVF    _{p}_f0, W, B",
        f"        BANKSEL _{p}_rb",
        f"        MULWF   _{p}_rb, B",
        "        MOVF    0xFF3, W, A",
        f"        BANKSEL _{p}_lo",
        f"        ADDWF   _{p}_lo, F, B",
        "        MOVF    0xFF4, W, A",
        f"        ADDWFC  _{p}_lo + 1, F, B",
        "        MOVLW   0x80",
        f"        ADDWF   _{p}_lo, F, B",
        "        MOVLW   0x00",
        f"        ADDWFC  _{p}_lo + 1, W, B",
        f"        BANKSEL _{p}_hi",
        f"        ADDWF   _{p}_hi, W, B",
        f"        ADDLW   0x{(256 - NODE_BIAS) & 0xFF:02X}",
        f"        BANKSEL _{p}_out_q",
        f"        MOVWF   _{p}_out_q + {out_idx}, B",
        "    __endasm;",
        "#endif",
        "#if !defined(__SDCC_pic16)",
        f"    {p}_hi = (uint8_t)({p}_g0 * (uint8_t)({p}_ra >> 8));",
        f"    {p}_hi += (uint8_t)({p}_f0 * (uint8_t)({p}_rb >> 8));",
        f"    {p}_lo = (uint16_t)({p}_g0 * (uint8_t)({p}_ra & 0xFFu));",
        f"    {p}_lo += (uint16_t)({p}_f0 * (uint8_t)({p}_rb & 0xFFu));",
        f"    {p}_lo += 128u;",
        f"    {p}_hi += (uint8_t)({p}_lo >> 8);",
        f"    {p}_out_q[{out_idx}] = (int8_t)((int16_t){p}_hi - {NODE_BIAS});",
        "#endif",
    ]


#: SDCC pic16 scratch of the all-assembly fis_eval_q (one array: one RAM section, one bank).
_P16_F0, _P16_F1, _P16_G0, _P16_G1, _P16_I1, _P16_U, _P16_A = 0, 1, 2, 3, 4, 5, 6
_P16_RA, _P16_RB, _P16_HI, _P16_LO = 7, 9, 11, 12
_P16_BYTES = 14


def _p16_full_applies(tables: TableSet) -> bool:
    """The all-assembly PIC18 ``fis_eval_q``: both axes 17 nodes with 16-code spans (4-bit
    fractions straight from the low nibble) and every output stored or mirrored."""
    n0, n1 = tables.grid.shape
    return all(a.uniform_shift == FRAC_BITS for a in tables.grid.axes) and (n0 - 2) * n1 <= 0xFF


def _p16_full_c(
    tables: TableSet, prefix: str, sig_q: str, sources: Sequence[tuple[str, bool, int]]
) -> list[str]:
    """SDCC pic16: ``fis_eval_q`` whole in assembly (no C frame, no temporaries).

    ``sources`` per output: (table, mirrored, output index). SDCC's pic16 calling convention:
    the caller pushes the arguments (the last first) on the software stack and pops them, so
    on entry the first is at ``FSR1 + 1`` and the second at ``FSR1 + 2`` (``PLUSW1``, 0xFE3).
    The arithmetic is the C form's: ``a = 17 i0`` in a byte, row ``r = g1 w + f1 w'`` with
    ``MULWF``, ``out = hi + ((lo + 128) >> 8) - 127``; the state is one array (one bank).
    """
    p = prefix
    n0, n1 = tables.grid.shape
    q = tables.quant

    def s(off: int) -> str:
        return f"_{p}_s + {off}"

    lines = [
        f"static volatile uint8_t {p}_s[{_P16_BYTES}];",
        "",
        f"{sig_q} __naked",
        "{",
        *[f"    (void){qi.c_name};" for qi in q.inputs],
        "    __asm",
        f"        BANKSEL _{p}_s",
    ]
    for ax, (qi, f, g) in enumerate(zip(q.inputs, (_P16_F0, _P16_F1), (_P16_G0, _P16_G1), strict=True)):
        lines += [f"        MOVLW   {ax + 1}", "        MOVF    0xFE3, W, A"]
        if qi.signed:
            lines.append("        XORLW   0x80")
        lines += [
            f"        MOVWF   {s(_P16_U)}, B",
            "        ANDLW   0x0F",
            f"        MOVWF   {s(f)}, B",
            "        SUBLW   0x10",
            f"        MOVWF   {s(g)}, B",
            f"        SWAPF   {s(_P16_U)}, W, B",
            "        ANDLW   0x0F",
        ]
        if ax == 0:
            # a = 17 i0 = (u0 & 0xF0) + i0 <= 255
            lines += [
                f"        MOVWF   {s(_P16_A)}, B",
                f"        MOVF    {s(_P16_U)}, W, B",
                "        ANDLW   0xF0",
                f"        ADDWF   {s(_P16_A)}, F, B",
            ]
        else:
            lines.append(f"        MOVWF   {s(_P16_I1)}, B")
    for table, mirrored, out_idx in sources:
        base = (n0 - 1) * n1 if mirrored else 0
        step = ((-n1 if mirrored else n1) - 2) & 0xFFFF
        lines += [
            f"        MOVLW   LOW(_{table} + {base})",
            "        MOVWF   0xFF6, A",
            f"        MOVLW   HIGH(_{table} + {base})",
            "        MOVWF   0xFF7, A",
            "        CLRF    0xFF8, A",
            f"        MOVF    {s(_P16_I1)}, W, B",
            "        ADDWF   0xFF6, F, A",
            "        MOVLW   0",
            "        ADDWFC  0xFF7, F, A",
            f"        MOVF    {s(_P16_A)}, W, B",
        ]
        if mirrored:  # (n0 - 1 - i0) * n1 + i1
            lines += ["        SUBWF   0xFF6, F, A", "        MOVLW   0", "        SUBWFB  0xFF7, F, A"]
        else:  # i0 * n1 + i1
            lines += ["        ADDWF   0xFF6, F, A", "        MOVLW   0", "        ADDWFC  0xFF7, F, A"]
        for r, move in ((_P16_RA, False), (_P16_RB, True)):
            if move:
                lines += [
                    f"        MOVLW   0x{step & 0xFF:02X}",
                    "        ADDWF   0xFF6, F, A",
                    f"        MOVLW   0x{step >> 8:02X}",
                    "        ADDWFC  0xFF7, F, A",
                ]
            lines += [
                "        TBLRD*+",
                "        MOVF    0xFF5, W, A",
                f"        MULWF   {s(_P16_G1)}, B",
                f"        MOVFF   0xFF3, {s(r)}",
                f"        MOVFF   0xFF4, {s(r + 1)}",
                "        TBLRD*+",
                "        MOVF    0xFF5, W, A",
                f"        MULWF   {s(_P16_F1)}, B",
                "        MOVF    0xFF3, W, A",
                f"        ADDWF   {s(r)}, F, B",
                "        MOVF    0xFF4, W, A",
                f"        ADDWFC  {s(r + 1)}, F, B",
            ]
        lines += [
            f"        MOVF    {s(_P16_G0)}, W, B",
            f"        MULWF   {s(_P16_RA + 1)}, B",
            f"        MOVFF   0xFF3, {s(_P16_HI)}",
            f"        MOVF    {s(_P16_G0)}, W, B",
            f"        MULWF   {s(_P16_RA)}, B",
            f"        MOVFF   0xFF3, {s(_P16_LO)}",
            f"        MOVFF   0xFF4, {s(_P16_LO + 1)}",
            f"        MOVF    {s(_P16_F0)}, W, B",
            f"        MULWF   {s(_P16_RB + 1)}, B",
            "        MOVF    0xFF3, W, A",
            f"        ADDWF   {s(_P16_HI)}, F, B",
            f"        MOVF    {s(_P16_F0)}, W, B",
            f"        MULWF   {s(_P16_RB)}, B",
            "        MOVF    0xFF3, W, A",
            f"        ADDWF   {s(_P16_LO)}, F, B",
            "        MOVF    0xFF4, W, A",
            f"        ADDWFC  {s(_P16_LO + 1)}, F, B",
            "        MOVLW   0x80",
            f"        ADDWF   {s(_P16_LO)}, F, B",
            "        MOVLW   0x00",
            f"        ADDWFC  {s(_P16_LO + 1)}, W, B",
            f"        ADDWF   {s(_P16_HI)}, W, B",
            f"        ADDLW   0x{(256 - NODE_BIAS) & 0xFF:02X}",
            f"        MOVFF   0xFE8, _{p}_out_q + {out_idx}",
        ]
    lines += ["        RETURN", "    __endasm;", "}", ""]
    return lines


def emit_c(
    tables: TableSet,
    *,
    prefix: str = "fis",
    header_name: str = "fuzzy_tables.h",
    report: ErrorReport | None = None,
    command: str | None = None,
) -> CSources:
    """Emit the header and the source.

    Parameters
    ----------
    tables : TableSet
    prefix : str
        C identifier prefix of every global name (``fis_eval``, ``FIS_N_OUTPUTS``...).
    header_name : str
        File name of the header; the source is the same name with ``.c``.
    report : ErrorReport, optional
        Adds the measured errors to the banner.
    command : str, optional
        The command line that regenerates the files, for the banner.
    """
    if not _IDENT.match(prefix):
        raise ValueError(f"prefix {prefix!r} is not a C identifier")
    if not header_name.endswith(".h") or "/" in header_name:
        raise ValueError(f"header_name must be a plain file name ending in .h, got {header_name!r}")
    source_name = header_name[:-2] + ".c"
    q = tables.quant
    grid = tables.grid
    n0, n1 = grid.shape
    P = prefix.upper()
    in_params = ", ".join(f"{qi.c_type} {qi.c_name}" for qi in q.inputs)
    in_args = ", ".join(qi.c_name for qi in q.inputs)
    out_params = ", ".join(f"int8_t *{qo.c_name}" for qo in q.outputs)
    sig = f"void {prefix}_eval({in_params}, {out_params})"
    sig_n = f"void {prefix}_eval_n({in_params}, int8_t out_q[{P}_N_OUTPUTS])"
    sig_q = f"void {prefix}_eval_q({in_params})"
    guard = re.sub(r"[^A-Za-z0-9]", "_", header_name).upper()
    mirrors = mirror_sources(tables)
    stored = [qo for qo in q.outputs if qo.name not in mirrors]
    out_index = {qo.name: k for k, qo in enumerate(q.outputs)}

    stored_bytes = tables.table_bytes - len(mirrors) * n0 * n1
    h = [_banner(tables, header_name, report, command)]
    h += [
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#include <stdint.h>",
        "",
        f"#define {P}_N_OUTPUTS {len(q.outputs)}u",
        f"#define {P}_GRID_N0 {n0}u",
        f"#define {P}_GRID_N1 {n1}u",
        f"#define {P}_TABLE_BYTES {tables.table_bytes}u",
        f"#define {P}_STORED_TABLE_BYTES {stored_bytes}u",
        f"#define {P}_RAM_BYTES {_RAM_BYTES}u",
    ]
    for k, qo in enumerate(q.outputs):
        h.append(f"#define {P}_OUT_{qo.c_name[:-2].upper()} {k}u")
    h += [
        "",
        f"/* Outputs of the last {prefix}_eval_q() call, in the order of the {P}_OUT_* indices. */",
        f"extern int8_t {prefix}_out_q[{P}_N_OUTPUTS];",
        "",
        f"/* Every output's code for one pair of input codes ({q.inputs[0].c_name}, {q.inputs[1].c_name}),",
        f" * into {prefix}_out_q: the entry point without pointers (a microcontroller's). */",
        f"{sig_q};",
        "",
        f"/* The same into the outputs' variables, and as an array ({P}_OUT_* order). Not built",
        f" * with -D{P}_EVAL_Q_ONLY (a firmware that calls {prefix}_eval_q only). */",
        f"{sig};",
        f"{sig_n};",
        "",
        f"#endif /* {guard} */",
        "",
    ]

    c = [_banner(tables, source_name, report, command), f'#include "{header_name}"', ""]
    c += [
        f"/* {P}_RAM_AT(offset) may place the {_RAM_BYTES} bytes of state below at fixed addresses",
        " * (e.g. -D'FIS_RAM_AT(o)=__at(0x54 + (o))' on SDCC, which then knows their RAM bank and",
        " * skips most bank selects); by default the linker places them. */",
        f"#if !defined({P}_RAM_AT)",
        f"#define {P}_RAM_AT(offset)",
        "#endif",
        "",
    ]
    for ax_i, axis in enumerate(grid.axes):
        if axis.uniform_shift is None:
            name = f"{prefix}_{q.inputs[ax_i].c_name[:-2]}_blocks"
            c += [
                f"/* {comment_text(q.inputs[ax_i].name)}: per 32-code block, "
                "(first node << 2) | (span shift - 2). */",
                f"static const uint8_t {name}[{len(_block_bytes(axis))}] = {{",
                "    " + ", ".join(f"{b:3d}" for b in _block_bytes(axis)),
                "};",
                "",
            ]
    q0 = q.inputs[0]
    row_comments = [f"{q0.name} = {float(q0.dequantise(b + q0.code_min)):g}" for b in grid.axes[0].breaks]
    tname = {qo.name: f"{prefix}_{qo.c_name[:-2]}_nodes" for qo in q.outputs}
    for qo in stored:
        c += [
            f"/* {comment_text(qo.name)} nodes + {NODE_BIAS}, "
            f"[{q0.c_name[:-2]} node][{q.inputs[1].c_name[:-2]} node]. */",
            f"static const uint8_t {tname[qo.name]}[{n0 * n1}] = {{",
            _format_table(tables.nodes[qo.name] + NODE_BIAS, row_comments),
            "};",
            "",
        ]
    for b, a in mirrors.items():
        c += [
            f"/* {comment_text(b)} is {comment_text(a)} mirrored in {comment_text(q0.name)}: "
            f"node [i][j] of {comment_text(b)} is node [{n0 - 1} - i][j] of",
            f" * {tname[a]}, which is read with its rows reversed (not stored twice). */",
            "",
        ]
    c += [f"int8_t {prefix}_out_q[{P}_N_OUTPUTS];", ""]

    def ram(decls: tuple[tuple[str, str, int], ...]) -> list[str]:
        return [f"{P}_RAM_AT({off}) static {t} {prefix}_{n};" for t, n, off in decls]

    hw = _hw_condition(prefix)
    c += ram(_RAM_COMMON)
    c += [f"#if {hw}", *ram(_RAM_HW), "#else", *ram(_RAM_SA), "#endif", ""]
    c += [f"#if !({hw}) && !{_PIC14_ASM}", *_mul4_c(prefix)]
    for qo in stored:
        c += _pair_sa_c(prefix, tname[qo.name])
    c += [*_col_sa_c(prefix), "#endif", ""]
    c += [f"#if !({hw}) && {_PIC14_ASM}", *_rd_p14_c(prefix, "ka"), *_rd_p14_c(prefix, "kb"), "#endif", ""]
    p16_full = _p16_full_applies(tables)
    if p16_full:
        srcs = []
        for qo in q.outputs:
            src = mirrors.get(qo.name)
            srcs.append((tname[src] if src else tname[qo.name], src is not None, out_index[qo.name]))
        c += [
            "/* SDCC pic16: fis_eval_q whole in assembly (17-node axes); the C below for every other",
            " * compiler and the host. */",
            "#if defined(__SDCC_pic16)",
            *_p16_full_c(tables, prefix, sig_q, srcs),
            "#else",
        ]
    c += [
        f"{sig_q}",
        "{",
        "    uint8_t u0;",
        "    uint8_t u1;",
        "    uint8_t i0;",
        "    uint8_t i1;",
        "    uint16_t k;",
    ]
    if (n0 - 2) * n1 <= 0xFF:
        c.append("    uint8_t a;")
    if any(a.uniform_shift is None for a in grid.axes):
        c += ["    uint8_t e;", "    uint8_t w;"]
    for qi, u in zip(q.inputs, ("u0", "u1"), strict=True):
        if qi.signed:
            c.append(f"    {u} = (uint8_t)((uint8_t){qi.c_name} ^ 0x80u); /* {qi.c_name} + 128 */")
        else:
            c.append(f"    {u} = {qi.c_name};")
    for ax_i, axis in enumerate(grid.axes):
        table = f"{prefix}_{q.inputs[ax_i].c_name[:-2]}_blocks"
        c += _locate_c(axis, f"u{ax_i}", f"i{ax_i}", f"f{ax_i}", table)
    # the locate code assigns plain names f0/f1: keep them in the file-scope state
    c = [
        ln.replace("    f0 = ", f"    {prefix}_f0 = ").replace("    f1 = ", f"    {prefix}_f1 = ") for ln in c
    ]
    # The first node of the cell's row, i0 * n1 with i0 <= n0 - 2: in one byte when it fits
    # (17x17: 15 * 17 = 255), which saves the compilers' 16-bit shifts and adds.
    row_in_byte = (n0 - 2) * n1 <= 0xFF
    if row_in_byte:
        c.append(f"    a = (uint8_t)({_times_const('i0', n1, 'uint8_t')}); /* i0 * {n1} */")
        c.append("    k = (uint16_t)((uint16_t)a + i1);")
    else:
        c.append(f"    k = (uint16_t)({_times_const('i0', n1)} + (uint16_t)i1); /* i0 * {n1} + i1 */")
    c += [
        f"#if {hw}",
        f"    {prefix}_g0 = (uint8_t)(16u - {prefix}_f0);",
        f"    {prefix}_g1 = (uint8_t)(16u - {prefix}_f1);",
        f"#elif !{_PIC14_ASM}",
        f"    /* the fractions into the top nibble, where {prefix}_mul4 reads them */",
        *[f"    {prefix}_f{a} += {prefix}_f{a};" for a in (0, 1) for _ in range(4)],
        "#endif",
    ]
    # (n0 - 1 - i0) * n1 + i1, the mirrored row's first node
    if row_in_byte:
        mirrored_k = f"(uint16_t)((uint16_t)({(n0 - 1) * n1}u + (uint16_t)i1) - a)"
    else:
        mirrored_k = f"(uint16_t)((uint16_t)({(n0 - 1) * n1}u + (uint16_t)i1 + (uint16_t)i1) - k)"
    for qo in q.outputs:
        src = mirrors.get(qo.name)
        t = tname[src] if src else tname[qo.name]
        out = f"{prefix}_out_q[{out_index[qo.name]}]"
        if src:
            c += [
                f"    /* {comment_text(qo.name)}: rows {n0 - 1} - i0 (weight 16 - f0) and {n0 - 2} - i0 "
                f"(weight f0) of {t} */",
                f"    {prefix}_ka = {mirrored_k};",
                "#if !defined(__SDCC_pic16)",
                f"    {prefix}_kb = (uint16_t)({prefix}_ka - {n1}u);",
                "#endif",
            ]
            step = -n1
        else:
            c += [
                f"    /* {comment_text(qo.name)}: rows i0 (weight 16 - f0) and i0 + 1 (weight f0) */",
                f"    {prefix}_ka = k;",
                "#if !defined(__SDCC_pic16)",
                f"    {prefix}_kb = (uint16_t)(k + {n1}u);",
                "#endif",
            ]
            step = n1
        c += [f"#if {hw}", *_cell_hw_c(prefix, t, out_index[qo.name], step)]
        c += [f"#elif {_PIC14_ASM}", *_cell_p14_c(prefix, t, f"{prefix}_o{out_index[qo.name]}")]
        c += [
            "#else",
            *_cell_sa_c(prefix, t),
            "#endif",
            f"#if !({hw})",
            f"    {out} = (int8_t)((int16_t){prefix}_w - {NODE_BIAS});",
            "#endif",
        ]
    c += ["}", ""]
    if p16_full:
        c += ["#endif", ""]
    c += [f"#if !defined({P}_EVAL_Q_ONLY)", f"{sig}", "{", f"    {prefix}_eval_q({in_args});"]
    for k, qo in enumerate(q.outputs):
        c.append(f"    *{qo.c_name} = {prefix}_out_q[{k}];")
    c += ["}", "", f"{sig_n}", "{", f"    {prefix}_eval_q({in_args});"]
    for k in range(len(q.outputs)):
        c.append(f"    out_q[{k}] = {prefix}_out_q[{k}];")
    c += ["}", "#endif", ""]
    return CSources(header_name, "\n".join(h), source_name, "\n".join(c))


def write_c(sources: CSources, out_dir: str | Path) -> tuple[Path, Path]:
    """Write both files into ``out_dir`` (created if needed); returns their paths.

    Both are written to temporary files first and renamed only when both are complete
    (:func:`fuzzy.atomic.write_texts_atomic`), so a failed write keeps the old pair.
    """
    from fuzzy.atomic import write_texts_atomic

    d = Path(out_dir)
    hp = d / sources.header_name
    cp = d / sources.source_name
    write_texts_atomic({hp: sources.header, cp: sources.source})
    return hp, cp
