"""A datalink (or a navigation sensor) between an aircraft's true state and the guidance.

The note assumes the receiver knows the tanker's exact state at every step.  A real
rendezvous gets it over a datalink: sampled at a message rate, late, sometimes not at
all, and noisy, since the tanker knows its own state only through its navigation
system.  :class:`Datalink` models that channel; with other settings
(:data:`NAVIGATION_DEFAULTS`: every step, no latency, no loss) the same model is the
receiver's own navigation error.  SI units throughout; standard library only.

What happens to one message
---------------------------
* **Sampling.** A message is due every ``1 / rate`` seconds from t = 0.  It is taken
  at the first step that starts at or after its due time, from the true state at that
  step's start t; its *time of validity* is t (when the state was true).
* **Loss**, a two-state (Gilbert-Elliott) chain advanced once per message: in the bad
  state the message is lost.  ``loss`` is the long-run fraction of messages lost and
  ``outage_mean`` the mean length of a run of lost messages, s.  A run of independent
  losses is 1 / (1 - loss) messages long on average, so a shorter ``outage_mean``
  (0 included) means independent losses.  The chain starts in its stationary
  distribution.
* **Latency.** A message taken at t arrives at t + latency + jitter * u, u uniform in
  [0, 1) per message; messages may overtake one another and an arrival older than the
  message already held is dropped.
* **Noise**: every state component of the message gets a bias (fixed) plus a zero-mean
  Gaussian error with the 1-sigma given, white, or first-order Gauss-Markov with
  ``correlation_time`` (the error of one message is exp(-dt / correlation_time) times
  the previous one's plus fresh noise, with the same 1-sigma).  Position noise is per
  axis (north and east each), as is velocity noise.  The turn rate is passed
  unchanged; the heading is wrapped to [-pi, pi); a noisy airspeed is floored at
  :data:`AIRSPEED_FLOOR`.
* **Output**: the newest message received so far (state, time of validity) and a
  valid flag, which is 0 until the first message arrives and 1 after.

Random numbers: three :class:`random.Random` streams (loss, jitter, noise) seeded from
``seed``; every message draws from each stream whether or not it is lost, so two links
with the same seed and different loss rates carry the same noise on the same messages.
The same seed and the same inputs give bit-identical messages.  :meth:`Datalink.get_state`
holds the generators' states, so a restored link continues exactly as the original.
"""

from __future__ import annotations

import heapq
import math
import random
from dataclasses import dataclass, replace

__all__ = ["LinkParams", "Datalink", "LINK_PARAMETERS", "NAVIGATION_DEFAULTS",
           "STATE_FIELDS", "AIRSPEED_FLOOR", "PLACEHOLDER", "ParameterSpec"]

_FT = 0.3048
_DEG = math.pi / 180.0

#: The state a message carries, in this order (SI: m, m, m/s, m/s, rad, m/s, rad/s).
STATE_FIELDS = ("north", "east", "v_north", "v_east", "heading", "airspeed", "turn_rate")
#: Lowest airspeed a noisy message reports, m/s.
AIRSPEED_FLOOR = 1.0
#: The state outputs before the first message arrives (valid = 0): zeros, and an
#: airspeed of AIRSPEED_FLOOR, so that a consumer that requires an airspeed > 0
#: accepts them.
PLACEHOLDER = (0.0, 0.0, 0.0, 0.0, 0.0, AIRSPEED_FLOOR, 0.0)
#: Relative tolerance of the sampling and arrival times (as the flight plan's).
TIME_TOLERANCE = 1e-9
#: Largest seed (the FMU's seed is an FMI Integer).
SEED_MAX = 2 ** 31 - 1


@dataclass(frozen=True)
class ParameterSpec:
    """One link parameter: SI unit, default, inclusive range and meaning."""

    name: str
    unit: str
    default: float
    minimum: float
    maximum: float
    description: str


