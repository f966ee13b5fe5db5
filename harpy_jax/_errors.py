"""Errors raised on bad input.

Every error about an input file names the file, the field and what was expected, so a user can
fix the file without reading our code.
"""

from __future__ import annotations

import tomllib
from pathlib import Path


class InputError(ValueError):
    """A problem with an input file: names the file, the field and what was expected.

    Attributes:
        path: the file (or folder) that holds the problem.
        field: the key, column or block at fault.
        expected: what a valid value would be.
        got: what was found, if useful (optional).
    """

    def __init__(self, path: str | Path, field: str, expected: str, got: object = None):
        self.path = str(path)
        self.field = field
        self.expected = expected
        self.got = got
        msg = f"{self.path}: field '{field}': expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        super().__init__(msg)


def read_toml(path: str | Path, what: str = "an existing TOML file") -> dict:
    """The table of a TOML file; a missing file or a syntax error is an :class:`InputError`
    (``what``: how the file is described when it is missing)."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError as err:
        raise InputError(path, "(file)", what) from err
    except tomllib.TOMLDecodeError as err:
        raise InputError(path, "(syntax)", f"valid TOML ({err})") from err


def check_keys(path: str | Path, data: dict, allowed: dict[str, set[str]]) -> None:
    """Strict keys: ``allowed[""]`` the top-level keys, ``allowed[sec]`` those of table ``[sec]``.

    Raises :class:`InputError` naming the first unknown key (``sec.key`` inside a table) and the
    known ones, or a section that is not a table."""
    for key in data:
        if key not in allowed[""]:
            raise InputError(path, key, f"one of {sorted(allowed[''])}", key)
    for sec, keys in allowed.items():
        if not sec or sec not in data:
            continue
        if not isinstance(data[sec], dict):
            raise InputError(path, sec, f"a table [{sec}]", data[sec])
        for key in data[sec]:
            if key not in keys:
                raise InputError(path, f"{sec}.{key}", f"one of {sorted(keys)}", key)
