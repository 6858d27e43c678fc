"""cobot7_agents.curves: monitor files in file order, cut back on resume, smoothed and plotted."""
from __future__ import annotations

import numpy as np

from cobot7_agents import curves

MONITOR_HEAD = '#{"t_start": 0.0, "env_id": "x"}\nr,l,t,is_success\n'


def _monitor(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(MONITOR_HEAD + "".join(f"{r},{n},{t},{s}\n" for r, n, t, s in rows))


def test_learning_curve_in_file_order_on_the_lockstep_axis(tmp_path):
    # env 0 was resumed: its appended episodes restart the clock (t) but follow in the file
    _monitor(tmp_path / "monitor" / "0.monitor.csv", [(1.0, 10, 5.0, True), (2.0, 10, 9.0, False), (3.0, 10, 1.0, True)])
    _monitor(tmp_path / "monitor" / "1.monitor.csv", [(4.0, 15, 2.0, "")])
    steps, returns, success = curves.load_curve(tmp_path)
    assert steps.tolist() == [20, 30, 40, 60] and returns.tolist() == [1.0, 4.0, 2.0, 3.0]
    assert success[0] == 1.0 and np.isnan(success[1]) and success[2:].tolist() == [0.0, 1.0]
    assert [p.name for p in curves.monitor_files(tmp_path)] == ["0.monitor.csv", "1.monitor.csv"]
    assert curves.summary_line(tmp_path, window=2) == "episodes 4, return(last 2) 2.50, success(last 2) 0.50"
    assert curves.plot_learning_curve(tmp_path) == tmp_path / "learning_curve.png"
    assert (tmp_path / "learning_curve.png").read_bytes()[:4] == b"\x89PNG"
    # a resume from a checkpoint at env step 20 of this monitor drops what came after it
    curves.truncate_monitor(tmp_path / "monitor" / "0.monitor.csv", 20)
    assert (tmp_path / "monitor" / "0.monitor.csv").read_text() == MONITOR_HEAD + "1.0,10,5.0,True\n2.0,10,9.0,False\n"
    assert curves.summary_line(tmp_path / "none") == "(no finished episode yet)"
    assert curves.plot_learning_curve(tmp_path / "none") is None


def test_smooth_is_a_trailing_mean():
    assert curves.smooth([1.0, 3.0, 5.0, 7.0], 2).tolist() == [1.0, 2.0, 4.0, 6.0]
    assert curves.smooth([], 5).tolist() == []
