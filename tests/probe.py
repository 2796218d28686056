"""Feed an FMU one kind of bad input, in a process of its own, and report what it did.

    python probe.py CASE FMU_PATH [ARG]

prints one JSON object on stdout: {"results": [{"target": ..., "ok": ...,
"function": ..., "status": ..., "messages": [...]}, ...]}. The tests run this
as a subprocess because the point is that the FMU must not crash the host: a
segfault or an abort here shows up as the subprocess's exit code instead of
taking pytest down. Progress goes to stderr, so a crash says which target it
was on.
"""

from __future__ import annotations

import json
import math
import random
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from exercise import is_engine, operating_point  # noqa: E402
from spool.cosim import Fmu, FmuError, Instance  # noqa: E402

STEP = 0.01


def progress(text: str):
    print(text, file=sys.stderr, flush=True)


def outcome(target, inst: Instance | None, mark: int, error: FmuError | None, **extra) -> dict:
    messages = [m.message for m in inst.log[mark:]] if inst is not None else []
    if error is not None:
        messages = [m.message for m in error.messages] or messages
    return {"target": target, "ok": error is None, "function": error.function if error else None,
            "status": error.status if error else None, "messages": messages, **extra}


def initialized(fmu: Fmu, **kwargs) -> Instance:
    inst = Instance(fmu, "probe", **kwargs)
    inst.initialize(inputs=operating_point(fmu))
    return inst


def attempt(target, inst: Instance, action) -> dict:
    mark = len(inst.log)
    try:
        action()
    except FmuError as e:
        return outcome(target, inst, mark, e)
    return outcome(target, inst, mark, None)


# -- cases -------------------------------------------------------------------

def case_nonfinite_inputs(fmu: Fmu, arg):
    results = []
    for name in fmu.names("input", ["Real"]):
        for value in (math.nan, math.inf, -math.inf):
            progress(f"{name} = {value}")
            inst = initialized(fmu)
            results.append(attempt(f"{name}={value}", inst, lambda: inst.set({name: value})))
            results[-1]["step_after"] = attempt("step", inst, lambda: inst.do_step(0.0, STEP))["ok"]
            inst.free()
    return results


def _outside(v) -> list[float]:
    values = []
    if v.max is not None:
        values.append(v.max + max(abs(v.max), 1.0))
    if v.min is not None:
        values.append(v.min - max(abs(v.min), 1.0))
    return values


def case_parameters_out_of_range(fmu: Fmu, arg):
    """Each Real parameter with a min or max, set beyond it before initialization."""
    results = []
    for name in fmu.names("parameter", ["Real"]):
        v = fmu.variables[name]
        for value in _outside(v):
            progress(f"{name} = {value}")
            inst = Instance(fmu, "probe")
            inst.instantiate()
            inst.setup_experiment(0.0)
            results.append(attempt(f"{name}={value}", inst, lambda: inst.set({name: value})))
            results[-1].update(min=v.min, max=v.max)
            inst.free()
    return results


def case_inputs_out_of_range(fmu: Fmu, arg):
    """Each Real input with a min or max, set beyond it after initialization."""
    results = []
    for name in fmu.names("input", ["Real"]):
        v = fmu.variables[name]
        for value in _outside(v):
            progress(f"{name} = {value}")
            inst = initialized(fmu)
            results.append(attempt(f"{name}={value}", inst, lambda: inst.set({name: value})))
            results[-1].update(min=v.min, max=v.max)
            inst.free()
    return results


def _valid_other_value(v):
    x = v.start
    if v.type == "Boolean":
        return not x
    if v.type in ("Integer", "Enumeration"):
        cand = [c for c in (x + 1, x - 1) if (v.min is None or c >= v.min) and (v.max is None or c <= v.max)]
        return cand[0] if cand else x
    y = x * 1.01 if x else 0.01
    if v.max is not None and y > v.max or v.min is not None and y < v.min:
        y = x * 0.99 if x else (v.min + v.max) / 2
    return y


def case_fixed_after_init(fmu: Fmu, arg):
    """Each fixed parameter set (to another valid value) in step mode: must be refused."""
    results = []
    for name, v in fmu.variables.items():
        if v.causality != "parameter" or v.variability != "fixed" or v.type == "String":
            continue
        progress(name)
        inst = initialized(fmu)
        value = _valid_other_value(v)
        results.append(attempt(name, inst, lambda: inst.set({name: value})))
        inst.free()
    return results


