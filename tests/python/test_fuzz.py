"""Seeded fuzzing of the Python boundary (hypothesis): whatever arrays, numbers and keys a user
hands to ``System.from_arrays``, ``Simulation``, ``Simulation.run``, the observable functions
and the protocols, the answer is a result or a ``SpherocylError`` (a ``ValueError`` or
``RuntimeError``) or a ``TypeError``, that names what it refuses; never a crash, a panic, a bare
``OverflowError``, or a NaN taken silently. ``SPHEROCYL_FUZZ_CASES`` sets the number of cases
(CI runs the default; more from ``benches/fuzz.sh``)."""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, seed, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import spherocyl

CASES = int(os.environ.get("SPHEROCYL_FUZZ_CASES", "100"))
FUZZ = settings(max_examples=CASES, deadline=None, derandomize=True,
                suppress_health_check=list(HealthCheck), database=None)
ALLOWED = (spherocyl.SpherocylError, TypeError)

#: Numbers and not-numbers a parameter may be given.
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.sampled_from([0, -1, 1, 2, 0.5, 1e-300, 1e300, 2**64, -(2**64), 2**200, True, False, None, "3", "x",
                     1j, [1.0], np.float32(0.25), np.int64(-3), np.uint64(7), np.float64("nan")]),
)
DTYPES = st.sampled_from(["f8", "f4", "i8", "u1", "b1", "c16", "M8[s]", "m8[s]", "U3"])


def _named(e: BaseException, *names: str) -> None:
    """The message names one of `names`: in backticks (an argument, `name`), as the last part
    of a dotted key (`table.name`), or, for a TypeError, in pyo3's quotes ('name')."""
    text = str(e)
    assert text, f"an empty message: {e!r}"
    marks = [f"`{n}`" for n in names] + [f".{n}`" for n in names] + [f"'{n}'" for n in names]
    marks += [f"`{n}=" for n in names] + [f".{n}=" for n in names]
    if isinstance(e, spherocyl.SpherocylError):
        assert any(m in text for m in marks), f"{text!r} names none of {names}"


def _array(data, shape):
    dtype = data.draw(DTYPES)
    a = data.draw(hnp.arrays(dtype, shape))
    how = data.draw(st.sampled_from(["array", "list", "masked"]))
    if how == "list":
        return a.tolist()
    if how == "masked" and a.size:
        return np.ma.masked_array(a, mask=data.draw(hnp.arrays("b1", a.shape)))
    return a


@FUZZ
@given(data=st.data())
def test_arrays_are_built_or_refused_by_name(data):
    n = data.draw(st.integers(0, 5))
    cols = {"positions": 3, "quaternions": 4, "diameters": None, "lengths": None}
    args = {}
    for name, c in cols.items():
        shape = data.draw(st.sampled_from([(n, c) if c else (n,), (n + 1, c) if c else (n + 1,), (n,), (n, 2)]))
        args[name] = _array(data, shape)
    box = tuple(data.draw(NUMBERS) for _ in range(3)) if data.draw(st.booleans()) else (10.0, 10.0, 10.0)
    offset = data.draw(NUMBERS) if data.draw(st.booleans()) else 0.0
    try:
        s = spherocyl.System.from_arrays(args["positions"], args["quaternions"], args["diameters"],
                                         args["lengths"], box=box, offset=offset)
    except ALLOWED as e:
        _named(e, *args, "box", "offset", "mass")
        return
    assert s.n == n and np.all(np.isfinite(s.positions)) and np.isfinite(s.phi)


def _system():
    pos = [[2.0, 2.0, 2.0], [4.5, 2.0, 2.0], [2.0, 5.0, 7.0], [7.0, 7.0, 3.0]]
    q = [[1.0, 0.0, 0.0, 0.0]] * 4
    return spherocyl.System.from_arrays(pos, q, [1.0, 1.4, 1.0, 1.4], [1.0, 1.4, 1.0, 1.4], box=(10.0,) * 3)


SIM_KEYS = ["mu", "shear_rate", "dt", "restitution", "k_n", "kt_over_kn", "c_t", "mass", "skin", "row_capacity"]


@FUZZ
@given(data=st.data())
def test_simulation_parameters_and_run_arguments_are_refused_by_name(data):
    keys = data.draw(st.lists(st.sampled_from(SIM_KEYS), max_size=3, unique=True))
    kwargs = {k: data.draw(NUMBERS) for k in keys}
    try:
        sim = spherocyl.Simulation(_system(), **kwargs)
    except ALLOWED as e:
        _named(e, *keys)
        return
    run = {}
    for k in data.draw(st.lists(st.sampled_from(["steps", "strain", "sample_every"]), max_size=3, unique=True)):
        run[k] = data.draw(st.one_of(NUMBERS, st.integers(-3, 40), st.floats(-0.01, 0.002)))
    p = sim.params
    # Keep what would run short: at most 200 steps.
    steps = run.get("steps")
    if isinstance(steps, (int, np.integer)) and not isinstance(steps, bool) and 0 < steps:
        assume(steps <= 200)
    strain = run.get("strain")
    try:
        g = float(strain) if strain is not None and not isinstance(strain, str) else math.nan
    except (TypeError, ValueError, OverflowError):
        g = math.nan
    if math.isfinite(g) and g > 0 and p["shear_rate"] != 0:
        assume(g / (abs(p["shear_rate"]) * p["dt"]) <= 200)
    try:
        out = sim.run(progress=False, **run)
    except ALLOWED as e:
        if "numerical instability" in str(e):
            return
        _named(e, "steps", "strain", "sample_every", "shear_rate")
        return
    assert set(out) >= {"step", "strain", "shear_stress", "fabric_tensor"}


