"""Ablation of the guidance law: what each deviation from the note's printed equations buys.

The project departs from the equations as printed in the engineering note in a few
places (each is documented where it is made, in guidance_fmu/estimator.py, pn.py,
velocity.py and the GuidanceParams defaults in law.py).  This script reverts each
departure on its own to the printed form, then all of them at once, and flies every
shipped scenario with the in-process reference simulation
(:func:`cosim.reference.simulate_in_process`, point mass, 80 Hz, records at 1 Hz, stop time
2000 s).  It is a measurement script, not a test: it prints what happens and asserts
nothing about it.

    python tools/ablation.py                      # every variant, every shipped case
    python tools/ablation.py --cases fig2 table2_square --variants baseline no_lookahead
    python tools/ablation.py --markdown --json /tmp/ablation.json

Variants (``--variants`` keys; see :data:`VARIANTS`):

    baseline            the project's law
    lag_1s              the baseline with 1 s command lags on both aircraft
    abs_along_track     1. Eq. (9) with |dy_RFE|
    signed_cubic        2. Eq. (9)'s cubic on the signed dpsi, t_hat < 0 allowed
    no_lookahead        3. PN on the rendezvous point to the end
    no_gain_clamp       4. gain clamp opened to [1e-6, 1e4]
    gain_unbounded      4b. as 4, and a negative gain allowed
    printed_dpsi        5. lambda_req = -wrap(Psi_f - psi)/wrap(Phi_f - phi)
    no_stopping_bound   6. no stopping-distance bound on the target speed
    groundspeed_vt      7. tanker groundspeed as V_T in Eq. (21)
    no_speed_floor      8. Eq. (21) without the |dV|/T floor
    euler_adaptation    9. Eq. (8) (the project's |ds/dt| rate) by explicit Euler
    k_half              10. k = 0.5
    signed_rate         12. Eq. (8) rate kappa (ds/dt) / s with signed ds/dt
    pn_latched          13. PN latched for good (no disengage when the target is behind)
    signed_rate_latched 12 and 13 together
    no_turnback         14. without the turn-back addition (guidance_fmu/turnback.py)
    all_printed         11. 1-9, 12 and 13 together (Eq. 8 signed and by Euler), and
                        without the turn-back addition

``--maneuvers`` replaces each scenario's tanker maneuver by each plan of
:data:`MANEUVERS` (a single turn from 30 s: right or left at 1.5 deg/s for 120 or
60 s, at 1.0 deg/s for 90 s, at 2.0 deg/s for 45 s, or no turn), flies the four wind
scenarios of :data:`MANEUVER_SCENARIOS` with each (36 cases, stop time 3000 s), and
by default runs only the variants of :data:`MANEUVER_VARIANTS` (baseline, 12, 13,
12+13): the shipped scenarios all turn right, and left turns are where the
deviations 12 and 13 matter.

    python tools/ablation.py --maneuvers --markdown --json /tmp/maneuvers.json

How a deviation is reverted, without touching guidance_fmu:

* through a :class:`~guidance_fmu.GuidanceParams` field (``dataclasses.replace`` on
  ``case.guidance``), where the deviation is a parameter (look-ahead, gain clamp,
  stopping-distance bound, speed floor, k);
* by replacing a module attribute for the duration of the run, where it is a
  function: ``law.py`` calls ``estimator.rendezvous_point``, ``pn.required_gain``,
  ``pn.should_disengage`` and ``pn.adapt_gain`` through the module objects, and
  ``estimator.rendezvous_point`` looks up ``time_to_rendezvous`` in its module at
  call time, so a replaced attribute is the one that runs.  Every replacement counts
  its calls (a run whose replacement was never called is reported as an error) and
  the calls on which its result differs from the project function's;
* for V_T in Eq. (21), by a subclass of RendezvousGuidance installed as
  ``cosim.reference.RendezvousGuidance``: it hands ``update`` a tanker state whose
  airspeed field holds the tanker's groundspeed.  In ``law.py`` the tanker airspeed
  is read only by the velocity controller, so nothing else sees the change.

Every run uses an observing subclass of RendezvousGuidance (same law) that counts, at
the full 80 Hz, heading-rate command reversals and PN mode switches in the last 100 s:
this tells chatter (flipping every step) from a slow bang-bang weave, which the 1 Hz
records cannot.  The "what happens" line of the summary is derived from these counts
and from the recorded tracks only.

Each run is bounded by the stop time (2000 s; 3000 s with ``--maneuvers``): a
diverging case simply ends there.  Runs go to a pool of worker processes (2 by
default).  A variant is a subclass of the law with some of its replaceable equations
(class attributes of ``RendezvousGuidance``) swapped, handed to the reference engine
as its ``guidance_factory``: nothing in the project is patched.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing
import sys
import time
from dataclasses import dataclass, field

import guidance_fmu
import plant_models
from guidance_fmu import RendezvousGuidance, estimator, pn
from guidance_fmu.geometry import bearing_of_los, wrap_angle

from cosim import case as case_mod, reference, scenario
from cosim.units import DEG, FPS, FT

STOP_TIME = 2000.0      #: s, upper bound of every run
RECORD_EVERY = 80       #: record one sample per simulated second (80 Hz step)
LAG = 1.0               #: s, command lag of the lagged baseline
TAIL = 100.0            #: s, window at the end of a run for the chatter count
HALF_PI = 0.5 * math.pi

# --maneuvers: each wind scenario with each of these tanker flight plans.
MANEUVER_SCENARIOS = ("fig2", "table2_square", "table2_diamond", "table2_circle")
MANEUVER_START = 30.0           #: s, start of the tanker turn
MANEUVER_STOP_TIME = 3000.0     #: s, upper bound of every --maneuvers run


@dataclass(frozen=True)
class Maneuver:
    """A single-segment tanker flight plan: a turn from MANEUVER_START."""

    key: str
    turn_rate_dps: float    #: + = clockwise (right)
    duration_s: float

    @property
    def label(self) -> str:
        if self.turn_rate_dps == 0.0:
            return "no turn"
        side = "right" if self.turn_rate_dps > 0.0 else "left"
        return f"{side} {abs(self.turn_rate_dps):.1f} deg/s for {self.duration_s:.0f} s"

    def flight_plan(self) -> plant_models.FlightPlan:
        """The plan replacing the scenario's (a zero-rate segment for "no turn",
        which commands exactly what no segment would)."""
        return plant_models.FlightPlan([plant_models.Segment(
            MANEUVER_START, self.duration_s, self.turn_rate_dps * DEG)])


MANEUVERS: tuple[Maneuver, ...] = (
    Maneuver("R1.5x120", 1.5, 120.0),
    Maneuver("R1.5x60", 1.5, 60.0),
    Maneuver("L1.5x120", -1.5, 120.0),
    Maneuver("L1.5x60", -1.5, 60.0),
    Maneuver("R1.0x90", 1.0, 90.0),
    Maneuver("L1.0x90", -1.0, 90.0),
    Maneuver("R2.0x45", 2.0, 45.0),
    Maneuver("L2.0x45", -2.0, 45.0),
    Maneuver("none", 0.0, 120.0),
)
MANEUVER_BY_KEY = {m.key: m for m in MANEUVERS}
#: variants run by --maneuvers unless --variants is given
MANEUVER_VARIANTS = ("baseline", "signed_rate", "pn_latched", "signed_rate_latched",
                     "no_turnback")


# --- the printed forms ----------------------------------------------------------------
# Each function below has the signature of the project function it stands in for.

_ORIGINAL_TIME_TO_RENDEZVOUS = estimator.time_to_rendezvous
_ORIGINAL_ADAPT_GAIN = pn.adapt_gain


def t_hat_abs_along_track(range_tr, along_track, heading_diff, groundspeed):
    """Eq. (9) with |dy_RFE| as printed; the cubic (|dpsi|) and the clamp at 0 are the
    project's."""
    return _ORIGINAL_TIME_TO_RENDEZVOUS(range_tr, abs(along_track), heading_diff,
                                        groundspeed)


