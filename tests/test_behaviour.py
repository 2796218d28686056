"""SPEC section 4 behaviours, driven through fmpy: steady start, any step size, state, threads, stall."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from fmpy import simulate_fmu

from exercise import accumulating, is_engine, operating_point, perturbed, ramp_inputs, speed_output
from spool.cosim import Instance, simulate
from spool.scenarios import max_torque_at
from spool.units import lbft_to_nm, rpm_to_rads

STEP = 0.01


def real_outputs(fmu):
    return fmu.names("output", ["Real"])


def assert_clean(trace):
    """Statuses hosts accept (SPEC section 4): no warning, no NaN or infinite output."""
    assert not trace.warnings, trace.warnings
    bad = [n for n in trace.names if not np.all(np.isfinite(trace[n]))]
    assert not bad, f"non-finite values in {bad}"


def test_the_hosts_tolerance_is_the_solvers(any_fmu):
    """fmi2SetupExperiment's tolerance replaces the FMU's own relative tolerance (1e-6 in every FMU)
    and scales its absolute ones: given as 1e-6 it changes nothing, bit for bit; a loose 1e-3 moves
    the speed (or the first output) through the ramp, by less than 1 % of its magnitude (the gas
    engine, falling fast at 65 % load, moves most: about 0.5 %)."""
    inputs = ramp_inputs(any_fmu)
    name = speed_output(any_fmu)
    runs = {tol: simulate(any_fmu, 3.0, 0.05, inputs=inputs, tolerance=tol) for tol in (None, 1e-6, 1e-3)}
    own, same, loose = (runs[t] for t in (None, 1e-6, 1e-3))
    for n in own.names:
        assert np.array_equal(own[n], same[n], equal_nan=True), f"{n} changed with the FMU's own tolerance"
    moved = float(np.max(np.abs(loose[name] - own[name])))
    assert 0.0 < moved < 1e-2 * float(np.max(np.abs(own[name]))), (name, moved)


def test_steady_start(any_fmu):
    """fmpy.simulate_fmu (what a user types first), inputs held at the operating point for 10 s:
    every Real output stays where initialization put it (1e-6 relative); one that counts a flow
    since the start (a volume pumped) keeps its rate instead."""
    result = simulate_fmu(str(any_fmu.path), start_values=operating_point(any_fmu), stop_time=10.0,
                          step_size=STEP, output_interval=STEP, output=real_outputs(any_fmu), validate=False)
    moved = []
    if "pump_speed" in result.dtype.names:
        # A pump whose pulsation is resolved is steady on its periodic orbit: compare the means
        # over the first and the last four crank revolutions. Sampling a five-pulse-per-revolution
        # signal every 10 ms leaves about 1e-3 of error in such a mean; a start off its orbit
        # drifts by far more.
        t = result["time"]
        period = 4 * 2 * np.pi / float(np.mean(result["pump_speed"]))
        first, last = t < t[0] + period, t > t[-1] - period
        for name in real_outputs(any_fmu):
            y = result[name]
            assert np.all(np.isfinite(y)), name
            a, b = float(np.mean(y[first])), float(np.mean(y[last]))
            scale = max(float(np.max(np.abs(y))), 1e-9)
            if abs(b - a) > 2e-3 * scale:
                moved.append(f"{name}: revolution mean {a!r} -> {b!r} ({abs(b - a) / scale:.2e} of its magnitude)")
    else:
        counting = accumulating(any_fmu)
        for name in real_outputs(any_fmu):
            y = result[name]
            assert np.all(np.isfinite(y)), name
            if name in counting:
                y = np.diff(y) / np.diff(result["time"])
            scale = max(abs(y[0]), 1e-9)
            drift = float(np.max(np.abs(y - y[0])))
            if drift > 1e-6 * scale:
                moved.append(f"{name}: {y[0]!r} -> max drift {drift:.3g} ({drift / scale:.2e} relative)")
    assert not moved, "outputs moved with held inputs:\n" + "\n".join(moved)
    speed = speed_output(any_fmu)
    if is_engine(any_fmu):
        assert result[speed][-1] == pytest.approx(operating_point(any_fmu)["speed_setpoint"], rel=1e-6)


def test_steady_start_brake_torque_balances_load(engine):
    with Instance(engine) as inst:
        inst.initialize(inputs=operating_point(engine))
        y = inst.get(["engine_speed", "brake_torque", "mechanical_power"])
    point = operating_point(engine)
    assert y["engine_speed"] == pytest.approx(point["speed_setpoint"], rel=1e-9)
    assert y["brake_torque"] == pytest.approx(point["load_torque"], rel=1e-6)
    assert y["mechanical_power"] == pytest.approx(y["brake_torque"] * y["engine_speed"], rel=1e-9)


def _run_held(fmu, steps: list[float]) -> list[float]:
    """Initialize at the operating point, change the inputs at t = 0+, hold them; speed after each step."""
    speed = speed_output(fmu)
    out = []
    with Instance(fmu) as inst:
        inst.initialize(inputs=operating_point(fmu))
        inst.set(perturbed(fmu))
        t = 0.0
        for h in steps:
            inst.do_step(t, h)
            t += h
            out.append(inst.get([speed])[speed])
        assert not inst.warnings, inst.warnings
    return out


def test_any_step_size(any_fmu):
    """One 10 s doStep against 10000 doSteps of 1 ms after a load change at t = 0+, inputs held.

    Both runs integrate the same ODE with the FMU's own error control; what may
    differ is only the integration error of two different step sequences. The
    comparison is made mid-transient (1 s, when the speed is still far from
    the setpoint) and at the end, with a tolerance of 1e-5 relative to the
    speed (about 2 mrad/s at 1800 rpm): far below anything the recovery
    metric or a plot resolves (the 1 % band is 1.9 rad/s), far above
    round-off, and what an integrator with a relative tolerance of about
    1e-6 delivers over a few hundred internal steps.
    """
    one_second = _run_held(any_fmu, [1.0])[0]
    ten_seconds = _run_held(any_fmu, [10.0])[0]
    fine = _run_held(any_fmu, [0.001] * 10000)
    start = operating_point(any_fmu).get("speed_setpoint")
    assert fine[999] == pytest.approx(one_second, rel=1e-5), (fine[999], one_second)
    assert fine[-1] == pytest.approx(ten_seconds, rel=1e-5), (fine[-1], ten_seconds)
    if is_engine(any_fmu):
        dip = start - min(fine)
        assert dip > 1e-3 * start, "the load change did not move the speed: the comparison would be empty"


def _ramp_run(fmu, t_end=4.0, t_state=None, inst=None, inputs=None):
    """Step the ramp exercise from the instance's time to t_end, recording every Real output."""
    inputs = inputs or ramp_inputs(fmu)
    names = real_outputs(fmu)
    rows = []
    t = 0.0 if t_state is None else t_state
    k = round(t / STEP)
    while k * STEP < t_end - 1e-12:
        t = k * STEP
        inst.set(inputs(t, None))
        inst.do_step(t, (k + 1) * STEP - t)
        y = inst.get(names)
        rows.append([y[n] for n in names])
        k += 1
    return np.array(rows)


