"""The demo's live line: at most 79 columns on a terminal (redrawn in place), plain lines without
control characters into a pipe, and a warning of the service on a line of its own. Before, it was
one 134-column line redrawn with a carriage return, also into a pipe, with warnings glued on."""
from __future__ import annotations

import io
import logging

from sim_ecu.demo_view import WIDTH, LiveView, status_line
from sim_ecu.recorder import Recorder, _Row


class _Tty(io.StringIO):
    def isatty(self):
        return True


def _recorder(valid: int = 1) -> Recorder:
    rec = Recorder()
    rec.truth[250] = {"Fx_FL": 1.0, "TrueVx": -12.345, "TrueMass": 12345.0, "Fy_FL": -99999.0}
    rec.rows.append(_Row(index=250, age_s=12.5, values={
        "Vx": -123.456, "Vx_Valid": valid, "Mass": 99999.0, "Fy_FL": -99999.0,
        "Fy_FL_Valid": valid}))
    return rec


def test_the_line_fits_80_columns_even_with_extreme_values():
    for valid in (0, 1):
        line = status_line(_recorder(valid))
        assert line is not None and len(line) <= WIDTH
        assert line.isprintable()
    assert "inval" in status_line(_recorder(0))


def test_into_a_pipe_the_view_writes_plain_lines():
    out = io.StringIO()
    view = LiveView(out)
    try:
        view.show(_recorder())
        view.show(_recorder())
    finally:
        view.close()
    text = out.getvalue()
    assert "\r" not in text and "\x1b" not in text
    assert text.count("\n") == 2


def test_a_warning_ends_the_live_line_first(capsys):
    out = _Tty()
    view = LiveView(out)
    try:
        view.show(_recorder())
        assert not out.getvalue().endswith("\n")
        logging.getLogger("vehcan").warning("no complete sensor sample for 9 periods")
        assert out.getvalue().endswith("\n"), "the live line ended before the warning"
    finally:
        view.close()
    assert capsys.readouterr().err == "vehcan: WARNING no complete sensor sample for 9 periods\n"
