"""The checks that tie the drilling sections together (each field was checked on loading)."""

from __future__ import annotations

from ..detection import gauged
from ..errors import ScenarioError

MAX_PATH_MM = 1000.0  # a metre of tissue: far beyond any bone, well within memory


def check(sc, origin: str) -> None:
    """Refuse drilling settings that cannot work together, with one line naming the fields."""
    f, layers = sc.feed, sc.layers
    if f.mode == "none":
        if layers:
            _refuse(origin, f'{len(layers)} [[layer]] tables with feed.mode = "none"',
                    'feed.mode = "robot" or "hand" (the layers are met by a feed)')  # fmt: skip
        if sc.stop.action != "none":
            _refuse(origin, f'stop.action = "{sc.stop.action}" with feed.mode = "none"',
                    'a feed (robot or hand) for a stop to act on')  # fmt: skip
        if sc.stop.at_depth_mm > 0:  # a review: ignored silently
            _refuse(origin, f'stop.at_depth_mm = {sc.stop.at_depth_mm:g} with feed.mode = '
                    '"none"', "a feed (robot or hand) to reach the depth")  # fmt: skip
        if sc.detector.signal == "thrust":
            _refuse(
                origin,
                'detector.signal = "thrust" with feed.mode = "none"',
                "a feed: the thrust comes from the bit in the layers",
            )
        if sc.detector.exit == "feed":
            _refuse(origin, 'detector.exit = "feed" with feed.mode = "none"',
                    'a hand\'s feed (the gauge reads its lunge), or "auto"')  # fmt: skip
        # no field is built with no feed (feed.tables), but the path is held to the same
        # bound: a file valid here stays valid once its feed is switched on
        _path(sc, origin)
        return
    if not layers:
        _refuse(
            origin,
            f'feed.mode = "{f.mode}" with no [[layer]] table',
            "at least one layer along the drill's axis",
        )
    _path(sc, origin)
    d = sc.drive  # a review: a bit held still or turned backwards stalled with clean metrics
    if d.mode == "speed" and d.speed_ref_rpm <= 0:
        _refuse(origin, f"drive.speed_ref_rpm = {d.speed_ref_rpm:g} with a feed",
                "a speed > 0 (a bit cuts turning forward)")  # fmt: skip
    if d.mode == "voltage" and d.v_open <= 0:
        _refuse(origin, f"drive.v_open = {d.v_open:g} with a feed",
                "a voltage > 0 (a bit cuts turning forward)")  # fmt: skip
    total = sum(layer.thickness_mm for layer in layers)
    if f.start_mm >= total:  # a review: accepted, and nothing crossed scored as missed
        _refuse(origin, f"feed.start_mm = {f.start_mm:g} with layers {total:g} mm deep in all",
                "a start before the last layer's end")  # fmt: skip
    if sc.stop.at_depth_mm > 0 and sc.stop.action == "none":
        _refuse(origin, f'stop.at_depth_mm = {sc.stop.at_depth_mm:g} with stop.action = "none"',
                'a stop.action ("brake" or "retract") for the depth gauge to act by')  # fmt: skip
    exponents = {layer.law().feed_exponent for layer in layers}
    if len(exponents) > 1:
        _refuse(
            origin,
            f"feed_exponent = {sorted(exponents)} across the layers",
            "one feed exponent for every material (the hand's feed is solved with it)",
        )
    if sc.tissue.t:
        _refuse(
            origin,
            f"tissue.t = {list(sc.tissue.t)} with a feed",
            "tissue.t = [] (the layers give the true transitions along the depth)",
        )
    if sc.stop.action == "retract" and f.mode != "robot":
        _refuse(
            origin,
            f'stop.action = "retract" with feed.mode = "{f.mode}"',
            '"brake" or "none" (only a robot retracts)',
        )
    s = sc.sensors
    if sc.detector.signal == "thrust" and s.thrust_hz <= 0:
        _refuse(
            origin,
            'detector.signal = "thrust" with sensors.thrust_hz = 0',
            "sensors.thrust_hz > 0 (a force sensor)",
        )
    control_hz = 1.0 / sc.control_dt
    for name, hz in (("thrust_hz", s.thrust_hz), ("depth_hz", s.depth_hz)):
        if hz > control_hz * (1 + 1e-9):
            _refuse(origin, f"sensors.{name} = {hz:g}",
                    f"at most the control rate, {control_hz:g} Hz")  # fmt: skip
    _gauge(sc, origin)


def _gauge(sc, origin: str) -> None:
    """The depth gauge's exit: a gauge to read, a hand's lunge to read, samples to average."""
    d, s = sc.detector, sc.sensors
    if d.exit == "feed" and d.kind != "cusum":
        _refuse(origin, f'detector.exit = "feed" with detector.kind = "{d.kind}"',
                'detector.kind = "cusum" (the gauge reads the cusum\'s last cortex)')  # fmt: skip
    if d.exit == "feed" and s.depth_hz <= 0:
        _refuse(origin, 'detector.exit = "feed" with sensors.depth_hz = 0',
                "sensors.depth_hz > 0 (a depth gauge)")  # fmt: skip
    if d.exit == "feed" and sc.feed.mode == "robot":
        _refuse(origin, 'detector.exit = "feed" with feed.mode = "robot"',
                '"torque" or "auto" (a robot\'s feed is its own: no lunge to read)')  # fmt: skip
    if gauged(sc) and d.lunge_window_s * s.depth_hz < 2:
        _refuse(origin, f"detector.lunge_window_s = {d.lunge_window_s:g} with sensors.depth_hz = "
                f"{s.depth_hz:g}",
                f"at least two of the gauge's samples, >= {2 / s.depth_hz:g} s")  # fmt: skip


def _path(sc, origin: str) -> None:
    """The path the bone's field spans, from the tip's start to the last layer's end (its
    margins, 50 mm and two tips' lengths, aside)."""
    from .layers import bounds

    depth_mm = 1e3 * bounds(sc.layers)[-1][1] if sc.layers else 0.0
    start_mm = sc.feed.start_mm
    path_mm = max(depth_mm, start_mm) - start_mm
    if path_mm > MAX_PATH_MM:
        _refuse(origin, f"a path of {path_mm:.4g} mm (from feed.start_mm = {start_mm:g} to the "
                f"layers' end at {depth_mm:.4g} mm)",
                f"at most {MAX_PATH_MM:g} mm (the bone's field is sampled every 20 um)",
                )  # fmt: skip


def _refuse(origin: str, what: str, allowed: str) -> None:
    raise ScenarioError(f"{origin}: {what} is not allowed; expected {allowed}")
