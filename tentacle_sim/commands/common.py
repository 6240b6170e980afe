"""Argument helpers shared by subcommands (kept light: no heavy imports)."""

from __future__ import annotations

import math
import sys

from tentacle_sim.errors import InputError

__all__ = ["finite_vector", "add_field_error_args", "field_error_from_args", "progress_bar", "print_table",
           "check_output_path", "check_outputs", "same_file", "json_safe", "write_text_atomically"]


def finite_vector(values, option: str, *, nonzero: bool = False):
    """A list of finite floats from the command line, else `InputError` naming the option."""
    import numpy as np

    out = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(out)) or (nonzero and not np.any(out)):
        raise InputError("command line", option, "finite numbers" + (", not all zero" if nonzero else ""),
                         list(values))
    return out


def check_field_magnitude(values, option: str) -> None:
    """Reject a field [T] beyond `fields.MAX_FIELD` (a unit mistake, not a field)."""
    import numpy as np

    from tentacle_sim.fields import MAX_FIELD

    if float(np.max(np.abs(values))) > MAX_FIELD:
        raise InputError("command line", option, f"a field of at most {MAX_FIELD:g} T (values are in T, not mT)",
                         list(np.atleast_1d(values).tolist()))


def add_field_error_args(parser) -> None:
    parser.add_argument("--field-error", type=float, default=0.0, metavar="REL",
                        help="constant out-of-plane field error relative to |B| [-] (default 0)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the field-error direction (default 0)")


def field_error_from_args(args):
    from tentacle_sim.fields import FieldError

    rel = args.field_error
    if not math.isfinite(rel) or rel < 0 or rel > 1:
        raise InputError("command line", "--field-error", "a relative error in [0, 1]", rel)
    if args.seed < 0:
        raise InputError("command line", "--seed", "a seed >= 0", args.seed)
    return FieldError(relative=rel, seed=args.seed)


def progress_bar(total: int, desc: str):
    """A tqdm bar on stderr when it is a terminal, silent otherwise."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="pt", file=sys.stderr, disable=not sys.stderr.isatty(),
                leave=False)


def print_table(headers: list[str], rows: list[list], file=None) -> None:
    """A plain aligned text table."""
    cells = [headers] + [[f"{v:.4g}" if isinstance(v, float) else str(v) for v in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    out = file or sys.stdout
    for n, r in enumerate(cells):
        print("  ".join(c.rjust(w) for c, w in zip(r, widths)), file=out)
        if n == 0:
            print("  ".join("-" * w for w in widths), file=out)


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
    """`value` with every non-finite float replaced by None (strict JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value
