"""A worker's state for a run, shared by the executors: what it builds once and reuses, and one unit of trials.

A local worker process holds one :class:`WorkerState`, and so does every Dask worker thread.
It imports the plugin modules, times the calibration, and keeps per robot x solver the robot,
the solver and their kinematics (the last 16 pairs), and the trials drawn (every solver on a
robot gets the same ones, drawn once).
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict

from ..task import suites
from . import messages as msg
from .config import RunConfig, load_plugins
from .plan import Combo
from .timing import RECALIBRATE_EVERY, call_floor, no_tick, one_line
from .trials import (Context, batchable, run_batch_trials, run_point_trial, run_sim_trial, run_trajectory_trial,
                     trial_row,
                     warm_up)

TRIAL_CACHE = 4000  # trials a worker keeps, so the next solver on the robot does not draw them again
CONTEXT_CACHE = 16  # robot x solver pairs a worker keeps


def share_cores(workers: int) -> None:
    """With ``--batch`` a compiled solver spreads each batch over numba's threads: give each of the
    ``workers`` processes its share of the cores, so that together they do not oversubscribe them
    (2 workers x 2 threads on 2 cores made each solve ten times slower)."""
    try:
        import numba
    except ImportError:
        return
    share = max(1, (os.cpu_count() or 1) // max(1, workers))
    numba.set_num_threads(min(share, numba.config.NUMBA_NUM_THREADS))


def _exit_text(e: BaseException) -> str:
    """KeyboardInterrupt, or SystemExit with its code (what ``sys.exit(3)`` raises)."""
    if isinstance(e, SystemExit):
        return f"SystemExit({e.code!r}) (it called sys.exit)"
    return one_line(e)


class WorkerState:
    """One worker's state for a run.

    Args:
        cfg: the run's configuration.
        modules: modules to import first (the plugins and the solvers' modules).

    Attributes:
        floor_s: the latest calibration of this worker: one call of the workload at its fastest [s]
            (``harness.run.timing``); time_norm divides by it.
    """

    def __init__(self, cfg: RunConfig, modules=()):
        load_plugins(list(modules))
        self.cfg = cfg
        if cfg.batch:
            share_cores(cfg.workers)
        self.floor_s = call_floor()
        self.calib_at = time.monotonic()
        self.cache: OrderedDict = OrderedDict()
        self.warmed: set = set()
        self.robots: dict = {}
        self.trials: OrderedDict = OrderedDict()  # (robot, suite, index) -> Trial

    def recalibrate_if_due(self) -> float | None:
        """Between units: recalibrate when RECALIBRATE_EVERY has passed (the load of a shared machine
        drifts, and time_norm divides each trial by the calibration timed nearest to it). The new
        floor [s], or None."""
        if time.monotonic() - self.calib_at <= RECALIBRATE_EVERY:
            return None
        self.floor_s = call_floor()
        self.calib_at = time.monotonic()
        return self.floor_s

    def _trial(self, robot, suite: str, idx: int):
        """Trial ``idx`` of ``suite`` on ``robot``, drawn once and kept for the next solver."""
        tkey = (robot.name, suite, idx)
        trial = self.trials.get(tkey)
        if trial is None:
            collision = None if self.cfg.allow_collisions else suites.collision_model(suite, robot)
            trial = self.trials[tkey] = suites.trial(suite, robot, idx, self.cfg.seed, self.cfg.start, collision)
            if len(self.trials) > TRIAL_CACHE:
                self.trials.popitem(last=False)
        return trial

    def _context(self, combo: Combo, tick) -> Context:
        key = (combo.robot, combo.solver)
        ctx = self.cache.get(key)
        if ctx is None:
            ctx = self.cache[key] = Context(self.cfg.robot(combo.robot), self.cfg.solver(combo.solver))
            if len(self.cache) > CONTEXT_CACHE:
                self.cache.popitem(last=False)
        self.cache.move_to_end(key)
        ctx.tick = tick or no_tick
        return ctx

    def _warm(self, ctx: Context, combo: Combo, trial, send) -> None:
        """The warm-up solve of a robot x solver, once per worker, before the trial's clock starts."""
        key = (combo.robot, combo.solver)
        if key not in self.warmed:
            self.warmed.add(key)
            send(msg.Warming(trial.index))
            seconds = warm_up(ctx, trial, self.cfg)
            if seconds > self.cfg.timeout:
                send(msg.Note(f"warm-up {combo.robot} {combo.solver}",
                              f"note: the warm-up solve of {combo.solver} on {combo.robot} (loading, first calls) "
                              f"took {seconds:.2g} s, more than --timeout {self.cfg.timeout:g} s; it counts in no "
                              f"trial, but a worker replaced after a timeout pays it again"))

    def run_unit(self, combo: Combo, indices, send, tick=None) -> None:
        """Run trials ``indices`` of ``combo`` in order, reporting each through ``send(message)``
        (:mod:`harness.run.messages`).

        ``tick()`` is called before every solve. The call floor is sampled after the unit (about
        1 ms), so the run's floor finds a quiet moment as often as the trials' floors do.
        OSError and EOFError (from ``send``: the parent is gone) propagate.
        """
        cfg = self.cfg
        floor_s = self.floor_s
        pending = list(indices)
        try:
            ctx = self._context(combo, tick)
            robot = self.robots.setdefault(combo.robot, ctx.robot)
            if (cfg.batch and combo.suite != "trajectory" and not suites.is_sim(combo.suite) and ctx.solver is not None
                    and pending
                    and batchable(ctx, cfg)):
                trials = [self._trial(robot, combo.suite, idx) for idx in pending]
                self._warm(ctx, combo, trials[0], send)
                for idx in pending:
                    send(msg.Start(idx))
                for trial, (row, h, f) in zip(trials, run_batch_trials(ctx, combo, trials, cfg, floor_s)):
                    send(msg.Row(trial.index, row, h, f))
                    pending.remove(trial.index)
            while pending:
                idx = pending[0]
                trial = self._trial(robot, combo.suite, idx)
                if ctx.solver is not None:
                    self._warm(ctx, combo, trial, send)  # before Start: the trial's clock does not count it
                send(msg.Start(idx))
                if ctx.solver is None:
                    row, h, f = trial_row(combo, trial, error=ctx.error), [], []
                else:
                    try:
                        run = (run_trajectory_trial if combo.suite == "trajectory" else
                               run_sim_trial if suites.is_sim(combo.suite) else run_point_trial)
                        row, h, f = run(ctx, combo, trial, cfg, floor_s)
                    except (OSError, EOFError):
                        raise
                    except Exception as e:  # a malformed result (no q, a history of the wrong shape)
                        row, h, f = trial_row(combo, trial, error=f"solver result unusable: {one_line(e)}"), [], []
                    except (KeyboardInterrupt, SystemExit) as e:  # the solver's own: Ctrl-C never reaches a worker
                        row, h, f = trial_row(combo, trial, error=f"solver raised {_exit_text(e)}"), [], []
                send(msg.Row(idx, row, h, f))
                pending.pop(0)
        except (OSError, EOFError):
            raise  # the parent is gone
        except Exception as e:  # a fault of the harness itself: the unit's remaining trials record it
            text = f"harness error: {one_line(e)}"
            for idx in pending:
                send(msg.Lost(idx, text))
            return
        send(msg.Floor(call_floor()))