def _state_runs(fmu, t1=1.0, t2=3.0):
    """The ramp exercise to t1, a state taken there, then t1 -> t2 run several ways."""
    runs = {}
    with Instance(fmu, "state") as inst:
        inst.initialize(inputs=operating_point(fmu))
        _ramp_run(fmu, t1, inst=inst)
        state = inst.get_state()
        blob = inst.serialize_state(state)
        runs["first"] = _ramp_run(fmu, t2, t_state=t1, inst=inst)
        inst.set_state(state)
        runs["set back"] = _ramp_run(fmu, t2, t_state=t1, inst=inst)
        inst.free_state(state)
        restored = inst.deserialize_state(blob)
        inst.set_state(restored)
        runs["deserialized"] = _ramp_run(fmu, t2, t_state=t1, inst=inst)
        inst.free_state(restored)
    with Instance(fmu, "fresh") as other:
        other.initialize(inputs=operating_point(fmu))
        s = other.deserialize_state(blob)
        other.set_state(s)
        other.free_state(s)
        runs["deserialized in a fresh instance"] = _ramp_run(fmu, t2, t_state=t1, inst=other)
    with Instance(fmu, "uninterrupted") as ref:
        ref.initialize(inputs=operating_point(fmu))
        runs["uninterrupted"] = _ramp_run(fmu, t2, inst=ref)[round(t1 / STEP):]
    assert runs["first"].shape == (round((t2 - t1) / STEP), len(real_outputs(fmu)))
    return runs


def test_state_restore_is_bit_exact(any_fmu):
    """Get the state at t1, run to t2, set it back, run to t2 again: identical outputs, bit for bit.
    The same through fmi2SerializeFMUstate / fmi2DeSerializeFMUstate, into the same and a fresh instance."""
    runs = _state_runs(any_fmu)
    first = runs.pop("first")
    runs.pop("uninterrupted")
    differ = [name for name, r in runs.items() if not np.array_equal(r, first)]
    assert not differ, f"not bit for bit the first run from the state: {differ}"


