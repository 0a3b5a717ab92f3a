"""Exceptions that the CLI turns into a clear message and exit code 2."""

from __future__ import annotations

from pydantic import ValidationError


class InputError(Exception):
    """Bad user input: the message names the file, the field and the reason."""


def format_validation_error(source: str, exc: ValidationError) -> str:
    """One line per problem: ``source: field 'a.b': reason``."""
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown field (check the spelling; see docs/mission-file.md)"
        lines.append(f"{source}: field '{loc}': {msg}")
    return "\n".join(lines)