#: Every link parameter; the defaults are the realistic link (10 Hz,
#: 0.2 s latency, 2 % loss, 3 ft, 0.1 ft/s and 0.05 deg of noise).
LINK_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("rate", "1/s", 10.0, 1.0, 80.0, "message rate, Hz"),
    ParameterSpec("latency", "s", 0.2, 0.0, 5.0, "fixed delay of every message"),
    ParameterSpec("jitter", "s", 0.0, 0.0, 5.0,
                  "extra random delay: uniform in [0, jitter) per message"),
    ParameterSpec("loss", "1", 0.02, 0.0, 1.0, "long-run fraction of messages lost"),
    ParameterSpec("outage_mean", "s", 0.0, 0.0, 3600.0,
                  "mean length of a run of lost messages (shorter than independent "
                  "losses give, 0 included: independent losses)"),
    ParameterSpec("position_noise", "m", 3.0 * _FT, 0.0, 1e4,
                  "1-sigma position noise, per axis (north, east)"),
    ParameterSpec("velocity_noise", "m/s", 0.1 * _FT, 0.0, 100.0,
                  "1-sigma ground-velocity noise, per axis (north, east)"),
    ParameterSpec("heading_noise", "rad", 0.05 * _DEG, 0.0, math.pi, "1-sigma heading noise"),
    ParameterSpec("airspeed_noise", "m/s", 0.1 * _FT, 0.0, 100.0, "1-sigma airspeed noise"),
    ParameterSpec("position_bias_north", "m", 0.0, -1e4, 1e4, "fixed north position error"),
    ParameterSpec("position_bias_east", "m", 0.0, -1e4, 1e4, "fixed east position error"),
    ParameterSpec("velocity_bias_north", "m/s", 0.0, -100.0, 100.0,
                  "fixed north ground-velocity error"),
    ParameterSpec("velocity_bias_east", "m/s", 0.0, -100.0, 100.0,
                  "fixed east ground-velocity error"),
    ParameterSpec("heading_bias", "rad", 0.0, -math.pi, math.pi, "fixed heading error"),
    ParameterSpec("airspeed_bias", "m/s", 0.0, -100.0, 100.0, "fixed airspeed error"),
    ParameterSpec("correlation_time", "s", 0.0, 0.0, 1e5,
                  "correlation time of the noise (first-order Gauss-Markov; 0 = white)"),
)
#: The navigation error's defaults: the receiver's own state at every step of an 80 Hz
#: system, not late, never lost, with the datalink's 3 ft of position noise, and
#: another seed than the datalink's default (the same seed would give both the same
#: noise, which would cancel in the relative position).
NAVIGATION_DEFAULTS = {"rate": 80.0, "latency": 0.0, "jitter": 0.0, "loss": 0.0,
                       "outage_mean": 0.0, "velocity_noise": 0.0, "heading_noise": 0.0,
                       "airspeed_noise": 0.0, "seed": 2}


def _spec_fields(cls):
    """``cls`` as a frozen dataclass with one float field per entry of
    :data:`LINK_PARAMETERS` (its name and default), ahead of the fields it declares."""
    declared = cls.__dict__.get("__annotations__", {})
    cls.__annotations__ = {**{spec.name: float for spec in LINK_PARAMETERS}, **declared}
    for spec in LINK_PARAMETERS:
        setattr(cls, spec.name, spec.default)
    return dataclass(frozen=True)(cls)


