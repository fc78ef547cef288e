"""[datalink] and [navigation] scenario keys: validated in the note's units (exit 2
naming the key), absent means exactly today's system, both engines equal with a link,
and the realistic default link meets the note's end state on the point mass."""

from __future__ import annotations

import copy
import math

import pytest
from click.testing import CliRunner

from cosim import cli, reference, scenario as scenario_mod, system
from cosim.campaigns import campaign
from guidance_fmu.link import MODE_HOLD
from plant_models.datalink import LinkParams

FIG2 = (scenario_mod.SCENARIO_DIR / "fig2.toml").read_text()
FT = 0.3048


def _run(*args):
    res = CliRunner().invoke(cli.main, [str(a) for a in args], catch_exceptions=True)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return res.exit_code, res.output


@pytest.mark.parametrize("section, line, message", [
    ("datalink", "latency_s = -0.5",
     "'datalink.latency_s' = -0.5 is out of range: must be a number in [0, 5] s"),
    ("datalink", "rate_hz = 0", "'datalink.rate_hz' = 0 is out of range: must be a number "
                                "in [1, 80] Hz"),
    ("datalink", "loss_nd = 1.5", "'datalink.loss_nd' = 1.5 is out of range: must be a "
                                  "number in [0, 1]"),
    ("datalink", "position_noise_ft = nan", "'datalink.position_noise_ft' = nan is out of "
                                            "range"),
    ("navigation", "heading_noise_deg = nan", "'navigation.heading_noise_deg' = nan is out "
                                              "of range: must be a number in [0, 180] deg"),
    ("datalink", "seed = 1.5", "'datalink.seed' = 1.5 is out of range: must be an integer"),
    ("datalink", "latency = 0.2", "unknown key 'datalink.latency'; did you mean 'latency_s'?"),
])
def test_bad_link_keys_exit_2_naming_the_key(tmp_path, section, line, message):
    path = tmp_path / "bad.toml"
    path.write_text(FIG2 + f"\n[{section}]\n{line}\n")
    code, out = _run("run", path, "--quiet", "--out", tmp_path / "o")
    assert code == 2, out
    errors = [ln for ln in out.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1 and message in errors[0], out
    assert not (tmp_path / "o").exists()


def _fig2(**sections):
    data = scenario_mod.tomllib.loads(FIG2)
    data.update(copy.deepcopy(sections))
    return scenario_mod.parse(data).case


def test_no_section_no_link_and_an_empty_section_the_realistic_default():
    case = _fig2()
    assert case.datalink is None and case.navigation is None
    assert [c.name for c in system.components(case, "fmus")] == [
        "guidance", "receiver", "tanker", "wind_receiver", "wind_tanker", "flight_plan"]
    assert system.connections(case) == system.connections()
    linked = _fig2(datalink={}, navigation={"position_noise_ft": 1.0})
    assert linked.datalink == LinkParams()          # 10 Hz, 0.2 s, 2 %, 3 ft, ...
    assert linked.navigation == LinkParams.navigation(position_noise=1.0 * FT)
    assert linked.navigation.seed != linked.datalink.seed
    assert {c.name for c in system.components(linked, "fmus")} >= {"datalink", "navigation"}
    targets = {c.target for c in system.connections(linked)}
    assert {"guidance.tanker_time_of_validity", "guidance.receiver_valid"} <= targets
    sources = {c.source for c in system.connections(linked) if c.target.startswith("guid")}
    assert not any(s.startswith(("tanker.", "receiver.")) for s in sources)


def test_campaign_keys_reach_the_link_sections():
    assert campaign.check_key("datalink.latency_s")
    assert campaign.check_key("navigation.position_noise_ft")
    with pytest.raises(campaign.CampaignError, match="did you mean 'rate_hz'"):
        campaign.check_key("datalink.rate")


def _end_state_ok(result):
    f = result.final
    return (result.rendezvous and f["distance"] < 19.0 * FT
            and math.degrees(f["heading_error"]) < 0.01 and f["airspeed_error"] < 0.7 * FT)


def test_both_engines_are_bit_identical_with_a_link(fmus):
    fmu_dir = fmus["Datalink"].path.parent
    case = _fig2(datalink={"jitter_s": 0.1, "loss_nd": 0.1, "outage_mean_s": 1.0},
                 navigation={})
    case.stop_time = 60.0
    fmi = system.simulate_fmus(case, fmu_dir)
    ref = reference.simulate_in_process(case)
    assert fmi.error is None and fmi.columns == ref.columns
    assert MODE_HOLD in fmi.columns["guidance.mode"][:5]  # holds course before a message


@pytest.mark.parametrize("name", ["fig2", "table2_square", "table2_diamond", "table2_circle"])
def test_the_realistic_link_meets_the_notes_end_state_on_the_point_mass(name):
    """On the TRUE states (the monitor watches the aircraft, not the messages)."""
    data = scenario_mod.read_toml(scenario_mod.resolve(name), "scenario")
    data.update(datalink={}, navigation={})
    result = reference.simulate_in_process(scenario_mod.parse(data).case, record_every=1 << 30)
    assert _end_state_ok(result), result.final
