"""The scenario's observer and detector as C, called as a drive's control interrupt calls it.

``drillsense export-c`` writes the observer and the detector as C99; this builds them into a
small program that reads one sample a line (as a control interrupt would get them: time,
the three phase currents, the rotor angle and, where the detector reads one, the sensor's
last reading), calls ``ds_step`` on each and prints every event. It feeds the program a
simulated drilling at the control rate and sets its events beside the simulation's own:

    python examples/c_firmware_loop.py                          # femur-human-force: thrust
    python examples/c_firmware_loop.py femur-human-hand --set sensors.depth_hz=1000   # gauge
    python examples/c_firmware_loop.py femur-sheep-robot        # the torque alone

On a drive, the body of ``main``'s loop is the interrupt's: ``ds_init`` once, then
``ds_step`` every control period, and a stop on ``event == 3``.

The motor's sensors are made ideal here (no current noise, ADC or encoder steps): the log
holds the true currents and angle, which the simulation's own observer read through those
sensors, so only then does the program see what it saw, and the events agree to the sample.
With them (``--set sensors.current_noise_std=0.005``), the C, fed the true signals, differs
from the simulation by the noise's effect: a fraction of a millisecond on these drillings.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from drillsense import load_scenario, simulate
from drillsense.export_c import export_c
from drillsense.simulation import at_their_samples
from drillsense.streaming import StreamingObserver

IDEAL = ("sensors.current_noise_std=0", "sensors.current_adc_bits=0", "sensors.encoder_counts=0")
KINDS = {1: "enter_cortical", 2: "enter_cancellous", 3: "breakthrough"}
SENSED = {"thrust": "thrust_sensor", "depth": "depth_gauge"}  # the step's reading: its column

MAIN = r"""#include <stdio.h>
#include "drillsense_observer.h"

/* one sample a line: t, i_a, i_b, i_c, theta_m[, the sensor's reading]; prints the events */
int main(void) {
    ds_observer obs;
    double t, i_a, i_b, i_c, theta, x = 0.0;
    ds_real t_hat, b_hat;
    int event, fields = %(fields)d;
    ds_init(&obs);
    while (scanf("%%lf %%lf %%lf %%lf %%lf", &t, &i_a, &i_b, &i_c, &theta) == 5) {
        if (fields == 6 && scanf("%%lf", &x) != 1) return 2;
        event = ds_step(&obs, t, i_a, i_b, i_c, theta%(reading)s, &t_hat, &b_hat);
        if (event == DS_BAD_SAMPLE) return 3;
        if (event) printf("%%d %%.9f\n", event, t);
    }
    return 0;
}
"""


def main(scenario: str = "femur-human-force", sets: tuple[str, ...] = (),
         folder: Path | None = None) -> dict:  # fmt: skip
    """Simulate, export, build, feed; returns the simulation's and the C's events."""
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        raise SystemExit("no C compiler (cc, gcc, clang) found")
    sets = (*IDEAL, *sets)
    base = load_scenario(scenario, list(sets))
    # logged at the control rate: every sample the drive's detector took
    sc = load_scenario(scenario, [*sets, f"sim.log_dt={base.control_dt!r}"])
    res = simulate(sc)
    needs = StreamingObserver(sc).needs
    if len(needs) > 1:
        raise SystemExit("this example feeds one sensor; the scenario's detector reads two")
    out = Path(folder or tempfile.mkdtemp(prefix="drillsense-c-"))
    export_c(sc, out)
    (out / "main.c").write_text(MAIN % {"fields": 5 + len(needs),
                                        "reading": ", x" if needs else ""})  # fmt: skip
    program = out / "firmware"
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", str(out / "main.c"),
                    str(out / "drillsense_observer.c"), "-o", str(program), "-lm"],
                   check=True)  # fmt: skip
    # row k of the log is written before the sample at its time: the sample's inputs are the
    # row's own (t, currents, angle), its estimate the next row's; a sensor's reading moved
    # onto the row of the sample that took it (as a drive logs it)
    columns = [res[name] for name in ("t", "i_a", "i_b", "i_c", "theta_m")]
    columns += [at_their_samples(sc, SENSED[n], res[SENSED[n]]) for n in needs]
    lines = np.column_stack(columns)[:-1]
    text = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in lines) + "\n"
    run = subprocess.run([str(program)], input=text, capture_output=True, text=True, check=True)
    c_events = [(KINDS[int(code)], round(float(t), 9))
                for code, t in (line.split() for line in run.stdout.splitlines())]  # fmt: skip
    kernel = [(e["kind"], round(e["t"], 9)) for e in res.events]
    name = " ".join([scenario, *sets[len(IDEAL) :]])
    reads = ", ".join(needs) or "the torque estimate"
    print(f"{name} (the motor's sensors ideal unless set): the detector reads {reads}; "
          f"{len(lines)} samples fed")  # fmt: skip
    print("| event | simulation (s) | C on the drive (s) |")
    print("|---|---|---|")
    for k in range(max(len(kernel), len(c_events))):
        a = kernel[k] if k < len(kernel) else ("-", "-")
        b = c_events[k] if k < len(c_events) else ("-", "-")
        print(f"| {a[0] if a[0] != '-' else b[0]} | {a[1]} | {b[1]} |")
    print("the same events" if kernel == c_events else "the events differ")
    return {"kernel": kernel, "c": c_events, "folder": out}


if __name__ == "__main__":
    args = sys.argv[1:]
    name = args[0] if args and not args[0].startswith("--") else "femur-human-force"
    extra = tuple(v for k, v in zip(args, args[1:], strict=False) if k == "--set")
    main(name, extra)