def t_hat_signed_cubic(range_tr, along_track, heading_diff, groundspeed):
    """Eq. (9) with the printed cubic -(dpsi - pi/2)^3/(pi/2)^3 of the *signed* dpsi
    and t_hat not kept >= 0; the along-track distance stays signed."""
    x = (heading_diff - HALF_PI) / HALF_PI
    return (range_tr * (1.0 + abs(heading_diff)) - along_track * -(x * x * x)) / groundspeed


def t_hat_printed(range_tr, along_track, heading_diff, groundspeed):
    """Eq. (9) exactly as printed: |dy_RFE|, signed dpsi in the cubic, no clamp."""
    return t_hat_signed_cubic(range_tr, abs(along_track), heading_diff, groundspeed)


def required_gain_printed(heading, phi, phi_final):
    """Eq. (4) read as printed: lambda = -wrap(Psi_f - psi) / wrap(Phi_f - phi), each
    difference wrapped on its own.  Psi_f = -pi/2 - Phi_f (Eq. 5) is recovered from
    phi_final exactly as the estimator formed it."""
    dphi = wrap_angle(phi_final - phi)
    dpsi = wrap_angle(bearing_of_los(phi_final) - heading)
    if dphi == 0.0:
        return -math.inf if dpsi >= 0.0 else math.inf
    return -dpsi / dphi


def adapt_gain_euler(gain, gain_required, kappa, range_rate, s, dt, gain_min, gain_max):
    """The project's Eq. (8) (rate kappa |ds/dt| / s, relaxing toward lambda_req whether
    closing or opening) advanced by one explicit Euler step instead of the exact
    exponential; only the integration scheme changes.  The clamps on the target gain
    and on the result are kept (they are variant 4's)."""
    target = min(max(gain_required, gain_min), gain_max)
    if s < 1e-12:
        return min(max(gain, gain_min), gain_max)
    new = gain - kappa / s * (gain - target) * abs(range_rate) * dt
    return min(max(new, gain_min), gain_max)


def adapt_gain_euler_printed(gain, gain_required, kappa, range_rate, s, dt, gain_min,
                             gain_max):
    """Eq. (8) fully as printed, for variant 11: signed ds/dt (lambda pushed away from
    lambda_req while opening) and one explicit Euler step; clamps kept."""
    target = min(max(gain_required, gain_min), gain_max)
    if s < 1e-12:
        return min(max(gain, gain_min), gain_max)
    new = gain + kappa / s * (gain - target) * range_rate * dt
    return min(max(new, gain_min), gain_max)


