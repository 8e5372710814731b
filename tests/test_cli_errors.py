"""A bug never shows the pilot a traceback: one line naming the command, and --debug for more."""

from __future__ import annotations

import pytest

from mavmission.cli import commands as cli_main
from mavmission.world import mapfile


def _boom(*_: object, **__: object) -> None:
    raise RuntimeError("something broke\nsecond line")


def test_an_internal_error_is_one_line_and_exit_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(mapfile, "load_map", _boom)
    assert cli_main.main(["validate", "missions/demo.yaml"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "internal error in 'validate' (RuntimeError: something broke)" in err
    assert "--debug" in err


def test_debug_shows_the_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(mapfile, "load_map", _boom)
    with pytest.raises(RuntimeError, match="something broke"):
        cli_main.main(["--debug", "validate", "missions/demo.yaml"])
