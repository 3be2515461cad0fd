"""The command-line tests' one way to run the ``macroswarm`` command in-process."""

from __future__ import annotations

import pytest

from macroswarm import cli


def call(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``macroswarm ARGV`` in this process: (exit status, stdout, stderr)."""
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err