def adapt_gain_signed_rate(gain, gain_required, kappa, range_rate, s, dt, gain_min,
                           gain_max):
    """Eq. (8) with the printed rate kappa (ds/dt) / s, signed: lambda relaxes toward
    lambda_req while closing (ds/dt < 0) and is pushed away from it while opening.
    Integrated exactly as the project does (exponential over the step, exponent capped
    at +50 against overflow), with the same clamps."""
    target = min(max(gain_required, gain_min), gain_max)
    if s < 1e-12:
        return min(max(gain, gain_min), gain_max)
    exponent = min(kappa * range_rate / s * dt, 50.0)
    new = target + (gain - target) * math.exp(exponent)
    return min(max(new, gain_min), gain_max)


def never_disengage(gain_required, heading, phi):
    """Latched PN stays latched for good once engaged (no return to Eq. (6))."""
    return False


def adapt_gain_unbounded(gain, gain_required, kappa, range_rate, s, dt, gain_min,
                         gain_max):
    """Eq. (8) integrated as the project does, but with no lower bound worth the name:
    the gain (and its target) may fall below 0, down to -gain_max.  GuidanceParams
    cannot express gain_min <= 0, hence the wrapper."""
    return _ORIGINAL_ADAPT_GAIN(gain, gain_required, kappa, range_rate, s, dt,
                                -gain_max, gain_max)


class ObservedGuidance(RendezvousGuidance):
    """The guidance law, unchanged, that also counts at the full 80 Hz rate what the
    1 Hz records cannot show: sign reversals of the heading-rate command (both sides
    beyond half the turn-rate limit) and switches of the PN mode.  Installed as
    the reference engine's guidance (``guidance_factory``) for every run."""

    last = None     #: the instance of the most recent run

    def __init__(self, params=None):
        super().__init__(params)
        ObservedGuidance.last = self
        self.steps = 0
        self.flip_steps = []      #: step indices of heading-rate reversals
        self.switch_steps = []    #: step indices of PN mode switches
        self._cmd = 0.0
        self._mode = None
        self.disengagements = 0   #: switches from PN (either mode) back to Eq. (6)

    def update(self, receiver, tanker, dt):
        out = super().update(receiver, tanker, dt)
        half = 0.5 * self.params.turn_rate_max
        cmd = out.heading_rate_cmd
        if cmd * self._cmd < 0.0 and abs(cmd) > half and abs(self._cmd) > half:
            self.flip_steps.append(self.steps)
        if self._mode is not None and out.mode != self._mode:
            self.switch_steps.append(self.steps)
            if out.mode == guidance_fmu.MODE_REORIENT:
                self.disengagements += 1
        self._cmd, self._mode = cmd, out.mode
        self.steps += 1
        return out

    def tail_counts(self, tail_steps: int) -> tuple[int, int]:
        """(heading-rate reversals, mode switches) within the last tail_steps steps."""
        first = self.steps - tail_steps
        return (sum(1 for i in self.flip_steps if i >= first),
                sum(1 for i in self.switch_steps if i >= first))


class GroundspeedVTGuidance(ObservedGuidance):
    """The guidance law with the tanker's *groundspeed* as V_T in Eq. (21).

    The tanker state handed to the law carries the groundspeed in its airspeed field;
    law.py reads the tanker airspeed only in the velocity controller (target speed and
    its stopping-distance bound), so the estimator and PN are unchanged.
    """

    calls = 0

    def update(self, receiver, tanker, dt):
        GroundspeedVTGuidance.calls += 1
        vg = math.hypot(tanker.v_east, tanker.v_north)
        return super().update(receiver, dataclasses.replace(tanker, airspeed=vg), dt)


# --- variants -------------------------------------------------------------------------

@dataclass(frozen=True)
class Patch:
    """A part of the law replaced for a run: ``attribute`` of RendezvousGuidance (one
    of its replaceable equations, defined in module ``target``) by ``replacement``,
    or, with ``attribute`` None, the law's class by ``replacement`` (a subclass)."""

    target: object
    attribute: str | None
    replacement: object

    @property
    def name(self) -> str:
        if self.attribute is None:
            return f"guidance_fmu.RendezvousGuidance -> {self.replacement.__name__}"
        return f"{self.target.__name__}.{self.attribute}"


@dataclass(frozen=True)
class Variant:
    """One configuration of the guidance law (baseline or a printed-form revert)."""

    key: str
    label: str              #: short title for tables
    reverts: str            #: what is reverted to the printed form, and how
    params: dict = field(default_factory=dict)      #: GuidanceParams replacements
    patches: tuple = ()                             #: Patch objects
    lag: float = 0.0        #: command lag (turn rate and acceleration) on both aircraft


P_ABS_DY = Patch(estimator, "time_to_rendezvous", t_hat_abs_along_track)
P_CUBIC = Patch(estimator, "time_to_rendezvous", t_hat_signed_cubic)
P_T_HAT = Patch(estimator, "time_to_rendezvous", t_hat_printed)
P_GAIN_REQ = Patch(pn, "required_gain", required_gain_printed)
P_EULER = Patch(pn, "adapt_gain", adapt_gain_euler)
P_EULER_PRINTED = Patch(pn, "adapt_gain", adapt_gain_euler_printed)
P_SIGNED_RATE = Patch(pn, "adapt_gain", adapt_gain_signed_rate)
P_GAIN_FREE = Patch(pn, "adapt_gain", adapt_gain_unbounded)
P_LATCHED = Patch(pn, "should_disengage", never_disengage)
P_VT_GROUND = Patch(guidance_fmu, None, GroundspeedVTGuidance)

