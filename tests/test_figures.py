"""What the figures show: the title names the scenario and the plant, the trajectory
marks where rendezvous was declared, every line style has a legend entry, and the
campaign histograms count cases in whole numbers."""

from __future__ import annotations

import math

import pytest

from cosim import report
from cosim.campaigns import report as sweep_report


@pytest.fixture
def drawn(monkeypatch):
    """The figures the report draws, kept instead of saved."""
    figures = []
    monkeypatch.setattr(report, "_save", lambda fig, path: figures.append(fig))
    monkeypatch.setattr(sweep_report, "_save", lambda fig, path: figures.append(fig))
    return figures


def _columns(n: int = 50) -> dict:
    t = [0.5 * i for i in range(n)]
    return {"time": t,
            "receiver.east": [100.0 * i for i in range(n)], "receiver.north": [0.0] * n,
            "receiver.heading": [math.pi / 2] * n,
            "tanker.east": [50.0 * i + 3000.0 for i in range(n)], "tanker.north": [10.0] * n,
            "tanker.heading": [math.pi / 2] * n,
            "guidance.rz_east": [6000.0] * n, "guidance.rz_north": [0.0] * n,
            "guidance.heading_rate_cmd": [0.01 * math.sin(x) for x in t],
            "guidance.acceleration_cmd": [0.1 * math.cos(x) for x in t]}


def _styles_without_a_legend_entry(ax) -> set:
    legend = ax.get_legend()
    assert legend is not None
    listed = {(h.get_linestyle(), h.get_marker(), h.get_color()) for h in legend.legend_handles}
    return {(line.get_linestyle(), line.get_marker(), line.get_color())
            for line in ax.get_lines()} - listed


@pytest.mark.parametrize("plant, named", [("point-mass", "point mass"),
                                          ("jsbsim", "6-DOF (JSBSim f16 / 737)")])
def test_the_trajectory_names_scenario_and_plant_and_marks_the_rendezvous(drawn, plant, named):
    label = report.RunLabel("Fig. 2", plant, 24.5)
    report.plot_trajectory("trajectory.png", _columns(), label)
    (ax,) = drawn[0].axes
    assert ax.get_title() == f"Fig. 2, {named}"
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "rendezvous declared, t = 24.5 s" in texts
    star = next(line for line in ax.get_lines() if line.get_marker() == "*")
    assert (star.get_xdata()[0], star.get_ydata()[0]) == (4900.0 / 0.3048, 0.0)
    assert _styles_without_a_legend_entry(ax) == set()


def test_a_run_without_rendezvous_marks_where_each_aircraft_ended(drawn):
    summary = {"scenario": "Fig. 2", "plant": "point-mass", "rendezvous": False, "time_s": None}
    report.plot_trajectory("trajectory.png", _columns(), report.run_label(summary))
    (ax,) = drawn[0].axes
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "receiver at the end" in texts and "tanker at the end" in texts
    assert not any(t.startswith("rendezvous declared") for t in texts)
    assert _styles_without_a_legend_entry(ax) == set()


def test_every_line_of_the_controls_figure_has_a_legend_entry(drawn):
    report.plot_controls("controls.png", _columns(), report.RunLabel("Fig. 2", "jsbsim"),
                         2.0, 2.0)
    turn, accel = drawn[0].axes
    assert turn.get_title() == "Fig. 2, 6-DOF (JSBSim f16 / 737)"
    for ax in (turn, accel):
        assert "limit, +/-2" in [t.get_text() for t in ax.get_legend().get_texts()]
        assert _styles_without_a_legend_entry(ax) == set()


def test_the_histograms_count_cases_in_whole_numbers(drawn):
    rows = {i: {"rendezvous": True, "error": "", "time_s": 200.0 + 10 * i,
                "final_distance_ft": 5.0 + i} for i in range(3)}
    sweep_report.plot_histograms("histograms.png", rows, "envelope")
    for ax in drawn[0].axes:
        ax.figure.canvas.draw()
        ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
        assert len(ticks) >= 2 and all(t == int(t) for t in ticks), ticks
