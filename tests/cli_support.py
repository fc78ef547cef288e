"""What the command-line tests check of a refused command: one ``error:`` line."""

from __future__ import annotations


def one_error_line(output: str, alone: bool = False) -> str:
    """The one ``error: ...`` line of ``output`` (no traceback); ``alone``: it is also
    the only line there is."""
    assert "Traceback" not in output, output
    lines = [ln for ln in output.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    assert len(errors) == 1, output
    if alone:
        assert len(lines) == 1, output
    return errors[0]


def refused(code: int, output: str, words, alone: bool = True) -> str:
    """Exit status 2 and one error line holding every one of ``words``; the line."""
    assert code == 2, output
    line = one_error_line(output, alone)
    for w in words:
        assert w in line, line
    return line