NO_LOOKAHEAD = {"lookahead_distance": 0.0}
NO_GAIN_CLAMP = {"gain_min": 1e-6, "gain_max": 1e4}
NO_STOPPING_BOUND = {"stopping_fraction": 1e6}
NO_SPEED_FLOOR = {"speed_time_constant": 0.0}
NO_TURNBACK = {"turnback": 0.0}

VARIANTS: tuple[Variant, ...] = (
    Variant("baseline", "baseline", "the project's law, nothing reverted"),
    Variant("lag_1s", "baseline, 1 s lags",
            "nothing reverted; 1 s first-order lag on turn rate and acceleration of "
            "both aircraft (turn_rate_tau = accel_tau = 1 s)", lag=LAG),
    Variant("abs_along_track", "1. Eq. (9) with |dy_RFE|",
            "estimator.time_to_rendezvous gets |dy_RFE| (cubic on |dpsi|, t_hat >= 0 "
            "kept)", patches=(P_ABS_DY,)),
    Variant("signed_cubic", "2. Eq. (9) cubic on signed dpsi, t_hat < 0 allowed",
            "estimator.time_to_rendezvous: -(dpsi - pi/2)^3/(pi/2)^3 with signed dpsi, "
            "no clamp of t_hat at 0 (dy_RFE stays signed)", patches=(P_CUBIC,)),
    Variant("no_lookahead", "3. no look-ahead point",
            "lookahead_distance = 0: PN steers at the rendezvous point to the end",
            params=NO_LOOKAHEAD),
    Variant("no_gain_clamp", "4. gain not clamped",
            "gain_min = 1e-6, gain_max = 1e4 (the engage latch at lambda > 2 stays)",
            params=NO_GAIN_CLAMP),
    Variant("gain_unbounded", "4b. gain not clamped, below 0 allowed",
            "as 4, and pn.adapt_gain clamps to [-1e4, 1e4], so the gain may turn "
            "negative as Eq. (8) printed allows", params=NO_GAIN_CLAMP,
            patches=(P_GAIN_FREE,)),
    Variant("printed_dpsi", "5. dpsi wrapped on its own",
            "pn.required_gain = -wrap(Psi_f - psi)/wrap(Phi_f - phi) instead of "
            "1 + e/dphi", patches=(P_GAIN_REQ,)),
    Variant("no_stopping_bound", "6. no stopping-distance bound",
            "stopping_fraction = 1e6 (only the airspeed envelope limits the target speed)",
            params=NO_STOPPING_BOUND),
    Variant("groundspeed_vt", "7. tanker groundspeed as V_T",
            "Eq. (21) V_T = tanker groundspeed (tanker state with airspeed := "
            "groundspeed, read only by the velocity controller)", patches=(P_VT_GROUND,)),
    Variant("no_speed_floor", "8. no speed floor in Eq. (21)",
            "speed_time_constant = 0: Eq. (21)'s quadratic term alone",
            params=NO_SPEED_FLOOR),
    Variant("euler_adaptation", "9. Euler gain adaptation",
            "pn.adapt_gain by one explicit Euler step of the project's Eq. (8) (rate "
            "kappa |ds/dt| / s); only the integration scheme changes",
            patches=(P_EULER,)),
    Variant("k_half", "10. k = 0.5", "k = 0.5 (the note's) instead of 2",
            params={"k": 0.5}),
    Variant("signed_rate", "12. Eq. (8) rate with signed ds/dt (printed)",
            "pn.adapt_gain with the printed exponent kappa (ds/dt) / s dt (capped at "
            "+50), so lambda is pushed away from lambda_req while opening; exact "
            "exponential and clamps kept", patches=(P_SIGNED_RATE,)),
    Variant("pn_latched", "13. PN latched for good (no disengage)",
            "pn.should_disengage returns False: once engaged, PN never returns to the "
            "Eq. (6) reorientation turn", patches=(P_LATCHED,)),
    Variant("signed_rate_latched", "12+13. signed ds/dt rate and PN latched",
            "12 and 13 together: Eq. (8) with signed ds/dt (exact exponential) and PN "
            "latched for good", patches=(P_SIGNED_RATE, P_LATCHED)),
    Variant("no_turnback", "14. no turn-back addition",
            "turnback = 0: none of the turn-back, intercept, approach and first turn of "
            "guidance_fmu/turnback.py, the law alone", params=NO_TURNBACK),
    Variant("all_printed", "11. all printed forms (1-9, 12, 13)",
            "1-9, 12 and 13 together: printed Eq. (9), no look-ahead, gain not clamped, "
            "printed dpsi, no stopping bound, groundspeed V_T, no speed floor, Eq. (8) "
            "with signed ds/dt by explicit Euler, PN latched for good; and no turn-back "
            "addition (14)",
            params={**NO_LOOKAHEAD, **NO_GAIN_CLAMP, **NO_STOPPING_BOUND,
                    **NO_SPEED_FLOOR, **NO_TURNBACK},
            patches=(P_T_HAT, P_GAIN_REQ, P_EULER_PRINTED, P_VT_GROUND, P_LATCHED)),
)
VARIANT_BY_KEY = {v.key: v for v in VARIANTS}


# --- one run ----------------------------------------------------------------------------

class _CallCounter:
    """Wrap a replacement function so that the run can show it was actually called,
    and how often its result differed from the project function it stands in for."""

    def __init__(self, fn, original):
        self.fn = fn
        self.original = original
        self.calls = 0
        self.differs = 0

    def __call__(self, *args):
        self.calls += 1
        value = self.fn(*args)
        if not math.isclose(value, self.original(*args), rel_tol=1e-6, abs_tol=1e-9):
            self.differs += 1
        return value


