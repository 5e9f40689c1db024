"""Fuzz robots.load with mutated MJCF files: it raises only the project's errors, or it succeeds
with a usable robot, and it never crashes the interpreter.

The mutations start from the five built-in MJCFs and from a small hand-written one: byte flips,
deleted and duplicated tags, random attribute values, truncation, and combinations of them.
Hypothesis drives them inside a subprocess (this file run as a script), so that a segfault or an
abort inside MuJoCo fails the test instead of killing pytest. The search is derandomised, so a
CI run is reproducible; set IKBENCH_FUZZ_SEED to explore other examples.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

MAX_EXAMPLES = int(os.environ.get("IKBENCH_FUZZ_EXAMPLES", "120"))  # per mutation family
TIMEOUT_S = 240

SMALL_MJCF = """<mujoco model="small">
  <compiler angle="radian" autolimits="true"/>
  <custom><numeric name="velocity_limits" data="1.5 2.5"/></custom>
  <worldbody>
    <body name="a" pos="0 0 0.1" quat="1 0 0 0">
      <joint name="j1" axis="0 0 1" range="-2 2" ref="0.1"/>
      <geom type="capsule" size="0.03" fromto="0 0 0 0.5 0 0" mass="1"/>
      <body name="b" pos="0.5 0 0" euler="0 0.2 0">
        <joint name="j2" type="slide" axis="1 0 0" range="-0.1 0.2"/>
        <geom type="box" size="0.05 0.02 0.02" mass="0.5"/>
        <site name="ee" pos="0.1 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator><position joint="j1" kp="10"/></actuator>
  <keyframe><key name="home" qpos="0.2 0.05"/></keyframe>
