"""Plain-text tables for the terminal (the CLI and the shipped benchmarks share them)."""

from __future__ import annotations


def number(value: float | None, fmt: str) -> str:
    """``value`` formatted with ``fmt``, or ``-`` for None."""
    return "-" if value is None else format(value, fmt)


def _is_number(text: str) -> bool:
    try:
        float(text.replace(",", ""))
    except ValueError:
        return text == "-"
    return True


def table(rows: list[list[str]]) -> str:
    """Columns padded to their widest cell, numeric columns right-aligned, a rule under the
    header row."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    numeric = [all(_is_number(r[i]) for r in rows[1:]) for i in range(len(widths))]
    lines = []
    for n, row in enumerate(rows):
        cells = (c.rjust(w) if numeric[i] else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths)))
        lines.append("  ".join(cells).rstrip())
        if n == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
