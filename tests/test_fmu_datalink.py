"""Datalink.fmu: validates clean, SI units, equals the plain model bit for bit, state
save/restore (random generators included), bad parameters as FMI errors."""

from __future__ import annotations

import math

import pytest

from plant_models.datalink import LINK_PARAMETERS, STATE_FIELDS, Datalink, LinkParams

H = 1.0 / 80.0
OUTPUTS = list(STATE_FIELDS) + ["time_of_validity", "valid"]
PARAMS = dict(rate=10.0, latency=0.2, jitter=0.3, loss=0.2, outage_mean=1.0,
              position_noise=2.0, correlation_time=5.0)


def _truth(k):
    t = k * H
    return (150.0 * t, -20.0, 150.0, 3.0, 0.5 - 0.01 * t, 204.0, -0.01)


def _drive(inst, k0, k1):
    rows = []
    for k in range(k0, k1):
        inst.set(**{f"true_{n}": v for n, v in zip(STATE_FIELDS, _truth(k))})
        inst.step(k * H, H)
        rows.append(inst.get(OUTPUTS))
    return rows


def test_validates_clean_with_si_units(fmus):
    from fmpy.validation import validate_fmu

    fmu = fmus["Datalink"]
    assert validate_fmu(str(fmu.path)) == []
    units = {v.name: v.unit for v in fmu.md.modelVariables if v.type == "Real"}
    for spec in LINK_PARAMETERS:
        assert units[spec.name] == spec.unit
    assert units["rate"] == "1/s" and units["heading_noise"] == "rad"
    assert units["true_north"] == units["north"] == "m"
    assert units["time_of_validity"] == "s" and units["valid"] == "1"
    assert fmu.vars["seed"].type == "Integer"


def test_equals_the_plain_model_bit_for_bit(fmus, open_instances):
    inst = open_instances(fmus["Datalink"])
    inst.initialize(dict(PARAMS, seed=42))
    assert inst.get(["valid", "airspeed"]) == [0.0, 1.0]      # placeholder before any message
    rows = _drive(inst, 0, 2400)
    model = Datalink(LinkParams(**PARAMS, seed=42))
    expected = []
    for k in range(2400):
        model.step(k * H, H, _truth(k))
        expected.append([model.outputs()[n] for n in OUTPUTS])
    assert rows == expected
    assert any(r[-1] == 1.0 for r in rows) and inst.errors() == []


def test_state_save_restore_continues_bit_for_bit(fmus, open_instances):
    inst = open_instances(fmus["Datalink"])
    inst.initialize(dict(PARAMS, seed=5))
    _drive(inst, 0, 800)
    state = inst.slave.getFMUstate()
    serialized = inst.slave.serializeFMUstate(state)
    first = _drive(inst, 800, 1600)
    inst.slave.setFMUstate(state)
    assert _drive(inst, 800, 1600) == first
    other = open_instances(fmus["Datalink"], "other")
    other.initialize()                     # other parameters: the state carries them
    restored = other.slave.deSerializeFMUstate(serialized)
    other.slave.setFMUstate(restored)
    assert _drive(other, 800, 1600) == first
    inst.slave.freeFMUstate(state)
    other.slave.freeFMUstate(restored)
    assert inst.errors() == [] and other.errors() == []


@pytest.mark.parametrize("name, value, text", [
    ("rate", 0.0, "rate = 0.0"), ("latency", -1.0, "latency = -1.0"),
    ("loss", 1.5, "loss = 1.5"), ("position_noise", math.nan, "position_noise = nan"),
    ("seed", -3, "seed = -3")])
def test_bad_parameters_are_fmi_errors_in_the_log_not_a_crash(fmus, open_instances, name,
                                                              value, text):
    inst = open_instances(fmus["Datalink"])
    inst.initialize({name: value})
    errors = "\n".join(inst.errors())
    assert text in errors and "allowed" in errors
    from fmpy.fmi1 import FMICallException
    with pytest.raises(FMICallException, match="discard"):    # rejected, not a crash
        inst.step(0.0, H)
    assert inst.get(["valid"]) == [0.0]