def make_case(variant: Variant, case_name: str,
              maneuver: str | None = None) -> case_mod.Case:
    """The shipped case with the variant's parameters and lags, stop time 2000 s; with
    a ``maneuver`` key (see :data:`MANEUVERS`), the tanker flies that plan instead of
    the scenario's and the stop time is 3000 s."""
    case = scenario.load(case_name).case
    case.stop_time = STOP_TIME
    if maneuver is not None:
        case.flight_plan = MANEUVER_BY_KEY[maneuver].flight_plan()
        case.stop_time = MANEUVER_STOP_TIME
    if variant.params:
        case.guidance = dataclasses.replace(case.guidance, **variant.params)
    if variant.lag:
        for aircraft in (case.receiver, case.tanker):
            aircraft["turn_rate_tau"] = variant.lag
            aircraft["accel_tau"] = variant.lag
    return case


def guidance_class(variant: Variant):
    """(the variant's guidance class, {patch name: counter with .calls (and .differs
    for functions)}): ObservedGuidance (or the variant's subclass of it) with the
    variant's equations in place of the law's, each wrapped in a call counter.  The
    reference engine makes its guidance with it (its ``guidance_factory``)."""
    base = ObservedGuidance
    counters = {}
    attributes = {}
    for p in variant.patches:
        if p.attribute is None:
            base = p.replacement
            base.calls = 0
            counters[p.name] = base
        else:
            counter = _CallCounter(p.replacement, getattr(RendezvousGuidance, p.attribute))
            counters[p.name] = counter
            attributes[p.attribute] = staticmethod(counter)
    return type(f"{base.__name__}_{variant.key}", (base,), attributes), counters


def simulate_variant(variant: Variant, case_name: str,
                     maneuver: str | None = None) -> case_mod.Result:
    """Fly one case with one variant (and optionally one of :data:`MANEUVERS`);
    returns the reference Result (1 Hz records).

    Also usable on its own to look at time series, e.g.
    ``simulate_variant(VARIANT_BY_KEY['no_lookahead'], 'fig2').columns`` or
    ``simulate_variant(VARIANT_BY_KEY['signed_rate'], 'fig2', 'L1.5x120')``.
    """
    case = make_case(variant, case_name, maneuver)
    guidance, counters = guidance_class(variant)
    result = reference.simulate_in_process(case, record_every=RECORD_EVERY, guidance_factory=guidance)
    calls = {name: c.calls for name, c in counters.items()}
    differs = {name: c.differs for name, c in counters.items() if hasattr(c, "differs")}
    unused = [name for name, n in calls.items() if n == 0]
    if unused:
        raise RuntimeError(f"variant {variant.key}: patch of {', '.join(unused)} "
                           f"was never called; the revert did not take effect")
    result.patch_calls = calls
    result.patch_differs = differs
    result.observed = ObservedGuidance.last
    return result


def _relative_track(c):
    """Per 1 Hz record: (range, along-track offset) of the receiver to the tanker, the
    offset + when the receiver is ahead of the tanker along the tanker's heading."""
    out = []
    for re_, rn, te, tn, psi in zip(c["receiver.east"], c["receiver.north"],
                                    c["tanker.east"], c["tanker.north"],
                                    c["tanker.heading"]):
        de, dn = re_ - te, rn - tn
        out.append((math.hypot(de, dn), de * math.sin(psi) + dn * math.cos(psi)))
    return out


def _after_first_close(track, close=1000.0 * FT, band=10.0 * FT):
    """(largest range after first coming within ``close``, number of times the
    receiver then crossed the tanker's lateral line by more than ``band``).  A
    receiver that flies through the tanker and comes back shows both."""
    first = next((i for i, (rng, _) in enumerate(track) if rng <= close), None)
    if first is None:
        return None, 0
    side = 0
    crossings = 0
    for _, ahead in track[first:]:
        s = 1 if ahead > band else -1 if ahead < -band else 0
        if s and side and s != side:
            crossings += 1
        if s:
            side = s
    return max(rng for rng, _ in track[first:]), crossings


def case_key(case_name: str, maneuver: str | None = None) -> str:
    """Name of a run's case in the results: the scenario, or "scenario/maneuver"."""
    return case_name if maneuver is None else f"{case_name}/{maneuver}"


