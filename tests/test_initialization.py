"""Initialization mode as a loop-solving host uses it (OMSimulator): outputs read between
fmi2EnterInitializationMode and fmi2ExitInitializationMode are the steady start at what is set
so far, the exit starts from the same solution, and ModelStructure/InitialUnknowns says honestly
what each start value depends on."""

from __future__ import annotations

import math

import pytest
from fmpy import read_model_description

from exercise import operating_point, perturbed
from spool.cosim import FmuError, Instance

REL = 1e-9


def _outputs(inst: Instance) -> dict:
    return {k: float(v) for k, v in inst.outputs().items()}


def _assert_same(a: dict, b: dict, rel: float, what: str):
    for name in a:
        assert b[name] == pytest.approx(a[name], rel=rel, abs=1e-12), f"{what}: {name} {a[name]!r} vs {b[name]!r}"


def test_outputs_in_initialization_mode_are_those_after_exit(any_fmu):
    inst = Instance(any_fmu, "init").enter()
    try:
        inst.set(operating_point(any_fmu))
        first = _outputs(inst)
        inst.set(perturbed(any_fmu))  # a later set: the next read solves again
        during = _outputs(inst)
        inst.exit_initialization_mode()
        after = _outputs(inst)
    finally:
        inst.free()
    _assert_same(during, after, REL, "read in initialization mode against after the exit")
    assert any(during[n] != first[n] for n in first), "the second set changed no output"
    # the first read is the start a host gets by setting the same inputs before entering
    with Instance(any_fmu, "classic").initialize(inputs=operating_point(any_fmu)) as classic:
        _assert_same(first, _outputs(classic), REL, "first read against a start from the same inputs")


def _perturbation(v):
    """Another admissible value of the known `v` (fmpy ScalarVariable)."""
    if v.type == "Boolean":
        return not (v.start in (True, "true", 1))
    lo = float(v.min) if v.min is not None else -math.inf
    hi = float(v.max) if v.max is not None else math.inf
    x = float(v.start)
    if v.type == "Integer":
        return int(x + 1 if x + 1 <= hi else x - 1)
    for candidate in (x * 1.1, x * 0.9, x + 0.1 * (hi - lo) if math.isfinite(hi - lo) else x + 1.0):
        if candidate != x and lo <= candidate <= hi:
            return candidate
    return None


def test_declared_initial_dependencies_are_the_only_ones(any_fmu):
    """An output whose InitialUnknowns entry lists fewer than all knowns must keep its start value
    when any other known changes (a host would otherwise break a loop that is there)."""
    md = read_model_description(str(any_fmu.path))
    knowns = [v for v in md.modelVariables if v.causality in ("input", "parameter")]
    narrow = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns
              if len(u.dependencies) < len(knowns)}
    if not narrow:
        pytest.skip(f"{any_fmu.model_identifier} declares every start value to depend on every known")
    point = operating_point(any_fmu)

    def start(extra: dict) -> dict:
        with Instance(any_fmu, "deps").enter(inputs={**point, **extra}) as inst:
            return {k: float(v) for k, v in inst.get(list(narrow)).items()}

    base = start({})
    tried = 0
    for v in knowns:
        value = _perturbation(v)
        if value is None or v.name in point and v.causality == "input" and value == point[v.name]:
            continue
        try:
            got = start({v.name: value})
        except FmuError:
            continue  # no steady start there: nothing to compare
        tried += 1
        for out, deps in narrow.items():
            if v.name not in deps:
                assert got[out] == pytest.approx(base[out], rel=1e-7, abs=1e-9), \
                    f"{out} moved with {v.name} = {value!r} but does not declare it"
    assert tried >= len(knowns) // 2, f"only {tried} of {len(knowns)} knowns could be perturbed"
