"""Argument helpers shared by subcommands (kept light: no heavy imports)."""

from __future__ import annotations

import math
import re
import sys

from tentacle_sim.errors import InputError

__all__ = ["finite_vector", "add_field_error_args", "field_error_from_args", "progress_bar", "print_table",
           "format_value", "plural", "report_written", "write_csv", "check_output_path", "check_outputs",
           "same_file", "json_safe", "write_text_atomically"]


def finite_vector(values, option: str, *, nonzero: bool = False):
    """A list of finite floats from the command line, else `InputError` naming the option."""
    import numpy as np

    out = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(out)) or (nonzero and not np.any(out)):
        raise InputError("command line", option, "finite numbers" + (", not all zero" if nonzero else ""),
                         list(values))
    return out


def check_field_magnitude(values, option: str) -> None:
    """Reject a field [T] beyond `tentacle_sim.magnetics.sources.MAX_FIELD` (a unit mistake, not a field)."""
    import numpy as np

    from tentacle_sim.magnetics.sources import FIELD_LIMIT, MAX_FIELD

    if float(np.max(np.abs(values))) > MAX_FIELD:
        raise InputError("command line", option, FIELD_LIMIT,
                         list(np.atleast_1d(values).tolist()))


def add_field_error_args(parser) -> None:
    parser.add_argument("--field-error", type=float, default=0.0, metavar="REL",
                        help="constant out-of-plane field error relative to |B| [-] (default 0)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the field-error direction (default 0)")


def field_error_from_args(args):
    from tentacle_sim.magnetics.sources import MAX_RELATIVE_ERROR, RELATIVE_ERROR_LIMIT, FieldError

    rel = args.field_error
    if not math.isfinite(rel) or rel < 0 or rel > MAX_RELATIVE_ERROR:
        raise InputError("command line", "--field-error", RELATIVE_ERROR_LIMIT, rel)
    if args.seed < 0:
        raise InputError("command line", "--seed", "a seed >= 0", args.seed)
    return FieldError(relative=rel, seed=args.seed)