def measure(variant_key: str, case_name: str, maneuver: str | None = None) -> dict:
    """One run reduced to the figures the tables print (note units: ft, ft/s, deg),
    plus diagnostics for the JSON file and the "what happens" line."""
    variant = VARIANT_BY_KEY[variant_key]
    key = case_key(case_name, maneuver)
    wall0 = time.perf_counter()
    try:
        r = simulate_variant(variant, case_name, maneuver)
    except Exception as exc:       # reported in the table, never hidden
        return {"variant": variant_key, "case": key, "scenario": case_name,
                "maneuver": maneuver, "error": repr(exc),
                "wall_time_s": time.perf_counter() - wall0}
    c = r.columns
    f = r.final
    track = _relative_track(c)
    overshoot, crossings = _after_first_close(track)
    i_min = min(range(len(track)), key=lambda i: track[i][0])
    flips, switches = r.observed.tail_counts(int(round(TAIL / make_case(
        variant, case_name, maneuver).step)))
    gains = c["guidance.gain"][1:]
    t_hats = c["guidance.t_hat"][1:]
    return {
        "variant": variant_key,
        "case": key,
        "scenario": case_name,
        "maneuver": maneuver,
        "rendezvous": r.rendezvous,
        "time_s": r.time,
        "sim_time_s": r.sim_time,
        "final_distance_ft": f["distance"] / FT,
        "heading_error_deg": f["heading_error"] / DEG,
        "airspeed_error_fps": f["airspeed_error"] / FPS,
        "min_distance_ft": f["min_distance"] / FT,
        "final_closure_fps": f["closure_rate"] / FPS,
        "final_ahead_ft": track[-1][1] / FT,
        "time_of_min_distance_s": c["time"][i_min],
        "max_distance_after_1000ft_ft": None if overshoot is None else overshoot / FT,
        "tanker_crossings_after_1000ft": crossings,
        "tail_heading_rate_reversals": flips,
        "tail_mode_switches": switches,
        "tail_s": min(TAIL, r.sim_time),
        "pn_disengagements": r.observed.disengagements,
        "final_mode": c["guidance.mode"][-1],
        "final_gain": c["guidance.gain"][-1],
        "gain_range": [min(gains), max(gains)] if gains else None,
        "t_hat_min_s": min(t_hats) if t_hats else None,
        "patch_calls": r.patch_calls,
        "patch_calls_differing": r.patch_differs,
        "wall_time_s": time.perf_counter() - wall0,
    }


def _measure_task(task):
    return measure(*task)


# --- reporting --------------------------------------------------------------------------

def _fmt(x, digits=1):
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if not math.isfinite(x):
        return str(x)
    if abs(x) >= 1e5:
        return f"{x:.3g}"
    if abs(x) >= 100:
        return f"{x:,.0f}"
    if abs(x) >= 0.01 or x == 0:
        return f"{x:.{digits}f}" if abs(x) >= 1 else f"{x:.{max(digits, 2)}f}"
    return f"{x:.1e}"


CASE_COLUMNS = (
    ("case", "case", None),
    ("rendezvous", "rendezvous", None),
    ("time to rendezvous (s)", "time_s", 1),
    ("final distance (ft)", "final_distance_ft", 2),
    ("heading error (deg)", "heading_error_deg", 3),
    ("airspeed error (ft/s)", "airspeed_error_fps", 3),
    ("min distance (ft)", "min_distance_ft", 2),
)


def case_rows(rows):
    out = []
    for r in rows:
        if "error" in r:
            out.append([r["case"], "error", r["error"], "", "", "", ""])
            continue
        out.append([r["case"]] + [_fmt(r[k], d or 1) for _, k, d in CASE_COLUMNS[1:]])
    return out


def worst(rows, key):
    vals = [r[key] for r in rows if "error" not in r]
    return max(vals) if vals else None


def _span(rows, key):
    lo = min(r[key] for r in rows)
    hi = max(r[key] for r in rows)
    return _fmt(lo, 0) if _fmt(lo, 0) == _fmt(hi, 0) else f"{_fmt(lo, 0)}-{_fmt(hi, 0)}"


def _side(rows):
    ahead = [r["final_ahead_ft"] for r in rows]
    return "ahead of" if min(ahead) > 0 else "behind" if max(ahead) < 0 else "around"


def _passed(rows):
    """', closest approach X-Y ft' when every run came far closer than it ended."""
    if all(r["min_distance_ft"] < 0.2 * r["final_distance_ft"] for r in rows):
        return f", closest approach {_span(rows, 'min_distance_ft')} ft"
    return ""


def what_happens(rows, baseline_rows=None) -> str:
    """One line describing a variant's outcome, derived from the figures alone."""
    ok = [r for r in rows if "error" not in r]
    errors = len(rows) - len(ok)
    failed = [r for r in ok if not r["rendezvous"]]
    met = [r for r in ok if r["rendezvous"]]
    parts = []
    if errors:
        parts.append(f"{errors} run(s) raised")
    if met:
        far = [r for r in met if r["final_distance_ft"] > 10.0]
        if far:
            parts.append(f"{len(far)} declared but settle "
                         f"{_span(far, 'final_distance_ft')} ft {_side(far)} the tanker")
        through = [r for r in met if r["tanker_crossings_after_1000ft"] >= 1
                   and (r["max_distance_after_1000ft_ft"] or 0.0) > 2000.0]
        if through:
            parts.append(f"{len(through)} fly through the tanker "
                         f"({_span(through, 'tanker_crossings_after_1000ft')} crossings, "
                         f"out to {_span(through, 'max_distance_after_1000ft_ft')} ft) "
                         f"before meeting")
        if baseline_rows:
            base = {r["case"]: r for r in baseline_rows if "error" not in r}
            dts = [r["time_s"] - base[r["case"]]["time_s"] for r in met
                   if r["case"] in base and base[r["case"]].get("rendezvous")]
            if dts:
                lo, hi = round(min(dts)) + 0.0, round(max(dts)) + 0.0
                if max(abs(lo), abs(hi)) < 1.0:
                    parts.append(f"{len(met)} meet as in the baseline")
                else:
                    parts.append(f"{len(met)} meet, {lo:+.0f} to {hi:+.0f} s vs baseline")
    if failed:
        chatter = [r for r in failed if r["tail_heading_rate_reversals"] > 2 * r["tail_s"]
                   or r["tail_mode_switches"] > 2 * r["tail_s"]]
        weave = [r for r in failed if r not in chatter
                 and r["tail_heading_rate_reversals"] >= 4]
        settled = [r for r in failed if r not in chatter and r not in weave
                   and abs(r["final_closure_fps"]) < 1.0]
        diverged = [r for r in failed if r not in chatter + weave + settled]
        if chatter:
            parts.append(f"{len(chatter)} chatter (command or PN mode flipping at 80 Hz), "
                         f"ending {_span(chatter, 'final_distance_ft')} ft "
                         f"{_side(chatter)} the tanker")
        if weave:
            for r in weave:
                r["weave_period_s"] = 2.0 * r["tail_s"] / r["tail_heading_rate_reversals"]
            parts.append(f"{len(weave)} weave bang-bang at the turn-rate limit "
                         f"(period {_span(weave, 'weave_period_s')} s), ending "
                         f"{_span(weave, 'final_distance_ft')} ft away")
        if settled:
            parts.append(f"{len(settled)} hold station {_span(settled, 'final_distance_ft')}"
                         f" ft {_side(settled)} the tanker (closure < 1 ft/s, outside the "
                         f"range gate){_passed(settled)}")
        if diverged:
            parts.append(f"{len(diverged)} end {_span(diverged, 'final_distance_ft')} ft "
                         f"away, still opening or closing{_passed(diverged)}")
    return "; ".join(parts) if parts else "-"