def case_tunable_after_init(fmu: Fmu, arg):
    """Each tunable parameter set in step mode: must be accepted (the contrast to the fixed ones)."""
    results = []
    for name, v in fmu.variables.items():
        if v.causality != "parameter" or v.variability != "tunable" or v.type == "String":
            continue
        inst = initialized(fmu)
        value = _valid_other_value(v)
        results.append(attempt(name, inst, lambda: (inst.set({name: value}), inst.do_step(0.0, STEP))))
        inst.free()
    return results


def case_call_sequence(fmu: Fmu, arg):
    results = []
    progress("doStep before initialization")
    inst = Instance(fmu, "probe").instantiate()
    inst.setup_experiment(0.0)
    results.append(attempt("doStep-before-init", inst, lambda: inst.do_step(0.0, STEP)))
    inst.free()

    progress("doStep in initialization mode")
    inst = Instance(fmu, "probe").instantiate()
    inst.setup_experiment(0.0)
    inst.set(operating_point(fmu))
    inst.enter_initialization_mode()
    results.append(attempt("doStep-in-init-mode", inst, lambda: inst.do_step(0.0, STEP)))
    inst.free()

    progress("exitInitializationMode twice")
    inst = initialized(fmu)
    results.append(attempt("exitInitializationMode-twice", inst, inst.exit_initialization_mode))
    inst.free()

    progress("doStep after terminate")
    inst = initialized(fmu)
    inst.terminate()
    results.append(attempt("doStep-after-terminate", inst, lambda: inst.do_step(0.0, STEP)))
    inst.free()
    return results


def case_tolerance(fmu: Fmu, arg):
    results = []
    for tolerance in (math.nan, math.inf, 0.0, -1e-4, 1e-13, 1.0):
        progress(f"tolerance {tolerance}")
        inst = Instance(fmu, "probe").instantiate()
        results.append(attempt(f"tolerance={tolerance}", inst,
                               lambda: inst.setup_experiment(0.0, tolerance=tolerance)))
        inst.free()
    return results


def case_communication_point(fmu: Fmu, arg):
    results = []
    for target, t, h in (("ahead", 0.5, STEP), ("behind", 0.0, STEP), ("negative-step", STEP, -STEP),
                         ("nan-step", STEP, math.nan), ("nan-time", math.nan, STEP)):
        progress(target)
        inst = initialized(fmu)
        inst.do_step(0.0, STEP)  # now at 0.01
        results.append(attempt(target, inst, lambda: inst.do_step(t, h)))
        inst.free()
    progress("within-tolerance")
    inst = initialized(fmu)
    inst.do_step(0.0, STEP)
    results.append(attempt("within-tolerance", inst, lambda: inst.do_step(STEP * (1 + 1e-13), STEP)))
    inst.free()
    return results


def case_wrong_guid(fmu: Fmu, arg):
    results = []
    for guid in ("{00000000-0000-0000-0000-000000000000}", ""):
        progress(f"guid {guid!r}")
        inst = Instance(fmu, "probe", guid=guid)
        try:
            inst.instantiate()
            results.append(outcome(guid, inst, 0, None))
        except FmuError as e:
            results.append(outcome(guid, inst, 0, e))
        inst.free()
    return results


def resource_copy(fmu: Fmu, base: Path) -> Path:
    """A copy of the extracted FMU in a folder whose path has a space and non-ASCII letters."""
    target = base / "spool dir é ü" / fmu.model_identifier
    if not target.exists():
        shutil.copytree(fmu.unzip_dir, target)
    return target


def resource_forms(copy: Path) -> dict[str, str | None]:
    res = copy / "resources"
    uri = res.as_uri()  # file:///...%20...%C3%A9 (percent-encoded)
    path_part = uri[len("file://"):]
    return {
        "file:///encoded": uri,
        "file:///encoded/": uri + "/",
        "file:/encoded": "file:" + path_part,
        "file://localhost/encoded": "file://localhost" + path_part,
        "file:///raw": "file://" + str(res),
        "file:///raw/": "file://" + str(res) + "/",
        "NULL": None,
    }