def test_taking_a_state_perturbs_the_run_only_within_solver_tolerance(any_fmu):
    """fmi2GetFMUstate restarts the FMU's BDF solver at that point (its history cannot be
    serialized, and the restored run must match the saved one bit for bit), so the run that took a
    state continues within the integrator's tolerance of the same run without it: never more than
    1e-3 of each output's magnitude over the run (the solvers run at rtol 1e-6)."""
    runs = _state_runs(any_fmu)
    first, straight = runs["first"], runs["uninterrupted"]
    scale = np.maximum(np.max(np.abs(straight), axis=0), 1e-9)
    rel = np.max(np.abs(first - straight), axis=0) / scale
    # The gas engine's unsaturated throttle demand is its governor's PID output: with
    # kp = 0.1 per rad/s it carries the speed's solver-level difference amplified tenfold.
    allowed = {"throttle_demand": 1e-2}
    worst = {n: f"{r:.2e}" for n, r in zip(real_outputs(any_fmu), rel) if r >= allowed.get(n, 1e-3)}
    assert not worst, f"fmi2GetFMUstate at t1 changed the rest of the run beyond solver tolerance: {worst}"


def _loads(fmu, n):
    a, b = operating_point(fmu), perturbed(fmu)
    return [{k: a[k] + (i / (n - 1)) * (b[k] - a[k]) for k in a} for i in range(n)]


def test_four_threads_agree_with_one_alone(any_fmu):
    """Four instances in four threads (separate FMU2Slave objects), each at its own operating point
    and ramp, give exactly what each gives alone: no shared state between instances."""
    n = 4
    points = _loads(any_fmu, n)

    def run(i, barrier=None):
        a = points[i]
        b = perturbed(any_fmu)

        def inputs(t, y):
            x = min(max((t - 0.5) / 1.8, 0.0), 1.0)
            return {k: a[k] + x * (b[k] - a[k]) for k in a}

        with Instance(any_fmu, f"thread{i}") as inst:
            inst.initialize(inputs=inputs(0.0, None))
            if barrier is not None:
                barrier.wait()
            return _ramp_run(any_fmu, 3.0, inst=inst, inputs=inputs)

    alone = [run(i) for i in range(n)]
    results: list = [None] * n
    errors: list = []
    barrier = threading.Barrier(n)

    def worker(i):
        try:
            results[i] = run(i, barrier)
        except Exception as e:  # surfaced below
            errors.append(f"thread {i}: {e}")
            barrier.abort()

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert not errors, errors
    for i in range(n):
        assert np.array_equal(results[i], alone[i]), f"thread {i} differs from the same run alone"
    assert not np.array_equal(alone[0], alone[-1]), "the four runs should differ from one another"


def test_stall_is_detected_and_the_fmu_keeps_answering(engine):
    """A load far above what the engine can give: speed falls below stall_speed, `stalled` latches,
    and every doStep still returns fmi2OK with finite outputs (SPEC section 4, physics not scripts)."""
    speed = rpm_to_rads(1800)
    if engine.has("torque_limit_max") and engine.has("max_torque"):
        limit = engine.start("torque_limit_max") * engine.start("max_torque")
    else:
        limit = max_torque_at(engine, speed)
    start_load = lbft_to_nm(700)
    overload = 2.0 * limit

    def inputs(t, y):
        return {"speed_setpoint": speed, "load_torque": start_load if t < 1.0 else overload}

    trace = simulate(engine, 20.0, STEP, inputs=inputs, parameters={})
    assert_clean(trace)
    assert trace["stalled"][-1] == 1.0, f"no stall; min speed {trace['engine_speed'].min():.1f} rad/s"
    first = int(np.argmax(trace["stalled"] > 0.5))
    assert np.all(trace["stalled"][first:] == 1.0), "stalled must latch"
    assert trace["stalled"][: round(1.0 / STEP)].max() == 0.0
    if engine.has("stall_speed"):
        assert trace["engine_speed"][first] < engine.start("stall_speed"), "stalled above stall_speed"
    assert math.isfinite(trace["engine_speed"][-1]) and trace["engine_speed"][-1] >= 0.0


def test_ramp_has_clean_statuses(any_fmu):
    """A normal ramp: every call fmi2OK (mosaik and OMSimulator reject fmi2Warning), no warning logged."""
    trace = simulate(any_fmu, 6.0, STEP, inputs=ramp_inputs(any_fmu))
    assert_clean(trace)
    errors = [str(m) for m in trace.log if m.status >= 1]
    assert not errors, errors
