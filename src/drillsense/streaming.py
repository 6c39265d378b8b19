"""The observer and the detector outside the simulation: sample by sample, as a real-time
loop calls them, or over a recorded log in one compiled pass.

Both use the kernel's own compiled steps (:func:`.observers.dispatch.observe`,
:func:`.detection.watch`) with the scenario's motor, observer and detector, packed the way the
kernel packs them. What they read is what a drive measures: the phase currents (i_c from
i_a + i_b + i_c = 0 when not given) and the rotor angle theta_m; the electrical torque is eq
14 on the currents with the shapes of the measured electrical angle, (P/2) theta_m + offset.
Where the detector needs a sensor beside the motor, they read it too: the axial force
sensor's thrust (N) for ``detector.signal = "thrust"``, the depth gauge's reading (m) where
the gauge reads the exit (:func:`.detection.gauged`).

>>> obs = StreamingObserver(load_scenario("femur-human-robot"))       # doctest: +SKIP
>>> T_hat, B_hat, event = obs.update(t, i_a, i_b, theta_m)            # doctest: +SKIP
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from . import detection, drive
from .errors import DrillsenseError, ScenarioError
from .logformat import hall_by_code, radians_per_count
from .motor import electrical_torque, emf_shapes
from .observers import dispatch, estimates
from .observers.registry import pack as pack_observer
from .observers.shift import angle_shift
from .observers.stability import check_resolved, check_stable
from .scenario import Scenario


class SampleError(DrillsenseError):
    """A sample the observer cannot take (NaN, Inf); the state is left as it was."""


@njit(cache=True, inline="always")
def _sample(op, os, dp, ds, k_e, pp, offset, theta_ref, h, t, i_a, i_b, i_c, theta_m, thrust,
            depth, ev, n_ev):  # fmt: skip
    """One sample: T_e (eq 14), the observer, the detector's watch as the kernel runs it (on
    the force sensor's ``thrust`` and the gauge's ``depth`` where it reads them).
    Returns (T_e, T_hat, B_hat, omega, n_ev, code)."""
    fa, fb, fc = emf_shapes(pp * theta_m + offset)
    T_e = electrical_torque(k_e, fa, fb, fc, i_a, i_b, i_c)
    # the observers are the same for any angle's origin: they start at theta_ref
    t_hat, b_hat = dispatch.observe(op, os, T_e, theta_m - theta_ref, h)
    n_ev, code = detection.watch(dp, ds, t, t_hat, b_hat, thrust, depth, ev, n_ev)
    return T_e, t_hat, b_hat, os[estimates.S_OMEGA_F], n_ev, code


# both without numba's reference counting, as the kernel and the offline detector: with it,
# the state arrays handed to the inlined observer and detector were counted in and out at
# every sample
@njit(cache=True, _nrt=False)
def _one(op, os, dp, ds, k_e, pp, offset, theta_ref, h, t, i_a, i_b, i_c, theta_m, thrust,
         depth, ev):  # fmt: skip
    _, t_hat, b_hat, _, _, code = _sample(op, os, dp, ds, k_e, pp, offset, theta_ref, h, t,
                                          i_a, i_b, i_c, theta_m, thrust, depth, ev, 0)  # fmt: skip
    return t_hat, b_hat, code


@njit(cache=True, _nrt=False)
def _run(op, os, dp, ds, k_e, pp, offset, theta_ref, h, t, i_a, i_b, i_c, theta_m, thrust, depth,
         out, ev):  # fmt: skip
    """Every sample of a log; out[k] = (T_e, T_hat, B_hat, omega), ev rows (t, code, value).
    Returns the number of events (counted beyond ev's room too)."""
    n_ev = 0
    for k in range(len(t)):
        T_e, t_hat, b_hat, w, n_ev, _ = _sample(op, os, dp, ds, k_e, pp, offset, theta_ref, h,
                                                t[k], i_a[k], i_b[k], i_c[k], theta_m[k],
                                                thrust[k], depth[k], ev, n_ev)  # fmt: skip
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = T_e, t_hat, b_hat, w
    return n_ev


def _num(x) -> str:
    """A number as a person writes it (numpy's scalars print as np.float64(...))."""
    try:
        return repr(float(x))
    except (TypeError, ValueError):
        return repr(x)


_UNREAD = (math.nan, math.nan)
"""The sensors' readings (thrust, depth) handed to the compiled sample where none is read."""

_NEEDED = {
    "thrust": 'N, the force sensor\'s reading: detector.signal = "thrust"',
    "depth": "m, the depth gauge's reading: the gauge reads the last cortex's exit",
}


_ANGLE_OR_NONE = (None, "theta_m")
# built once: hall_table() rebuilt on every sample had a hall update take 19.2 us, 5.5 without
_SECTOR_BY_CODE = hall_by_code()
TWO_PI = 2.0 * math.pi


def _check_settings(**given: float | None) -> None:
    """Refuse a setting that is no finite number, or a sample period not above 0 (a review:
    omega0 = nan gave NaN estimates and no event in silence, h = 0 a ZeroDivisionError)."""
    for name, v in given.items():
        if v is None:
            continue
        ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
        if not ok or not math.isfinite(v) or (name == "h" and v <= 0.0):
            what = "a sample period in s above 0" if name == "h" else "a finite number"
            raise ScenarioError(f"StreamingObserver: {name} = {v!r}; allowed: {what}, or None "
                                "(the scenario's)")  # fmt: skip


class StreamingObserver:
    """The scenario's observer and detector, one sample at a time, in constant time and memory.

    Parameters
    ----------
    scenario : Scenario
        Its motor (k_e, P), observer, detector and control period ``drive.control_hz``.
    offset : float or None
        Electrical angle (rad) added to (P/2) theta_m: the encoder's zero against the model's
        electrical zero (default: the scenario's ``log.offset_deg``, as ``export-c`` bakes it
        in; 0 for drillsense's own logs; ``log.estimate_offset`` is ``observe``'s alone).
    omega0 : float or None
        The speed (rad/s) the loop starts from (default: the scenario's start).
    theta0 : float or None
        The rotor angle (rad) the loop starts from (default: the first sample's, so that an
        encoder's zero anywhere is no jump; a review found the C and this class reading a
        first angle of 2.5 rad as a turn in one sample, and the breakthrough missed). The
        angle is unwrapped sample to sample by whole turns: an angle within a turn, or a
        counter wrapping at a whole number of turns, is read as the rotor turned (less than
        half a turn a sample; a counter of another period: unwrap its counts first).
    h : float or None
        The sample period (s); default the scenario's control period. Another period is
        checked as the scenario's is (stable, resolved) before the observer is built at it.

    Attributes
    ----------
    needs : tuple of str
        The sensors beside the motor the detector reads, which ``update`` and ``run`` then
        need: ``"thrust"`` (N, ``detector.signal = "thrust"``), ``"depth"`` (m, the depth
        gauge, where it reads the exit).
    """

    def __init__(self, scenario: Scenario, offset: float | None = None,
                 omega0: float | None = None, theta0: float | None = None,
                 h: float | None = None) -> None:  # fmt: skip
        sc = scenario
        _check_settings(offset=offset, omega0=omega0, theta0=theta0, h=h)
        if omega0 is None:
            omega0 = drive.initial_speed(sc.drive, sc.motor.k_e, sc.sim.start)
        if h is None:
            h = sc.control_dt
        else:
            check_stable(sc, h, f"{sc.name} at {1 / h:g} Hz")
            check_resolved(sc, h, f"{sc.name} at {1 / h:g} Hz")
        self.scenario, self.h = sc, h
        self._op, self._os = np.zeros(dispatch.P_SIZE), np.zeros(dispatch.S_SIZE)
        pack_observer(sc, self._op, self._os, self.h, omega0)
        self._omega0 = omega0
        self._dp, self._ds = np.zeros(detection.P_SIZE), np.zeros(detection.S_SIZE)
        detection.pack(self._dp, sc.detector, self.h, sc.feed.mode == "hand",
                       sc.sensors.depth_hz > 0)  # fmt: skip
        if detection.gauged(sc) and sc.detector.lunge_window_s < 2.0 * self.h:
            raise ScenarioError(
                f"{sc.name}: detector.lunge_window_s = {sc.detector.lunge_window_s:g} s is "
                f"shorter than two samples at {1 / self.h:g} Hz; allowed: >= {2 * self.h:g} s"
            )
        self.needs = detection.sensors_read(sc)
        detection.init_state(self._ds)
        if offset is None:
            offset = math.radians(sc.log.offset_deg)
        self._motor = (sc.motor.k_e, float(sc.motor.pole_pairs), float(offset), math.nan)
        self._unwrap: tuple[float, float] | None = None  # the last angle: as given, unwrapped
        if theta0 is not None:
            self._start_at(float(theta0))
        self._hall = {"count": None, "edges": []}  # the hall tracker: sector count, edge times
        self._ev = np.zeros((1, 3))  # the one event a sample can give, as the kernel writes it
        self._shift: np.ndarray | None = None  # the state's change a radian makes (bridge)
        self._t_last = -math.inf  # the last sample's time: time must go forward
        self._position: str | None = None  # theta_m, counts or hall: one source a stream

    def _start_at(self, theta0: float, mid_run: bool = False) -> None:
        """The angle the observer's state starts from. A log that starts mid-run (or a
        bridge before any sample): the speed filter's previous angle one period back, so its
        first speed is omega0 (drillsense's own runs start at 0 and keep the kernel's start)."""
        self._motor = (*self._motor[:3], theta0)
        if theta0 != 0.0 or mid_run:
            self._os[estimates.S_THETA_PREV] = -self._omega0 * self.h

    def _unwrapped(self, theta: float) -> float:
        """The angle carried on from the last sample's by the nearer way round: the angle as
        given plus the turns its wraps took away (exactly the angle where it never wraps)."""
        if self._unwrap is None:
            if math.isnan(self._motor[3]):
                self._start_at(theta)
            self._unwrap = (theta, 0.0)
            return theta
        raw, turns = self._unwrap
        step = theta - raw
        if -math.pi < step < math.pi:  # no wrap (a turn's step is never this small)
            self._unwrap = (theta, turns)
            return theta + turns
        turns -= TWO_PI * round(step / TWO_PI)
        self._unwrap = (theta, turns)
        return theta + turns

    def _angle(self, t: float | None, theta_m: float | None, counts: float | None,
               hall: tuple | None) -> tuple[float | None, str | None]:  # fmt: skip
        """The rotor angle of a sample given as ``theta_m``, an encoder's ``counts`` or the
        ``hall`` states, and which of them (None, None where none is given); one source for
        the whole stream. ``t`` None: the first sample after a gap (its hall edge untimed)."""
        given = [name for name, x in (("theta_m", theta_m), ("counts", counts), ("hall", hall))
                 if x is not None]  # fmt: skip
        if len(given) > 1:  # a review: counts were taken and theta_m dropped, silently
            raise SampleError(f"sample at t = {_num(t)}: the position given as "
                              f"{' and '.join(given)}; allowed: one of them (the state is "
                              "unchanged)")  # fmt: skip
        source = given[0] if given else None
        if source is not None and self._position not in (None, source):
            raise SampleError(f"sample at t = {_num(t)}: the position given as {source}, "
                              f"earlier samples as {self._position}; allowed: one source a "
                              "stream (a new StreamingObserver for another)")  # fmt: skip
        if counts is not None:
            if self.scenario.log.counts_per_rev <= 0:
                raise SampleError("counts need log.counts_per_rev > 0 in the scenario")
            return counts * radians_per_count(self.scenario.log), source
        if hall is not None:
            return self._hall_angle(t, hall), source
        return theta_m, source

    def _hall_angle(self, t: float | None, hall: tuple) -> float:
        """The rotor angle from one sample of hall states, causally (see update); ``t`` None
        after a gap: the sector's own angle, an edge crossed in the gap giving no speed."""
        a, b, c = (int(x) for x in hall)  # each 0 or 1 (_check_hall)
        sector = _SECTOR_BY_CODE[(a << 2) | (b << 1) | c]
        if sector < 0:
            raise SampleError(f"hall states {hall} at t = {_num(t)} are no sector")
        st, pp = self._hall, self.scenario.motor.pole_pairs
        width = math.pi / 3.0 / pp
        if st["count"] is None:
            st["count"], st["sector"] = sector, sector
        move = ((sector - st["sector"] + 3) % 6) - 3
        if move:
            st["count"] += move
            st["sector"] = sector
            st["edges"] = (st["edges"] + [(t, move)])[-2:]
        base = st["count"] * width
        if t is None:
            st["edges"] = []
        if len(st["edges"]) < 2:
            return base
        (t0, _), (t1, m1) = st["edges"]
        rate = math.copysign(width / (t1 - t0), m1)
        top = width if rate < 0 else 0.0
        return base + top + max(-width, min(width, rate * (t - t1)))

    def update(self, t: float, i_a: float, i_b: float, theta_m: float | None = None,
               i_c: float | None = None, *, counts: float | None = None,
               hall: tuple | None = None, thrust: float | None = None,
               depth: float | None = None) -> tuple[float, float, dict | None]:  # fmt: skip
        """One control sample: returns (T_hat, B_hat, event or None). i_c defaults to
        -(i_a + i_b). The position is ``theta_m`` (rad), or an encoder's ``counts``
        (``log.counts_per_rev`` per turn, counting down where ``log.angle_scale`` < 0), or
        ``hall`` = (a, b, c), interpolated from the last two edges as
        :func:`.io.recorded.hall_angle` does. ``thrust`` (N, the force sensor's reading)
        and ``depth`` (m, the depth gauge's) are needed where the detector reads them
        (``needs``) and refused elsewhere. A non-finite sample, a time not after the
        last sample's, or a position given another way than before (one source a stream)
        raises :class:`SampleError` and changes nothing."""
        if i_c is None:
            i_c = -(i_a + i_b)
        # every reading checked before the hall tracker takes its edge: a refused sample
        # changes nothing
        if thrust is None and depth is None and not self.needs:
            # the motor's readings alone, the common case, taken short: the sensors' checks
            # cost more than the compiled sample (1.3 of 3 us, December 2026)
            given, sensed, read = {}, _UNREAD, ()
        else:
            given = self._given("update", thrust=thrust, depth=depth)
            sensed = [math.nan if x is None else float(x) for x in given.values()]
            read = [x for name, x in zip(given, sensed, strict=True) if name in self.needs]
        finite = math.isfinite(t) and math.isfinite(i_a) and math.isfinite(i_b) \
            and math.isfinite(i_c)  # fmt: skip
        if hall is not None:
            _check_hall(t, hall)
        if not (finite and all(map(math.isfinite, read))):
            extra = "".join(f", {name} = {_num(given[name])}" for name in self.needs)
            raise SampleError(
                f"sample at t = {_num(t)}: i_a = {_num(i_a)}, i_b = {_num(i_b)}, i_c = "
                f"{_num(i_c)}{extra}; expected finite numbers (the state is unchanged)"
            )
        if not t > self._t_last:
            raise SampleError(f"sample at t = {_num(t)} after one at t = {_num(self._t_last)}; "
                              "expected time going forward (the state is unchanged)")  # fmt: skip
        if theta_m is not None and counts is None and hall is None \
                and self._position in _ANGLE_OR_NONE:  # fmt: skip
            source = "theta_m"  # the common case, taken short (0.3 us of 2.6, December 2026)
        else:
            theta_m, source = self._angle(t, theta_m, counts, hall)
        if theta_m is None:
            raise SampleError("update needs theta_m, counts or hall")
        if not math.isfinite(theta_m):  # theta_m or counts: the hall tracker is untouched
            raise SampleError(
                f"sample at t = {_num(t)}: theta_m = {_num(theta_m)}; expected a finite number "
                "(the state is unchanged)"
            )
        self._t_last, self._position = t, source
        theta_m = self._unwrapped(theta_m)
        t_hat, b_hat, code = _one(self._op, self._os, self._dp, self._ds, *self._motor, self.h,
                                  t, i_a, i_b, i_c, theta_m, *sensed, self._ev)  # fmt: skip
        event = detection.events_from_array(self._ev)[0] if code else None
        return t_hat, b_hat, event

    def bridge(self, gap_s: float, theta_m: float | None = None, *,
               counts: float | None = None, hall: tuple | None = None) -> None:  # fmt: skip
        """Carry the observer over ``gap_s`` seconds without samples (the time missing: the
        step across the gap less one sample period) to the position of the first sample after
        it (``theta_m``, ``counts`` or ``hall``, as :meth:`update` takes it). Its state is
        shifted by the angle the rotor turned beyond what its speed foretold (the observers do
        not change under a common shift of the angle: :func:`.observers.shift.angle_shift`),
        so its estimate and its speed go on where they were, as if the gap had not been; the
        detector keeps its layer, its clock standing still over the gap, and the depth gauge's
        window starts again (:func:`.detection.after_gap`). A hall tracker starts its edges
        again. Right where the drilling itself went on in the gap at about the same speed;
        after a stop or another hole, start a new observer instead."""
        if hall is not None:
            _check_hall(None, hall)
        if not math.isfinite(gap_s):  # before the hall tracker takes its edge
            raise SampleError(f"bridge: gap_s = {gap_s!r}; expected a finite number")
        theta_m, source = self._angle(None, theta_m, counts, hall)
        if theta_m is None or not math.isfinite(theta_m):
            raise SampleError(
                f"bridge: gap_s = {gap_s!r}, theta_m = {theta_m!r}; expected finite numbers"
            )
        # a bridge before any sample sets the stream's source too (a session's note: hall
        # states bridged, then angles taken as if nothing had been given)
        self._position = self._position or source
        if self._shift is None:
            self._shift = angle_shift(self._op, self.h)
        if math.isnan(self._motor[3]):  # a bridge before any sample: the angle starts here
            self._start_at(theta_m, mid_run=True)
        # the angle after a gap is taken as given (a turn or more may have passed unseen)
        self._unwrap = (theta_m, 0.0)
        os = self._os
        foretold = os[estimates.S_THETA_PREV] + os[estimates.S_OMEGA_F] * self.h
        os += ((theta_m - self._motor[3]) - foretold) * self._shift
        detection.after_gap(self._ds, max(0.0, gap_s))

    def _unwrapped_run(self, theta: np.ndarray) -> np.ndarray:
        """A run's angles carried on from the last sample's, as :meth:`_unwrapped` does."""
        self._unwrapped(float(theta[0]))
        # np.unwrap only where a step reaches half a turn (it changes nothing else): it was a
        # quarter of the compiled run's time over a log (0.010 of 0.046 us a sample)
        wraps = len(theta) > 1 and float(np.max(np.abs(np.diff(theta)))) > math.pi
        out = (np.unwrap(theta) if wraps else theta) + self._unwrap[1]
        self._unwrap = (float(theta[-1]), float(out[-1] - theta[-1]))
        return out

    @property
    def omega(self) -> float:
        """The speed (rad/s) the observer's friction estimate last filtered."""
        return float(self._os[estimates.S_OMEGA_F])

    @property
    def done(self) -> bool:
        """Whether the detector has read its breakthrough (it watches for nothing more)."""
        return bool(self._ds[detection.S_DONE])

    def _given(self, caller: str, **readings) -> dict:
        """The sensors' readings (``thrust``, ``depth``, in that order) the detector reads, the
        others None: one it reads and was not given is refused, and so is one it does not
        read (a caller who believes the detector reads it)."""
        for name in self.needs:
            if readings[name] is None:
                raise SampleError(f"{self.scenario.name}: {caller} needs {name} ({_NEEDED[name]})")
        for name, x in readings.items():
            if x is not None and name not in self.needs:
                reads = ", ".join(self.needs) or "none beside the motor"
                raise SampleError(
                    f"{self.scenario.name}: {caller} was given {name}, which its detector does "
                    f"not read (it reads {reads}); allowed: leave it out, or a scenario that "
                    f"reads it ({_NEEDED[name]})"
                )
        return {name: x if name in self.needs else None for name, x in readings.items()}

    def run(self, t: ArrayLike, i_a: ArrayLike, i_b: ArrayLike, theta_m: ArrayLike,
            i_c: ArrayLike | None = None, max_events: int = 256, *,
            thrust: ArrayLike | None = None, depth: ArrayLike | None = None
            ) -> tuple[dict[str, np.ndarray], list[dict], int]:  # fmt: skip
        """Every sample of a log at once (compiled): returns ``(columns, events, n_events)``,
        columns a dict of T_e, T_hat, B_hat, omega arrays. ``thrust`` and ``depth``: the
        sensors' readings at the same samples (finite: a sensor slower than the log holds its
        last reading), where the detector reads them (``needs``)."""
        # 1-d arrays (a scalar is one sample), each as long as t before anything reads them:
        # the compiled loop reads every one at every sample (a review: a short i_a was read
        # past its end, and one of length 1 broadcast into i_c)
        t, i_a, i_b, theta_m = (np.atleast_1d(np.ascontiguousarray(a, float))
                                for a in (t, i_a, i_b, theta_m))  # fmt: skip
        i_c = None if i_c is None else np.atleast_1d(np.ascontiguousarray(i_c, float))
        given = self._given("run", thrust=thrust, depth=depth)
        if self._position not in (None, "theta_m"):
            raise SampleError(f"run: the position given as theta_m, earlier samples as "
                              f"{self._position}; allowed: one source a stream")  # fmt: skip
        sensed = [np.full(len(t), math.nan) if x is None
                  else np.atleast_1d(np.ascontiguousarray(x, float))
                  for x in given.values()]  # fmt: skip
        for name, x in zip(("t", "i_a", "i_b", "theta_m", "i_c", "thrust", "depth"),
                           (t, i_a, i_b, theta_m, i_c, *sensed), strict=True):  # fmt: skip
            if x is not None and x.ndim != 1:
                raise SampleError(f"run: {name} has shape {x.shape}; expected one value a "
                                  "sample (a 1-d array)")  # fmt: skip
            if x is not None and len(x) != len(t):
                raise SampleError(f"run: {name} has {len(x)} samples against {len(t)} of t")
        if i_c is None:
            i_c = -(i_a + i_b)
        for name, x in (("t", t), ("i_a", i_a), ("i_b", i_b), ("i_c", i_c),
                        ("theta_m", theta_m)):  # fmt: skip
            bad = ~np.isfinite(x)  # as update refuses them (a review: NaN ran on, T_hat NaN)
            if bad.any():
                k = int(np.argmax(bad))
                raise SampleError(f"run: {name} = {float(x[k])!r} at sample {k}; expected "
                                  "finite numbers (the state is unchanged)")  # fmt: skip
        forward = np.diff(t, prepend=self._t_last) > 0
        if len(t) and not forward.all():
            k = int(np.argmin(forward))
            before = self._t_last if k == 0 else t[k - 1]
            raise SampleError(f"run: t = {_num(t[k])} at sample {k} after t = {_num(before)}; "
                              "expected time going forward")  # fmt: skip
        for name, x in zip(given, sensed, strict=True):
            bad = ~np.isfinite(x)
            if name in self.needs and bad.any():
                k = int(np.argmax(bad))
                raise SampleError(
                    f"run: {name} = {float(x[k])!r} at sample {k}; expected finite readings "
                    "(hold a sensor's last reading between its samples)"
                )
        if len(t):
            theta_m = self._unwrapped_run(theta_m)
        out = np.empty((len(t), 4))
        ev = np.zeros((max_events, 3))
        n = _run(self._op, self._os, self._dp, self._ds, *self._motor, self.h, t, i_a, i_b,
                 i_c, theta_m, *sensed, out, ev)  # fmt: skip
        if len(t):
            self._t_last = float(t[-1])
            self._position = "theta_m"
        cols = {"T_e": out[:, 0], "T_hat": out[:, 1], "B_hat": out[:, 2], "omega": out[:, 3]}
        return cols, detection.events_from_array(ev[: min(n, max_events)]), n


def _check_hall(t: float | None, hall: tuple) -> None:
    """Three hall states, each 0 or 1 (True or False), as the log reader takes them (a review:
    a NaN was refused naming the currents, and 0.6 was read as 1)."""
    when = "after a gap" if t is None else f"at t = {_num(t)}"
    try:
        items = list(hall)
    except TypeError:
        items = []
    # numbers or booleans, not text ('1' read as 1 failed later in numpy: a review)
    if len(items) != 3 or not all(isinstance(x, bool | int | float | np.number) for x in items):
        raise SampleError(f"hall states {hall!r} {when}: expected three, (a, b, c), each 0 or 1 "
                          "(the state is unchanged)")  # fmt: skip
    for name, x in zip("abc", map(float, items), strict=True):
        if x not in (0.0, 1.0):
            raise SampleError(f"hall_{name} = {x!r} {when}: expected 0 or 1 (the state is "
                              "unchanged)")  # fmt: skip