def case_resource_locations(fmu: Fmu, arg):
    """Every accepted form must instantiate, initialize and step."""
    copy = resource_copy(fmu, Path(arg))
    results = []
    for target, location in resource_forms(copy).items():
        progress(f"{target}: {location}")
        inst = Instance(fmu, "probe", unzip_dir=copy, resource_location=location)
        try:
            inst.initialize(inputs=operating_point(fmu))
            inst.do_step(0.0, STEP)
            results.append(outcome(target, inst, 0, None, location=location))
        except FmuError as e:
            results.append(outcome(target, inst, 0, e, location=location))
        inst.free()
    return results


def case_bad_resource_locations(fmu: Fmu, arg):
    """Locations that cannot be the FMU's resources: NULL from Instantiate or an error by initialization."""
    results = []
    for target, location in (("http", "http://example.com/resources"),
                             ("missing-dir", "file:///nonexistent/spool/resources"),
                             ("not-a-uri", "resources")):
        progress(f"{target}: {location}")
        inst = Instance(fmu, "probe", resource_location=location)
        try:
            inst.initialize(inputs=operating_point(fmu))
            results.append(outcome(target, inst, 0, None, location=location))
        except FmuError as e:
            results.append(outcome(target, inst, 0, e, location=location))
        inst.free()
    return results


def case_damaged_maps(fmu: Fmu, arg):
    """Each JSON map in resources/ missing, cut in half, or not JSON: an error by initialization."""
    results = []
    for name in sorted(p.name for p in (fmu.unzip_dir / "resources").glob("*.json")):
        original = (fmu.unzip_dir / "resources" / name).read_bytes()
        for damage, content in (("missing", None), ("truncated", original[: len(original) // 2]),
                                ("corrupt", b"\x00\xffnot json")):
            target = f"{name}:{damage}"
            progress(target)
            copy = Path(arg) / target.replace(":", "-")
            shutil.copytree(fmu.unzip_dir, copy)
            if content is None:
                (copy / "resources" / name).unlink()
            else:
                (copy / "resources" / name).write_bytes(content)
            inst = Instance(fmu, "probe", unzip_dir=copy)
            try:
                inst.initialize(inputs=operating_point(fmu))
                results.append(outcome(target, inst, 0, None, file=name))
            except FmuError as e:
                results.append(outcome(target, inst, 0, e, file=name))
            inst.free()
    return results


def _state_bytes(fmu: Fmu) -> bytes:
    inst = initialized(fmu)
    inst.do_step(0.0, STEP)
    s = inst.get_state()
    data = inst.serialize_state(s)
    inst.free_state(s)
    inst.free()
    return data


def case_deserialize(fmu: Fmu, arg):
    good = _state_bytes(fmu)
    rng = random.Random(20240601)
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0x5A
    buffers = {
        "garbage": bytes(rng.getrandbits(8) for _ in range(max(len(good), 64))),
        "garbage-short": b"\x00\x01\x02\x03",
        "empty": b"",
        "truncated": good[: len(good) // 2],
        "truncated-by-one": good[:-1],
        "one-byte-flipped": bytes(flipped),
        "extended": good + b"\x00" * 16,
    }
    if arg:  # another FMU's state
        buffers["foreign"] = _state_bytes(Fmu.open(arg))
    results = []
    for target, data in buffers.items():
        progress(target)
        inst = initialized(fmu)
        results.append(attempt(target, inst, lambda: inst.deserialize_state(data)))
        results[-1]["size"] = len(data)
        inst.free()
    progress("valid")
    inst = initialized(fmu)
    results.append(attempt("valid", inst, lambda: inst.set_state(inst.deserialize_state(good))))
    inst.free()
    return results


def case_overload_at_init(fmu: Fmu, arg):
    """Engines: a load above the maximum torque has no steady state: ExitInitializationMode refuses."""
    if not is_engine(fmu):
        return []
    load = float(arg)
    inst = Instance(fmu, "probe")
    mark = 0
    try:
        inst.initialize(inputs={**operating_point(fmu), "load_torque": load})
        result = outcome("overload", inst, mark, None)
    except FmuError as e:
        result = outcome("overload", inst, mark, e)
    inst.free()
    return [result]


CASES = {name[len("case_"):].replace("_", "-"): f for name, f in globals().items() if name.startswith("case_")}


def main():
    case, path = sys.argv[1], sys.argv[2]
    arg = sys.argv[3] if len(sys.argv) > 3 else None
    results = CASES[case](Fmu.open(path), arg)
    json.dump({"case": case, "results": results}, sys.stdout)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