def progress_bar(total: int, desc: str):
    """A tqdm bar on stderr when it is a terminal, silent otherwise."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="pt", file=sys.stderr, disable=not sys.stderr.isatty(),
                leave=False)


def _is_flag(value) -> bool:
    """A Python or numpy bool (numpy's is no `bool` subclass)."""
    return isinstance(value, bool) or (type(value).__module__ == "numpy" and type(value).__name__ in ("bool", "bool_"))


def plural(count: int, word: str, many: str | None = None) -> str:
    """``"1 keyframe"``, ``"2 keyframes"``: `count` and `word`, plural unless `count` is one."""
    return f"{count} {word if count == 1 else (many or word + 's')}"


def format_value(value, spec: str = ".4g") -> str:
    """One table cell: a number to `spec` (never a numpy repr, never ``-0``), a flag as yes/no,
    None as ``-`` and NaN as ``n/a``."""
    import numbers

    if value is None:
        return "-"
    if _is_flag(value):
        return "yes" if value else "no"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        value = float(value)
        if math.isnan(value):
            return "n/a"
        text = format(value, spec)
        if text.startswith("-") and not any(c in "123456789" for c in text.split("e")[0]):
            text = text[1:]  # -0, -0.000: a rounded zero has no sign
        return text
    return str(value)


_NUMBER_TEXT = re.compile(r"\s*[-+]?(\d|\.\d)")
"""A cell already formatted as a number (``"17.920"``, ``"21.33x"``): aligned right like one."""

_NOISE = 1e-9
"""A float below this fraction of its column's largest magnitude is rounding noise: shown as 0."""


def _column_cells(values: list, spec: str | None) -> list[str]:
    import numbers

    numeric = [float(v) for v in values if isinstance(v, numbers.Real) and not isinstance(v, bool)
               and math.isfinite(float(v))]
    scale = max((abs(v) for v in numeric), default=0.0)
    cells = []
    for v in values:
        if (spec is None and isinstance(v, numbers.Real) and not isinstance(v, (bool, numbers.Integral))
                and math.isfinite(float(v)) and abs(float(v)) <= _NOISE * scale):
            v = 0.0
        cells.append(format_value(v, spec or ".4g"))
    return cells


def print_table(headers: list[str], rows: list[list], file=None, formats: list[str | None] | None = None) -> None:
    """A plain aligned text table.

    Args:
        headers: Column titles, each with its unit (``"B [mT]"``).
        rows: Cells: numbers (numpy scalars too), flags (yes/no), None (``-``) or text; a column
            of words only is aligned left, any other (numbers, formatted or not) right.
        file: Stream (default stdout).
        formats: Per column, a format spec (``".3f"``) or None for 4 significant digits with
            values below 1e-9 of the column's largest shown as 0 (rounding noise, not data).
    """
    formats = list(formats) if formats is not None else [None] * len(headers)
    columns = [_column_cells([r[i] for r in rows], formats[i]) for i in range(len(headers))]
    cells = [list(headers)] + [[columns[i][n] for i in range(len(headers))] for n in range(len(rows))]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    text = [bool(rows) and all(isinstance(r[i], str) and not _NUMBER_TEXT.match(r[i]) for r in rows)
            for i in range(len(headers))]
    out = file or sys.stdout
    for n, r in enumerate(cells):
        print("  ".join(c.ljust(w) if left else c.rjust(w) for c, w, left in zip(r, widths, text)).rstrip(),
              file=out)
        if n == 0:
            print("  ".join("-" * w for w in widths), file=out)


def report_written(what: str, path, *, to_stderr: bool = False) -> None:
    """Say where an output file went (on stderr when stdout carries JSON)."""
    print(f"wrote {what}: {path}", file=sys.stderr if to_stderr else sys.stdout)


def write_csv(path, rows: list[dict], columns: list[tuple[str, str]]) -> None:
    """Write `rows` as CSV with one column per ``(row key, header)``, through a temporary file.

    Headers carry their unit in brackets (``"B [T]"``, ``"bend_ratio [-]"``); numbers are written
    at full precision, flags as ``true``/``false``, None as an empty cell.
    """
    import csv
    import io

    buffer = io.StringIO()
    w = csv.writer(buffer, lineterminator="\n")
    w.writerow([header for _, header in columns])
    for row in rows:
        w.writerow([_csv_cell(row[key]) for key, _ in columns])
    write_text_atomically(path, buffer.getvalue())


def _csv_cell(value) -> str:
    import numbers

    if value is None:
        return ""
    if _is_flag(value):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    return str(value)


def check_output_path(path: str, option: str) -> None:
    """Fail before any work when `path` cannot be written (empty, parent missing, a folder, read-only)."""
    import os
    from pathlib import Path

    if not str(path).strip():
        raise InputError("command line", option, "a file path", str(path))
    if str(path).endswith(("/", "\\")):
        raise InputError("command line", option, "a file path, not a folder", str(path))
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.exists() and not p.is_file() and not p.is_dir():
        raise InputError("command line", option, "a regular file path (not a device, pipe or socket)", str(path))
    if p.is_dir():
        raise InputError("command line", option, "a file path, not a folder", str(path))
    if not parent.is_dir():
        raise InputError("command line", option, "a path in an existing folder", str(path))
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise InputError("command line", option, "a writable path", str(path))


def write_text_atomically(path, text: str) -> None:
    """Write `text` to `path` through a temporary file in the same folder, so an interrupted
    write never leaves a half file where an older one was."""
    import os
    import tempfile
    from pathlib import Path

    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # what open() would have given (mkstemp makes it private)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def same_file(a, b) -> bool:
    """Whether paths `a` and `b` name one file: the same resolved path, or (both existing) the same
    inode, which also catches hard links."""
    import os
    from pathlib import Path

    a, b = Path(a), Path(b)
    if a.resolve() == b.resolve():
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist yet
        return False


def check_outputs(outputs: dict, inputs: dict) -> None:
    """Refuse, before any work, outputs that cannot be written, that name an input, or each other.

    Args:
        outputs: Option (``"--csv"``) -> output path, for each output asked for.
        inputs: Input path -> what it is (``"the design file"``).
    """
    seen: dict = {}
    for option, path in outputs.items():
        check_output_path(str(path), option)
        for source, what in inputs.items():
            if same_file(path, source):
                raise InputError("command line", option, f"an output path that is not an input ({what})", str(path))
        for other, other_option in seen.items():
            if same_file(path, other):
                raise InputError("command line", option, f"a path other than {other_option}'s", str(path))
        seen[path] = option


def json_safe(value):
    """`value` as plain JSON types: numpy scalars and arrays as Python floats, ints, bools and
    lists, tuples as lists, every non-finite float as None (strict JSON has no NaN)."""
    import numbers

    if _is_flag(value):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "tolist"):  # a numpy array
        return json_safe(value.tolist())
    return value
