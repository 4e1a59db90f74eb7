"""The work a call would do, estimated before it starts, and the limits above which it is refused.

A run that cannot finish (a billion seeds, a simulated time of 30 years, a sweep grid of 10^13 cases)
or cannot fit (a billion FIR taps) is refused before anything large is allocated, with its estimate:

    seeds=1000000000 (1e+10 runs of 40000 samples): about 1.2e+04 years and 1.4 GiB, above the limit
    of 10 min and 1 GiB; pass allow_large=True to run it anyway

Every function that can be asked for such work takes ``allow_large=False`` (the command line:
``--allow-large``); with it the estimate is not checked. The estimate is time = units of work x cost
per unit (+ a cost per run), memory = units x bytes per unit; the cost constants below were measured
on the project's reference machine (2 cores, shared; benchmarks/NOTES.md gives the commands and the
numbers) and are rounded up, so the estimate errs towards "larger". A machine twice as fast halves
the true time, not the limit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from avc.errors import WorkLimitError

#: the longest run accepted without ``allow_large`` [s]: a run a user waits for at the terminal
LIMIT_S = 600.0
#: the largest peak memory accepted without ``allow_large`` [bytes]: a guest's share of a notebook or
#: test process (avc.memory's budget, 4 GiB by default, stays the ceiling the process must fit in)
LIMIT_BYTES = float(2 ** 30)

# ---- the fused FxLMS loop (avc.engine), per sample, the open-loop reference pass included
#: fixed cost of a sample (drive, guards, records): 0.68 us measured on a one-block plant
LOOP_S_PER_SAMPLE = 0.8e-6
#: per plant block and per input or error output it carries: 11.9 ns measured per block (2 inputs,
#: 1 error output) between 1 and 100 blocks, 5.2 ns between 100 and 1000
LOOP_S_PER_BLOCK_CHANNEL = 4e-9
#: per weight and (actuator, error) path (filtered reference, update): 12 ns measured per FIR tap
LOOP_S_PER_WEIGHT_PATH = 12e-9
#: set-up and metrics of one run (bound, reference pass, levels): 60 ms measured per noise-sweep run
LOOP_S_PER_RUN = 0.06
#: records per sample (excitation, noise, error, command, displacement): ~160 B measured on c4
LOOP_BYTES_PER_SAMPLE = 256.0
#: arrays per weight and path (weights, filtered references, model FIR, impulse responses)
LOOP_BYTES_PER_WEIGHT_PATH = 64.0
#: per line and steady-tail sample: the metrics' complex exponentials (two arrays of complex128)
LOOP_BYTES_PER_LINE_TAIL = 32.0

# ---- the absorber's RK4 integrator (plant.absorber), per step
#: 0.25-0.42 us measured per step over the four cases of `avc absorber simulate` (fig5 the slowest)
ABSORBER_S_PER_STEP = 0.45e-6
#: state saved every 100 steps (~140 B a saved point measured on fig5)
ABSORBER_BYTES_PER_STEP = 1.5

# ---- the frequency study (avc.studies.frequency), per frequency point of every concept
#: 0.10 ms measured per point without figures, 0.33 ms with the figures of --out (200002 points)
FREQUENCY_S_PER_POINT = 0.35e-3
#: the 75-DOF receptances of every concept: ~6 kB a point (avc.studies.frequency.BYTES_PER_POINT)
FREQUENCY_BYTES_PER_POINT = 6144.0

# ---- a sweep (avc.sweep), per case besides the case's own work
#: the rotor loop's blocks in a sweep's fxlms case (75 kept modes of the FE rotor, with room)
ROTOR_BLOCKS = 100
#: a frequency case 13 ms, an absorber case 52 ms measured (run_case, warm)
SWEEP_S_FREQUENCY_CASE = 0.015
SWEEP_S_ABSORBER_CASE = 0.06
#: the case, its id, its journal line and its result row
SWEEP_BYTES_PER_CASE = 4096.0


@dataclass(frozen=True)
class WorkEstimate:
    """The estimated cost of a call: ``seconds`` of wall time, ``bytes`` of peak memory; ``inputs`` the
    (API parameter, value) pairs that set the size, ``detail`` the count it comes from."""

    seconds: float
    bytes: float
    inputs: tuple = ()
    detail: str = ""

    @property
    def too_large(self) -> bool:
        return not (self.seconds <= LIMIT_S and self.bytes <= LIMIT_BYTES)

    def summary(self) -> str:
        """``"about 3 h and 40 GiB, above the limits of 10 min of run time and 1 GiB of memory"`` (the part
        after the inputs; only the limits exceeded)."""
        over = ([f"{format_seconds(LIMIT_S)} of run time"] if not self.seconds <= LIMIT_S else []) \
            + ([f"{format_bytes(LIMIT_BYTES)} of memory"] if not self.bytes <= LIMIT_BYTES else [])
        tail = f", above the limit{'s' if len(over) > 1 else ''} of {' and '.join(over)}" if over else ""
        return f"about {format_seconds(self.seconds)} and {format_bytes(self.bytes)}{tail}"

    def message(self, names=None, allow: str = "allow_large=True") -> str:
        """The refusal, one line; ``names`` maps an API parameter to the name shown (the CLI's flags)."""
        names = names or {}
        shown = ", ".join(f"{names[p]} {_value(v)}" if p in names else f"{p}={_value(v)}" for p, v in self.inputs)
        detail = f" ({self.detail})" if self.detail else ""
        return f"{shown}{detail}: {self.summary()}; pass {allow} to run it anyway"


def check(estimate: WorkEstimate, allow_large: bool = False) -> WorkEstimate:
    """``estimate`` if it is within the limits or ``allow_large`` is true; else WorkLimitError (its
    ``estimate`` attribute the WorkEstimate)."""
    if not isinstance(allow_large, bool):
        from avc.errors import InputTypeError

        raise InputTypeError(f"allow_large: expected True or False, got {allow_large!r}", parameter="allow_large")
    if estimate.too_large and not allow_large:
        exc = WorkLimitError(estimate.message(), parameter="allow_large")
        exc.estimate = estimate
        raise exc
    return estimate


# ---------------------------------------------------------------------- estimators
def closed_loop(n_samples, n_blocks, n_channels, n_weights, n_paths, n_lines=0, n_runs=1,
                weight_history_every=0, n_actuators=1, inputs=(), detail=None,
                extra_bytes_per_sample: float = 0.0) -> WorkEstimate:
    """``n_runs`` FxLMS runs of ``n_samples`` each on a plant of ``n_blocks`` blocks carrying
    ``n_channels`` inputs and error outputs, with ``n_weights`` weights per actuator (FIR: taps;
    narrowband: 2 x lines) on ``n_paths`` (actuator, error) paths, ``n_lines`` lines in the metrics;
    ``weight_history_every`` > 0 records all weights that often (the library's weight_history);
    ``extra_bytes_per_sample``: what else the run keeps per sample (a broadband run's filtered
    references and full open-loop records)."""
    n, runs = float(n_samples), float(n_runs)
    per_sample = (LOOP_S_PER_SAMPLE + LOOP_S_PER_BLOCK_CHANNEL * float(n_blocks) * float(n_channels)
                  + LOOP_S_PER_WEIGHT_PATH * float(n_weights) * float(n_paths))
    seconds = runs * (n * per_sample + LOOP_S_PER_RUN)
    hist = n / weight_history_every * float(n_actuators) * float(n_weights) * 8.0 if weight_history_every else 0.0
    mem = (n * LOOP_BYTES_PER_SAMPLE + LOOP_BYTES_PER_WEIGHT_PATH * float(n_weights) * float(n_paths)
           + LOOP_BYTES_PER_LINE_TAIL * float(n_lines) * 0.2 * n + hist + n * float(extra_bytes_per_sample))
    if detail is None:
        detail = f"{_count(runs)} runs of {_count(n)} samples" if runs != 1 else f"{_count(n)} samples"
    return WorkEstimate(seconds, mem, tuple(inputs), detail)


def absorber_steps(n_steps, inputs=()) -> WorkEstimate:
    """``n_steps`` RK4 steps of the absorber's integrator (all runs together)."""
    n = float(n_steps)
    return WorkEstimate(n * ABSORBER_S_PER_STEP, n * ABSORBER_BYTES_PER_STEP, tuple(inputs), f"{_count(n)} RK4 steps")


def frequency_points(n_points, inputs=()) -> WorkEstimate:
    """A frequency study of ``n_points`` points (every concept at each)."""
    n = float(n_points)
    return WorkEstimate(n * FREQUENCY_S_PER_POINT, n * FREQUENCY_BYTES_PER_POINT, tuple(inputs),
                        f"{_count(n)} frequency points")


def sweep_cases(n_cases, seconds_per_case, workers=1, inputs=()) -> WorkEstimate:
    """A sweep of ``n_cases`` cases of ``seconds_per_case`` each on ``workers`` processes."""
    n = float(n_cases)
    return WorkEstimate(n * float(seconds_per_case) / max(int(workers), 1), n * SWEEP_BYTES_PER_CASE, tuple(inputs),
                        f"{_count(n)} cases on {max(int(workers), 1)} worker(s)")


# ---------------------------------------------------------------------- formatting
def format_seconds(s: float) -> str:
    """``"40 s"``, ``"10 min"``, ``"3.2 h"``, ``"4.1 days"``, ``"1.2e+04 years"``."""
    s = float(s)
    for unit, size in (("years", 365.25 * 86400.0), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if s >= size:
            return f"{_num(s / size)} {unit}"
    return f"{_num(s)} s"


def format_bytes(b: float) -> str:
    """``"512 B"``, ``"1.5 MiB"``, ``"40 GiB"``, ``"7.5e+03 TiB"``."""
    b = float(b)
    for unit, size in (("TiB", 2.0 ** 40), ("GiB", 2.0 ** 30), ("MiB", 2.0 ** 20), ("kiB", 2.0 ** 10)):
        if b >= size:
            return f"{_num(b / size)} {unit}"
    return f"{_num(b)} B"


def _num(x: float) -> str:
    if x < 10:
        return f"{x:.2g}"
    return f"{x:.0f}" if x < 1e4 else f"{x:.2g}".replace("e+0", "e+")


def _count(x: float) -> str:
    return f"{int(x)}" if x < 1e6 and x == int(x) else f"{x:.3g}"


def _value(v) -> str:
    if isinstance(v, float) and math.isfinite(v) and v == int(v) and abs(v) < 1e15:
        return f"{v:g}"
    return str(v)