def table(headers, rows, markdown):
    if markdown:
        lines = ["| " + " | ".join(h.replace("|", "\\|") for h in headers) + " |",
                 "|" + "|".join("---" for _ in headers) + "|"]
        lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |"
                  for row in rows]
        return "\n".join(lines)
    widths = [max(len(str(h)), *(len(str(row[i])) for row in rows)) if rows else len(h)
              for i, h in enumerate(headers)]
    fmt = "  ".join(f"{{:<{w}}}" if i == 0 else f"{{:>{w}}}" for i, w in enumerate(widths))
    lines = [fmt.format(*headers), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*(str(c) for c in row)) for row in rows]
    return "\n".join(lines)


def _times(rows):
    """(max, median) time to rendezvous over the runs that met, or (None, None)."""
    ts = sorted(r["time_s"] for r in rows if r.get("rendezvous"))
    if not ts:
        return None, None
    mid = len(ts) // 2
    return ts[-1], ts[mid] if len(ts) % 2 else 0.5 * (ts[mid - 1] + ts[mid])


def summary_rows(variants, results, n_cases):
    base = results.get("baseline")
    rows = []
    for v in variants:
        rs = results[v.key]
        n = sum(1 for r in rs if r.get("rendezvous"))
        t_max, t_med = _times(rs)
        rows.append([v.label, f"{n}/{n_cases}", _fmt(t_max, 0), _fmt(t_med, 0),
                     _fmt(worst(rs, "final_distance_ft"), 2),
                     _fmt(worst(rs, "heading_error_deg"), 3),
                     _fmt(worst(rs, "airspeed_error_fps"), 3),
                     what_happens(rs, base if v.key != "baseline" else None)])
    return rows


SUMMARY_HEADERS = ("variant", "rendezvous", "max time (s)", "median time (s)",
                   "worst final distance (ft)",
                   "worst heading error (deg)", "worst airspeed error (ft/s)",
                   "what happens")


def maneuver_matrix(rows, scenarios, maneuvers):
    """Rows: tanker flight plans; columns: scenarios; a cell is the time to rendezvous
    (s), or "no, X ft" with the final distance, or "error"."""
    by = {(r["scenario"], r["maneuver"]): r for r in rows}
    out = []
    for m in maneuvers:
        line = [MANEUVER_BY_KEY[m].label]
        for c in scenarios:
            r = by.get((c, m))
            if r is None:
                line.append("-")
            elif "error" in r:
                line.append("error")
            elif r["rendezvous"]:
                line.append(f"{_fmt(r['time_s'], 0)} s")
            else:
                line.append(f"no, {_fmt(r['final_distance_ft'], 0)} ft")
        out.append(line)
    return out


def failure_rows(rows):
    """Per failed run: where it ended and what the law was doing."""
    out = []
    for r in rows:
        if "error" in r or r["rendezvous"]:
            continue
        out.append([r["case"], _fmt(r["final_distance_ft"], 0), _fmt(r["min_distance_ft"], 0),
                    _fmt(r["time_of_min_distance_s"], 0), _fmt(r["final_closure_fps"], 1),
                    str(int(r["final_mode"])), _fmt(r["final_gain"], 2),
                    str(r["pn_disengagements"])])
    return out


