"""tests/benchmarks/compare_kernels.py: minima in units of the calibration, exit codes and table."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    "compare_kernels", Path(__file__).resolve().parent / "benchmarks" / "compare_kernels.py")
ck = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(ck)


def _write(path: Path, benches: dict, machine: float = 1.0, calibration: bool = True) -> Path:
    """A pytest-benchmark JSON file: {name: min [s]}, every time and the calibration x ``machine``."""
    data = {"benchmarks": [{"name": n, "fullname": f"t.py::{n}", "stats": {"min": v * machine},
                            "extra_info": {"calibration_s": 50e-6 * machine} if calibration else {}}
                           for n, v in benches.items()]}
    path.write_text(json.dumps(data))
    return path


BASE = {"fk": 2e-6, "jac": 3e-6, "step": 8e-6}


def _run(capsys, *argv):
    rc = ck.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_a_machine_slower_as_a_whole_is_not_slower_code(tmp_path, capsys):
    """Every minimum and the calibration 1.55x: raw ratio 1.55, normalised 1.00, exit 0."""
    base = _write(tmp_path / "b.json", BASE)
    new = _write(tmp_path / "n.json", BASE, machine=1.55)
    rc, out, err = _run(capsys, base, new)
    assert (rc, err) == (0, "")
    step = next(line for line in out.splitlines() if line.startswith("t.py::step"))
    assert step.split()[3:7] == ["1.55", "1.55", "1.00", "ok"]
    assert out.splitlines()[-1] == "no benchmark slower than the baseline (3 compared, limit x1.25)"


def test_one_kernel_slower_fails_naming_it(tmp_path, capsys):
    """step 1.5x slower, the calibration unchanged: exit 1, that row SLOWER, the others ok."""
    base = _write(tmp_path / "b.json", BASE)
    new = _write(tmp_path / "n.json", dict(BASE, step=BASE["step"] * 1.5))
    rc, out, _ = _run(capsys, base, new)
    assert rc == 1
    slower = [line.split()[0] for line in out.splitlines() if "SLOWER" in line]
    assert slower == ["t.py::step"]
    assert out.splitlines()[-1] == "1 of 3 benchmarks slower than the baseline"


def test_benchmarks_in_one_file_only_are_listed_not_judged(tmp_path, capsys):
    base = _write(tmp_path / "b.json", BASE)
    new = _write(tmp_path / "n.json", {"fk": 2e-6, "new_kernel": 1e-6})
    rc, out, _ = _run(capsys, base, new)
    assert rc == 0
    assert "only in NEW" in out and "only in BASE" in out
    assert out.splitlines()[-1].startswith("no benchmark slower than the baseline (1 compared")


@pytest.mark.parametrize("case, message", [
    ("missing", "no such file"),
    ("no-calibration", "has no extra_info.calibration_s"),
    ("not-json", "not a pytest-benchmark JSON file"),
    ("disjoint", "no benchmark in common"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, case, message):
    base = _write(tmp_path / "b.json", BASE)
    new = tmp_path / "n.json"
    if case == "no-calibration":
        _write(new, BASE, calibration=False)
    elif case == "not-json":
        new.write_text("{")
    elif case == "disjoint":
        _write(new, {"other": 1e-6})
    rc, out, err = _run(capsys, base, new)
    assert rc == 2 and out == ""
    assert len(err.splitlines()) == 1 and message in err


def test_the_committed_baseline_has_a_calibration_for_every_benchmark():
    """results/baselines/benchmarks/kernels.json is what .ci/run compares against."""
    path = Path(__file__).resolve().parents[1] / "results" / "baselines" / "benchmarks" / "kernels.json"
    loaded = ck.load(str(path), "BASE")
    assert len(loaded) >= 20


def test_with_several_new_files_each_benchmark_is_judged_on_its_best(tmp_path, capsys):
    """step 1.6x in the first invocation, 1.0x in the second: ok. fk 1.6x in both: SLOWER."""
    base = _write(tmp_path / "b.json", BASE)
    n1 = _write(tmp_path / "n1.json", dict(BASE, step=BASE["step"] * 1.6, fk=BASE["fk"] * 1.6))
    n2 = _write(tmp_path / "n2.json", dict(BASE, fk=BASE["fk"] * 1.6))
    rc, out, _ = _run(capsys, base, n1, n2)
    assert rc == 1
    assert [line.split()[0] for line in out.splitlines() if "SLOWER" in line] == ["t.py::fk"]
    step = next(line for line in out.splitlines() if line.startswith("t.py::step"))
    assert step.split()[-1] == "ok" and step.split()[5] == "1.00"
