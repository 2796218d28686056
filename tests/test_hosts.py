"""The same ramp in fmpy (spool's master) and in libcosim (libcosimpy 0.0.6) gives the same trace.

libcosim counts time in integer nanoseconds and converts to seconds for the
FMU; spool's master builds its communication points the same way
(`spool.cosim.TimeGrid`), so both hosts hand the FMU the same doubles and a
deterministic FMU must answer with the same outputs. The tolerance is 1e-9
relative (plus 1e-12 absolute for outputs that sit at zero): tight enough
that only a difference in what the host passes could explain a failure.

libcosimpy's API, read from its source: `CosimExecution.from_step_size(ns)`,
`CosimLocalSlave(fmu_path, instance_name)` added with `add_local_slave`,
`real_initial_value` for the values at initialization, an override
`CosimManipulator` for inputs set before each step (a value set before
`step()` is the one used during that step), and a last-value
`CosimObserver` to read outputs after each step.
"""

from __future__ import annotations

import numpy as np

from exercise import operating_point, ramp_inputs
from spool.cosim import TimeGrid, simulate

STEP = 0.01
STOP = 5.0


def _initial(execution, fmu, index, vr, name, value):
    type_name = fmu.variables[name].type
    if type_name == "Integer":
        return execution.integer_initial_value(index, vr, int(value))
    if type_name == "Boolean":
        return execution.boolean_initial_value(index, vr, bool(value))
    return execution.real_initial_value(index, vr, float(value))


def libcosim_run(fmu, inputs, stop: float, step: float, parameters=None):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    grid = TimeGrid.from_seconds(0.0, stop, step)
    execution = CosimExecution.from_step_size(grid.step_ns)
    slave = CosimLocalSlave(fmu_path=str(fmu.path), instance_name="engine")
    index = execution.add_local_slave(slave)
    assert index >= 0, "libcosim could not load the FMU"
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    manipulator = CosimManipulator.create_override()
    assert execution.add_manipulator(manipulator)

    by_name = {v.name.decode(): v for v in execution.slave_variables(index)}
    for name, value in {**(parameters or {}), **inputs(0.0, None)}.items():
        assert _initial(execution, fmu, index, by_name[name].reference, name, value), name
    real_out = fmu.names("output", ["Real"])
    bool_out = fmu.names("output", ["Boolean"])
    real_vr = [by_name[n].reference for n in real_out]
    bool_vr = [by_name[n].reference for n in bool_out]

    rows = []
    for k in range(grid.steps):
        u = inputs(grid.time(k), None)
        for type_name, setter, conv in (("Real", manipulator.slave_real_values, float),
                                        ("Integer", manipulator.slave_integer_values, int),
                                        ("Boolean", manipulator.slave_boolean_values, bool)):
            names = [n for n in u if fmu.variables[n].type == type_name]
            if names:
                assert setter(index, [by_name[n].reference for n in names], [conv(u[n]) for n in names])
        assert execution.step(1), f"libcosim step {k} failed: {execution.status()}"
        status = execution.status()
        assert status.current_time == (k + 1) * grid.step_ns
        reals = observer.last_real_values(index, real_vr)
        bools = observer.last_boolean_values(index, bool_vr) if bool_vr else []
        rows.append(list(reals) + [float(b) for b in bools])
    del execution, slave
    return real_out + bool_out, np.array(rows)


def test_fmpy_and_libcosim_give_the_same_trace(any_fmu):
    inputs = ramp_inputs(any_fmu)
    trace = simulate(any_fmu, STOP, STEP, inputs=inputs)
    names, cosim = libcosim_run(any_fmu, inputs, STOP, STEP)
    ours = np.column_stack([trace[n] for n in names])[1:]  # row 0 is t = 0, libcosim reports after each step
    assert ours.shape == cosim.shape
    moved = ours[-1] - ours[0]
    assert np.any(np.abs(moved) > 0), "the ramp changed nothing: the comparison would be empty"
    mismatch = []
    for j, name in enumerate(names):
        if not np.allclose(cosim[:, j], ours[:, j], rtol=1e-9, atol=1e-12):
            k = int(np.argmax(np.abs(cosim[:, j] - ours[:, j])))
            mismatch.append(f"{name} at t={trace.time[k + 1]:.2f}: fmpy {ours[k, j]!r}, libcosim {cosim[k, j]!r}")
    assert not mismatch, "\n".join(mismatch)


def test_libcosim_runs_several_instances_in_one_process(any_fmu):
    """libcosim re-parses the XML per instance and runs them on worker threads: two slaves of the same
    FMU in one execution, same inputs, same outputs."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    execution = CosimExecution.from_step_size(10_000_000)
    slaves = [CosimLocalSlave(fmu_path=str(any_fmu.path), instance_name=f"e{i}") for i in range(2)]
    idx = [execution.add_local_slave(s) for s in slaves]
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    point = operating_point(any_fmu)
    for i in idx:
        by_name = {v.name.decode(): v.reference for v in execution.slave_variables(i)}
        for name, value in point.items():
            assert _initial(execution, any_fmu, i, by_name[name], name, value)
    assert execution.step(100)
    vr = [any_fmu.variables[n].vr for n in any_fmu.names("output", ["Real"])]
    a, b = (observer.last_real_values(i, vr) for i in idx)
    assert list(a) == list(b)
    assert np.all(np.isfinite(a))
