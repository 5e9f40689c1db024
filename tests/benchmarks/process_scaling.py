"""What two cores deliver: lm-fast's solve_batch on one thread, in one process alone and then in two
processes at once (nothing shared, no numba threading), per arm; the two together give what the machine
can do, against which the threaded batch's scaling (``ikbench bench``'s "threads 2" line) is read.

    python tests/benchmarks/process_scaling.py
"""
import json
import os
import subprocess
import sys
import time

import numba
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


def rate(robot_name, n=20000, calls=7):
    import robots
    import solvers
    from harness.task import suites
    from harness.run.bench import stack_targets
    robot = robots.load(robot_name)
    kin = robot.kinematics()
    trials = suites.make("reachable", robot, n, seed=0)
    P, R = stack_targets([t.targets[0] for t in trials])
    Q0 = np.array([t.q0 for t in trials])
    s = solvers.make("lm-fast").for_searches(30, 200)
    numba.set_num_threads(1)
    s.solve_batch(kin, (P, R), Q0, 1e-5, 1e-4, 6000, seed=0)  # warm-up
    out = []
    for _ in range(calls):
        t = time.perf_counter()
        s.solve_batch(kin, (P, R), Q0, 1e-5, 1e-4, 6000, seed=0)
        out.append(n / (time.perf_counter() - t))
    return float(np.median(out))

if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "child":
        print(json.dumps(rate(sys.argv[2])))
        sys.exit()
    for name in ("panda", "ur5e", "iiwa7"):
        alone = json.loads(subprocess.check_output([sys.executable, __file__, "child", name]))
        ps = [subprocess.Popen([sys.executable, __file__, "child", name], stdout=subprocess.PIPE) for _ in range(2)]
        both = [json.loads(p.communicate()[0]) for p in ps]
        print(f"{name}: one process {alone:.0f} targets/s; two at once {both[0]:.0f} + {both[1]:.0f} = "
              f"{sum(both):.0f} targets/s, {sum(both) / alone:.2f}x", flush=True)