</mujoco>
"""


def run_fuzz() -> tuple[int, int]:
    """The fuzz loop proper; returns (examples tried, examples that loaded successfully)."""
    import numpy as np
    from hypothesis import HealthCheck, given, settings
    from hypothesis import seed as hypothesis_seed
    from hypothesis import strategies as st

    import robots

    sources = {n: (robots.robot.MODELS / f"{n}.xml").read_bytes() for n in robots.names()}
    sources["small"] = SMALL_MJCF.encode()
    tag_re = re.compile(rb"<[^<>]*>")
    attr_re = re.compile(rb'([A-Za-z_]+)="([^"]*)"')
    seed = os.environ.get("IKBENCH_FUZZ_SEED")
    tmp = Path(tempfile.mkdtemp(prefix="ikbench-fuzz-"))
    loaded = [0]

    def spans(text: bytes, regex) -> list[tuple[int, int]]:
        return [m.span() for m in regex.finditer(text)]

    source = st.sampled_from(sorted(sources)).map(lambda n: sources[n])
    number = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True).map(lambda x: repr(x)),
        st.integers(-10**12, 10**12).map(str),
        st.sampled_from(["nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "0", "-0", "-1", "1e400"]),
    )
    value = st.one_of(
        number,
        st.lists(number, min_size=0, max_size=11).map(" ".join),
        st.text(alphabet=st.characters(codec="utf-8", exclude_characters='"<>&\x00'), max_size=20),
        st.sampled_from(["", " ", "ee", "joint1", "hinge", "slide", "ball", "free", "true", "false",
                         "world", "0 0 0", "0 0 0 0", "1 0", "nan nan nan"]),
    )

    @st.composite
    def byte_flip(draw, text: bytes) -> bytes:
        if not text:
            return text
        b = bytearray(text)
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(b) - 1))
            b[i] = draw(st.integers(0, 255))
        return bytes(b)

    @st.composite
    def delete_tag(draw, text: bytes) -> bytes:
        s = spans(text, tag_re)
        if not s:
            return text
        i, j = s[draw(st.integers(0, len(s) - 1))]
        return text[:i] + text[j:]

    @st.composite
    def duplicate_tag(draw, text: bytes) -> bytes:
        s = spans(text, tag_re)
        if not s:
            return text
        i, j = s[draw(st.integers(0, len(s) - 1))]
        k = s[draw(st.integers(0, len(s) - 1))][1]
        return text[:k] + text[i:j] + text[k:]

    @st.composite
    def attribute_value(draw, text: bytes) -> bytes:
        found = list(attr_re.finditer(text))
        if not found:
            return text
        m = found[draw(st.integers(0, len(found) - 1))]
        new = draw(value).encode("utf-8", "replace")
        return text[:m.start(2)] + new + text[m.end(2):]

    @st.composite
    def truncate(draw, text: bytes) -> bytes:
        return text[:draw(st.integers(0, max(0, len(text) - 1)))]

    mutations = [byte_flip, delete_tag, duplicate_tag, attribute_value, truncate]

    @st.composite
    def mutated(draw, families) -> bytes:
        text = draw(source)
        for _ in range(draw(st.integers(1, 3))):
            text = draw(draw(st.sampled_from(families))(text))
        return text

    def check(text: bytes, ee_site: str, n: int) -> None:
        path = tmp / f"m{n % 4}.xml"
        path.write_bytes(text)
        try:
            robot = robots.load(str(path), ee_site=ee_site)
        except robots.IKBenchError as e:
            msg = str(e)
            assert msg and "\n" not in msg, f"error message is not one line: {msg!r}"
            return
        loaded[0] += 1
        # A robot that loads must be usable: finite, ordered limits, a home inside them,
        # positive velocity limits, and kinematics that run and agree with the chain.
        lim = robot.joint_limits
        assert robot.dof >= 1 and lim.shape == (robot.dof, 2)
        assert np.all(np.isfinite(lim)) and np.all(lim[:, 0] <= lim[:, 1]), lim
        assert np.all(np.isfinite(robot.velocity_limits)) and np.all(robot.velocity_limits > 0), robot.velocity_limits
        assert np.all(lim[:, 0] <= robot.home) and np.all(robot.home <= lim[:, 1]), robot.home
        kin = robot.kinematics()
        p, R, J = kin.fk_jacobian(robot.home)
        pc, Rc = robot.chain().fk(robot.home)
        Jc = robot.chain().jacobian(robot.home)
        assert np.all(np.isfinite(p)) and np.all(np.isfinite(R)) and np.all(np.isfinite(J)), (p, R, J)
        # MuJoCo forms the Jacobian about the subtree centres of mass, so an absurd inertial pos
        # (fuzzed to 4e7 m, say) costs it digits in proportion: scale the tolerance by that size.
        scale = 1.0 + float(max(np.abs(p).max(), np.abs(kin.data.subtree_com).max()))
        assert np.abs(pc - p).max() <= 1e-9 * scale and np.abs(Rc - R).max() <= 1e-9, (p, pc)
        assert np.abs(Jc - J).max() <= 1e-9 * scale, (J, Jc)

    ee = st.one_of(st.just("ee"), st.just("ee"), st.just("ee"), value)
    counter = [0]

    for families in ([m] for m in mutations):
        cfg = settings(max_examples=MAX_EXAMPLES, deadline=None, database=None,
                       derandomize=seed is None, suppress_health_check=list(HealthCheck))

        @cfg
        @given(text=mutated(families), ee_site=ee)
        def fuzz(text, ee_site):
            counter[0] += 1
            check(text, ee_site, counter[0])

        if seed is not None:
            fuzz = hypothesis_seed(int(seed))(fuzz)
        fuzz()

    @settings(max_examples=MAX_EXAMPLES, deadline=None, database=None, derandomize=seed is None,
              suppress_health_check=list(HealthCheck))
    @given(text=mutated(mutations), ee_site=ee)
    def fuzz_combined(text, ee_site):
        counter[0] += 1
        check(text, ee_site, counter[0])

    if seed is not None:
        fuzz_combined = hypothesis_seed(int(seed))(fuzz_combined)
    fuzz_combined()
    return counter[0], loaded[0]


@pytest.mark.slow
def test_mutated_mjcf_raises_only_project_errors_and_never_crashes(tmp_path):
    """Byte flips, deleted/duplicated tags, random attribute values and truncations of the built-in
    MJCFs: robots.load raises an IKBenchError or returns a usable robot; the interpreter survives."""
    pytest.importorskip("hypothesis", reason="hypothesis is not installed (the test extra)")
    env = dict(os.environ, PYTHONFAULTHANDLER="1")
    proc = subprocess.run([sys.executable, __file__], capture_output=True, text=True, timeout=TIMEOUT_S,
                          cwd=tmp_path, env=env)
    out = proc.stdout[-4000:] + proc.stderr[-8000:]
    assert proc.returncode >= 0, f"the fuzz process was killed by signal {-proc.returncode}:\n{out}"
    assert proc.returncode == 0, f"robots.load misbehaved on a mutated MJCF:\n{out}"
    m = re.search(r"fuzz: (\d+) examples, (\d+) loaded", proc.stdout)
    assert m, out
    total, loaded = int(m[1]), int(m[2])
    assert total >= 6 * MAX_EXAMPLES * 0.9  # hypothesis really ran the examples
    assert 0 < loaded < total  # some mutations are harmless, most are not: both paths were taken


if __name__ == "__main__":
    import faulthandler

    faulthandler.enable()
    n_tried, n_loaded = run_fuzz()
    print(f"fuzz: {n_tried} examples, {n_loaded} loaded")