@FUZZ
@given(data=st.data())
def test_observable_functions_refuse_what_they_cannot_read(data):
    n = data.draw(st.integers(0, 4))
    shape = data.draw(st.sampled_from([(n, 3), (n,), (n, 2), (n, 3, 1)]))
    u = _array(data, shape)
    for f in (spherocyl.nematic_tensor, spherocyl.s2, spherocyl.beta_xy, spherocyl.local_alignment):
        try:
            out = f(u)
        except ALLOWED as e:
            _named(e, "u")
            continue
        values = out[0] if isinstance(out, tuple) else out
        assert np.all(np.isfinite(values)), f"{f.__name__} gave {out} for {u!r}"


PROTOCOL_KEYS = ["n", "ar", "phi", "seed", "mu", "rate", "strain", "transient", "pressure", "phi_min",
                 "phi_max", "phi_step", "threads", "shear__sample_interval", "dynamics__dt",
                 "system__compression_rate", "output__max_steps", "output__checkpoint_interval", "nonsense"]


@FUZZ
@given(data=st.data())
@pytest.mark.parametrize("protocol", ["shear", "pressure-shear", "compress"])
def test_protocol_keys_are_planned_or_refused_by_name(protocol, data):
    keys = data.draw(st.lists(st.sampled_from(PROTOCOL_KEYS), min_size=1, max_size=3, unique=True))
    kwargs = {k: data.draw(NUMBERS) for k in keys}
    try:
        plan = spherocyl.plan(protocol, **kwargs)
    except ALLOWED as e:
        from spherocyl.runs import SHORTCUTS

        names = [SHORTCUTS[k][1] if k in SHORTCUTS else k.split("__")[-1] for k in keys]
        # Keys that decide a plan together: the box (n, and the shape), the steps (the rate).
        names += ["n", "shear_rate", "compression_rate", "max_relax_steps", "nonsense"]
        _named(e, *names)
        return
    assert all(math.isfinite(v) and v >= 0 for v in plan.values()), plan


def test_the_boundary_refuses_these_by_name():
    # The cases of the issue, each by name.
    with pytest.raises(spherocyl.InvalidParameterError, match="steps"):
        spherocyl.Simulation(_system()).run(steps=-1)
    with pytest.raises(spherocyl.InvalidParameterError, match="steps"):
        spherocyl.Simulation(_system()).run(steps=2**64)
    with pytest.raises(spherocyl.InvalidParameterError, match="sample_every"):
        spherocyl.Simulation(_system()).run(steps=5, sample_every=-1)
    with pytest.raises(spherocyl.InvalidParameterError, match="row_capacity"):
        spherocyl.Simulation(_system(), row_capacity=-1)
    with pytest.raises(spherocyl.InvalidParameterError, match="`n`"):
        spherocyl.System.random(n=-1)
    with pytest.raises(spherocyl.InvalidParameterError, match="seed"):
        spherocyl.System.random(n=10, seed=-1)
    with pytest.raises(spherocyl.InvalidParameterError, match="strain"):
        spherocyl.Simulation(_system()).run(strain=1e-12)
    s = _system()
    with pytest.raises(spherocyl.InvalidParameterError, match="positions.*complex"):
        spherocyl.System.from_arrays(s.positions + 1j, s.quaternions, s.diameters, s.lengths, box=s.box)
    with pytest.raises(spherocyl.InvalidParameterError, match="diameters.*datetime"):
        spherocyl.System.from_arrays(s.positions, s.quaternions, np.array([1, 1, 1, 1], "M8[s]"), s.lengths,
                                     box=s.box)
    with pytest.raises(spherocyl.InvalidParameterError, match="positions.*masked"):
        spherocyl.System.from_arrays(np.ma.masked_array(s.positions, mask=np.eye(4, 3, dtype=bool)),
                                     s.quaternions, s.diameters, s.lengths, box=s.box)
    with pytest.raises(spherocyl.InvalidParameterError, match="no axis"):
        spherocyl.s2(np.zeros((0, 3)))
    with pytest.raises(spherocyl.InvalidParameterError, match="box"):
        spherocyl.System.from_arrays(s.positions, s.quaternions, s.diameters, s.lengths, box=(1e300,) * 3)
    # A system that would not fit in memory is refused before anything is allocated.
    with pytest.raises(spherocyl.InvalidParameterError, match="`n`.*memory"):
        spherocyl.System.random(n=4_000_000_000)