FAILURE_HEADERS = ("case", "final distance (ft)", "min distance (ft)",
                   "time of min distance (s)", "final closure (ft/s)", "final mode",
                   "final gain", "PN disengagements")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python tools/ablation.py",
        description="Revert each deviation from the note's printed equations, one at a "
                    "time and all together, and measure the effect on the shipped "
                    "scenarios (point mass, 80 Hz, stop time 2000 s), or with "
                    "--maneuvers over a set of tanker turns (stop time 3000 s).")
    ap.add_argument("--cases", nargs="+", default=None,
                    metavar="NAME", help="shipped scenarios to fly (default: all but the "
                    "*_calibrated ones of docs/calibration.md; with "
                    "--maneuvers: " + ", ".join(MANEUVER_SCENARIOS) + ")")
    ap.add_argument("--variants", nargs="+", default=None,
                    choices=[v.key for v in VARIANTS], metavar="KEY",
                    help="variants to run (default: all; with --maneuvers: "
                         + ", ".join(MANEUVER_VARIANTS) + "): "
                         + ", ".join(v.key for v in VARIANTS))
    ap.add_argument("--maneuvers", action="store_true",
                    help="instead of each scenario's own tanker maneuver, fly every case "
                         "with each tanker flight plan of MANEUVERS (turn from "
                         f"{MANEUVER_START:.0f} s: " + ", ".join(m.label for m in MANEUVERS)
                         + f"), stop time {MANEUVER_STOP_TIME:.0f} s")
    ap.add_argument("--markdown", action="store_true",
                    help="print markdown tables (for pasting into a README)")
    ap.add_argument("--json", metavar="PATH", help="write every per-case result here")
    ap.add_argument("--processes", type=int, default=2,
                    help="worker processes (default 2)")
    args = ap.parse_args(argv)

    if args.cases is None:
        # The documented ablation is of the note's stand-ins; the calibrated scenarios
        # (docs/calibration.md) came later and are flown only when named.
        args.cases = (list(MANEUVER_SCENARIOS) if args.maneuvers else
                      [n for n in scenario.shipped() if not n.endswith("_calibrated")])
    if args.variants is None:
        args.variants = (list(MANEUVER_VARIANTS) if args.maneuvers
                         else [v.key for v in VARIANTS])
    for name in args.cases:
        try:
            scenario.resolve(name)       # fail early, naming the shipped scenarios
        except scenario.ScenarioError as exc:
            ap.error(str(exc))
    variants = [VARIANT_BY_KEY[k] for k in args.variants]
    maneuvers = [m.key for m in MANEUVERS] if args.maneuvers else [None]
    tasks = [(v.key, c, m) for v in variants for c in args.cases for m in maneuvers]
    stop_time = MANEUVER_STOP_TIME if args.maneuvers else STOP_TIME

    wall0 = time.perf_counter()
    if args.processes > 1:
        with multiprocessing.get_context("spawn").Pool(args.processes) as pool:
            done = pool.map(_measure_task, tasks, chunksize=1)
    else:
        done = [_measure_task(t) for t in tasks]
    wall = time.perf_counter() - wall0

    results = {v.key: [r for r in done if r["variant"] == v.key] for v in variants}
    n_cases = len(args.cases) * len(maneuvers)
    md = args.markdown
    out = []
    title = "## " if md else ""
    if args.maneuvers:
        out.append(f"{title}Ablation over tanker maneuvers: printed forms of Eq. (8) and "
                   f"the PN latch vs. the project's")
        out.append("")
        out.append(f"Point mass, 80 Hz, stop time {stop_time:.0f} s; cases: "
                   f"{', '.join(args.cases)}, each with the tanker turning from "
                   f"{MANEUVER_START:.0f} s: "
                   f"{'; '.join(MANEUVER_BY_KEY[m].label for m in maneuvers)} "
                   f"({n_cases} runs per variant).  Times are to rendezvous, over the "
                   f"runs that met.")
    else:
        out.append(f"{title}Ablation: printed forms of the note's equations vs. the "
                   f"project's")
        out.append("")
        out.append(f"Point mass, 80 Hz, stop time {stop_time:.0f} s; "
                   f"cases: {', '.join(args.cases)}.")
    out.append("")
    out.append(table(SUMMARY_HEADERS, summary_rows(variants, results, n_cases), md))
    for v in variants:
        n_met = sum(1 for r in results[v.key] if r.get("rendezvous"))
        out.append("")
        out.append(f"{'### ' if md else ''}{v.label}")
        out.append("")
        out.append(f"Reverted: {v.reverts}.  Rendezvous: {n_met}/{n_cases}.")
        out.append("")
        if args.maneuvers:
            out.append(table(["tanker flight plan", *args.cases],
                             maneuver_matrix(results[v.key], args.cases, maneuvers), md))
            fails = failure_rows(results[v.key])
            if fails:
                out.append("")
                out.append("Runs that did not meet (final mode 0 = Eq. (6) turn, 1 = PN "
                           "on the rendezvous point, 2 = PN on the look-ahead point):")
                out.append("")
                out.append(table(FAILURE_HEADERS, fails, md))
        else:
            out.append(table([h for h, _, _ in CASE_COLUMNS], case_rows(results[v.key]),
                             md))
    out.append("")
    cpu = sum(r["wall_time_s"] for r in done)
    out.append(f"Total wall time: {wall:.1f} s for {len(tasks)} runs "
               f"({cpu:.1f} s of run time over {max(args.processes, 1)} process(es)).")
    print("\n".join(out))

    if args.json:
        payload = {
            "stop_time_s": stop_time,
            "cases": args.cases,
            "maneuvers": ([{"key": m.key, "label": m.label, "start_s": MANEUVER_START,
                            "duration_s": m.duration_s,
                            "turn_rate_dps": m.turn_rate_dps} for m in MANEUVERS]
                          if args.maneuvers else None),
            "wall_time_s": wall,
            "guidance_fmu": guidance_fmu.__file__,
            "variants": [{"key": v.key, "label": v.label, "reverts": v.reverts,
                          "params": v.params, "patches": [p.name for p in v.patches],
                          "lag_s": v.lag, "results": results[v.key]}
                         for v in variants],
        }
        with open(args.json, "w") as fh:
            json.dump(payload, fh, indent=1)
        print(f"Per-case results written to {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