@_spec_fields
class LinkParams:
    """Link settings, SI: one float field per entry of :data:`LINK_PARAMETERS` (its
    range and meaning there), and the seed of the link's random numbers."""

    seed: int = 1

    def __post_init__(self) -> None:
        for spec in LINK_PARAMETERS:
            value = getattr(self, spec.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not (math.isfinite(value) and spec.minimum <= value <= spec.maximum):
                raise ValueError(
                    f"link parameter {spec.name} = {value!r} {spec.unit} is out of range: "
                    f"allowed [{spec.minimum:g}, {spec.maximum:g}]")
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
            raise ValueError(f"link parameter seed = {seed!r} is out of range: "
                             f"allowed an integer in [0, {SEED_MAX}]")

    @classmethod
    def navigation(cls, **kw) -> "LinkParams":
        """Navigation-error settings: :data:`NAVIGATION_DEFAULTS` updated by ``kw``."""
        return cls(**(NAVIGATION_DEFAULTS | kw))

    def with_(self, **kw) -> "LinkParams":
        return replace(self, **kw)


def _wrap(angle: float) -> float:
    if -math.pi <= angle < math.pi:
        return angle
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class Datalink:
    """The channel: :meth:`step` once per communication step with the true state at
    the step's start; :attr:`message`, :attr:`time_of_validity` and :attr:`valid`
    after it are the output at the step's end."""

    def __init__(self, params: LinkParams | None = None) -> None:
        self.params = params if params is not None else LinkParams()
        p = self.params
        self._bias = (p.position_bias_north, p.position_bias_east, p.velocity_bias_north,
                      p.velocity_bias_east, p.heading_bias, p.airspeed_bias)
        self._sigma = (p.position_noise, p.position_noise, p.velocity_noise,
                       p.velocity_noise, p.heading_noise, p.airspeed_noise)
        if p.loss >= 1.0:
            self._p_exit = 0.0
        elif p.loss <= 0.0:
            self._p_exit = 1.0
        else:
            run = max(p.outage_mean * p.rate, 1.0 / (1.0 - p.loss))   # messages
            self._p_exit = 1.0 / run
        # stationary probability of the bad state is loss: p_enter / (p_enter + p_exit)
        self._p_enter = (1.0 if p.loss >= 1.0 else
                         p.loss * self._p_exit / (1.0 - p.loss))
        self.reset()

    def reset(self) -> None:
        seed = self.params.seed
        self._rng_loss = random.Random(f"datalink/{seed}/loss")
        self._rng_jitter = random.Random(f"datalink/{seed}/jitter")
        self._rng_noise = random.Random(f"datalink/{seed}/noise")
        self._next = 0                  # index of the next message due
        self._bad: bool | None = None   # loss-chain state; None before the first message
        self._error = [0.0] * 6         # current noise of each component
        self._last_sample: float | None = None
        self._pending: list = []        # heap of (arrival, time of validity, state)
        self.message: tuple | None = None
        self.time_of_validity = 0.0
        self.valid = False
        self.sent = 0
        self.lost = 0

    def outputs(self) -> dict:
        """The newest message (or :data:`PLACEHOLDER`), its time of validity and the
        valid flag (1.0 once a message has arrived, else 0.0), by output name."""
        out = dict(zip(STATE_FIELDS, self.message if self.valid else PLACEHOLDER))
        out["time_of_validity"] = self.time_of_validity
        out["valid"] = 1.0 if self.valid else 0.0
        return out

    # --- one step ------------------------------------------------------------------
    def step(self, t: float, h: float, state) -> None:
        """Advance from t to t + h; ``state`` is the true state at t, in
        :data:`STATE_FIELDS` order."""
        eps = TIME_TOLERANCE * max(1.0, abs(t))
        rate = self.params.rate
        if t + eps >= self._next / rate:
            self._sample(t, state)
            # the next message due after t (one per step at most)
            self._next = max(self._next + 1, math.floor((t + eps) * rate) + 1)
        end = t + h + TIME_TOLERANCE * max(1.0, abs(t + h))
        pending = self._pending
        while pending and pending[0][0] <= end:
            _, tov, values = heapq.heappop(pending)
            if not self.valid or tov > self.time_of_validity:
                self.message = tuple(values)
                self.time_of_validity = tov
                self.valid = True

    def _sample(self, t: float, state) -> None:
        p = self.params
        u = self._rng_loss.random()
        if self._bad is None:
            self._bad = u < p.loss
        elif self._bad:
            self._bad = u >= self._p_exit
        else:
            self._bad = u < self._p_enter
        delay = p.latency + p.jitter * self._rng_jitter.random()
        if p.correlation_time > 0.0 and self._last_sample is not None:
            a = math.exp(-(t - self._last_sample) / p.correlation_time)
        else:
            a = 0.0
        b = math.sqrt(1.0 - a * a)
        err = self._error
        for i, sigma in enumerate(self._sigma):
            w = self._rng_noise.gauss(0.0, 1.0)
            err[i] = a * err[i] + b * sigma * w
        self._last_sample = t
        n, e, vn, ve, psi, v, r = (float(x) for x in state)
        bias = self._bias
        values = (n + err[0] + bias[0], e + err[1] + bias[1], vn + err[2] + bias[2],
                  ve + err[3] + bias[3], _wrap(psi + err[4] + bias[4]),
                  max(v + err[5] + bias[5], AIRSPEED_FLOOR), r)
        if self._bad:
            self.lost += 1
        else:
            self.sent += 1
            heapq.heappush(self._pending, (t + delay, t, values))

    # --- state save/restore ----------------------------------------------------------
    def get_state(self) -> dict:
        """All internal state as plain JSON-able data (random generators included)."""
        def rng(r):
            version, internal, gauss_next = r.getstate()
            return [version, list(internal), gauss_next]
        return {"rng": [rng(self._rng_loss), rng(self._rng_jitter), rng(self._rng_noise)],
                "next": self._next, "bad": self._bad, "error": list(self._error),
                "last_sample": self._last_sample,
                "pending": [[a, tov, list(v)] for a, tov, v in self._pending],
                "message": None if self.message is None else list(self.message),
                "time_of_validity": self.time_of_validity, "valid": self.valid,
                "sent": self.sent, "lost": self.lost}

    def set_state(self, state: dict) -> None:
        """Restore a dict from :meth:`get_state`; ValueError (nothing changed) if it
        is not one."""
        try:
            generators = []
            for version, internal, gauss_next in state["rng"]:
                saved = (int(version), tuple(int(x) for x in internal),
                         None if gauss_next is None else float(gauss_next))
                random.Random().setstate(saved)     # raises if it is not a generator's
                generators.append(saved)
            if len(generators) != 3:
                raise ValueError("three generators expected")
            pending = [(float(a), float(tov), tuple(float(x) for x in v))
                       for a, tov, v in state["pending"]]
            if any(len(v) != len(STATE_FIELDS) for _, _, v in pending):
                raise ValueError("a pending message is not a state")
            heapq.heapify(pending)
            message = state["message"]
            message = None if message is None else tuple(float(x) for x in message)
            if message is not None and len(message) != len(STATE_FIELDS):
                raise ValueError("the message is not a state")
            error = [float(x) for x in state["error"]]
            if len(error) != 6:
                raise ValueError("six noise components expected")
            bad = state["bad"]
            if bad not in (None, True, False):
                raise ValueError(f"bad = {bad!r}")
            valid = state["valid"]
            if not isinstance(valid, bool) or (valid and message is None):
                raise ValueError(f"valid = {valid!r}")
            nxt = state["next"]
            if isinstance(nxt, bool) or not isinstance(nxt, int) or nxt < 0:
                raise ValueError(f"next = {nxt!r}")
            last = state["last_sample"]
            last = None if last is None else float(last)
            counts = (float(state["time_of_validity"]), int(state["sent"]),
                      int(state["lost"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not a datalink state: {exc}") from None
        self.restore((*generators, pending, message, error, bad, valid, nxt, last, *counts))

    def snapshot(self) -> tuple:
        """The state as an opaque value for :meth:`restore`: what :meth:`get_state`
        holds, without its conversions to lists (the FMU takes one before every step,
        to undo a rejected step)."""
        return (self._rng_loss.getstate(), self._rng_jitter.getstate(),
                self._rng_noise.getstate(), list(self._pending), self.message,
                list(self._error), self._bad, self.valid, self._next, self._last_sample,
                self.time_of_validity, self.sent, self.lost)

    def restore(self, snapshot: tuple) -> None:
        """Back to a :meth:`snapshot` of this object, or to a state :meth:`set_state`
        checked, exactly (the snapshot stays usable)."""
        (loss, jitter, noise, pending, self.message, error, self._bad, self.valid,
         self._next, self._last_sample, self.time_of_validity, self.sent, self.lost) = snapshot
        self._rng_loss.setstate(loss)
        self._rng_jitter.setstate(jitter)
        self._rng_noise.setstate(noise)
        self._pending = list(pending)
        self._error = list(error)
