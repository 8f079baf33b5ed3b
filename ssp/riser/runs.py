"""Batches of whole riser runs for the paper reproduction and the tuner, on Dask or here.

A :class:`Job` is plain data (a controller variant, parameter values, a step, a scenario,
the columns to keep), so it travels to a Dask worker process like a sweep case; the jobs
run as one batch (:mod:`ssp.riser.batch`). Each job is named by a :class:`RunKey`.
:func:`run_job` runs it and returns its metrics and the kept columns. One kind of job
needs no FMU: ``hold_q`` runs the three cores in this process with q̂ overwritten after
every step, because no FMU parameter can hold q̂ (the unit leakage of eq. (37) pulls it
to γ s Y whatever its start); ``in_process`` runs the same loop without holding, to check
that loop against the co-simulation.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

import actuator
import plant
from controller import make_controller

from ..cosim import Settings, Simulation, read_scenario
from ..description import Override
from ..errors import UserError
from . import batch, builds, sweep
from .metrics import run_metrics
from .signals import DIRECTIONS, RISER


PHIS = ("paper", "nocur")   # the paper scenario with its current, and with Φ = 0

# study -> what joins it to its value in a key's text ("held_q" "2" -> "held_q2")
STUDIES = {"afftc_P": "", "held_q": "", "k_scan": "", "sens": ":", "faults": ":",
           "eval": " "}


@dataclass(frozen=True)
class RunKey:
    """The name of one run of a batch of riser runs (the paper's, the tuner's).

    ``name``: a controller variant (``afftc``, ``pd``, ...), a run of its own
    (``theta_true``, ``in_process``) or a study of :data:`STUDIES`, which then needs the
    ``value`` it varies, as text (``afftc_P``: the smoothing P; ``held_q``: the held q̂;
    ``sens``: the sensitivity case; ``k_scan``: k_d = k_e; ``faults``: scenario and
    controller; ``eval``: the tuner's evaluation number). ``phi``: the current of the
    paper scenario, one of :data:`PHIS`, or None. :attr:`text` (``afftc_P1e-4/nocur``)
    names the run in messages and :meth:`parse` reads it back.
    """

    name: str
    value: str | None = None
    phi: str | None = None

    def __post_init__(self):
        if (self.value is not None) != (self.name in STUDIES):
            raise ValueError(f"run key {self.name!r}: a value goes with a study "
                             f"({', '.join(STUDIES)}) and only with one")
        if self.phi not in (None, *PHIS):
            raise ValueError(f"run key {self.name!r}: phi {self.phi!r} is not one of "
                             f"{', '.join(PHIS)}")

    @property
    def text(self) -> str:
        head = self.name if self.value is None else self.name + STUDIES[self.name] + self.value
        return head if self.phi is None else f"{head}/{self.phi}"

    @classmethod
    def parse(cls, text: str) -> RunKey:
        """The key whose :attr:`text` is ``text``."""
        head, slash, phi = text.rpartition("/")
        if not (slash and phi in PHIS):
            head, phi = text, None
        for study, joint in STUDIES.items():
            prefix = study + joint
            if head.startswith(prefix) and len(head) > len(prefix):
                return cls(study, head[len(prefix):], phi)
        return cls(head, None, phi)


class Results(dict):
    """Run key -> result; a result can be looked up by its key's text too."""

    def __missing__(self, key):
        if isinstance(key, str):
            return self[RunKey.parse(key)]
        raise KeyError(key)


@dataclass(frozen=True)
class Job:
    key: RunKey
    variant: str = "afftc"                        # controller FMU stem
    params: tuple[tuple[str, str, str], ...] = ()  # (component, name, text)
    step: float | None = None
    stop: float | None = None
    scenario: str | None = None                   # path of a scenario file
    keep: tuple[str, ...] = ()                    # column names or prefixes to keep
    hold_q: float | None = None                   # q̂ held at this value (in-process loop)
    in_process: bool = False                      # the in-process loop without holding

    def overrides(self) -> list[Override]:
        return [Override(c, n, v, f"run {self.key.text} ({c}.{n}={v})")
                for c, n, v in self.params]

    @property
    def cost(self) -> float:
        """Relative cost (number of steps), to start the longest first."""
        return (self.stop or 200.0) / (self.step or 0.06)


def controller_system(system, variant: str, build: bool = True, say=None):
    """``system`` with its controller FMU replaced by ``<variant>.fmu`` of ours."""
    path = builds.fmus_folder() / f"{variant}.fmu"
    if build:
        path = builds.ensure_fmu(path, say or builds.stderr_say)
    if not path.is_file():
        raise UserError(f"{path}: FMU not found (run 'riser-cosim build')")
    return system.with_source(RISER.controller, path.resolve())


def settings_of(job: Job, workdir: str | None = None) -> Settings:
    return Settings(step=job.step, stop=job.stop, params=job.overrides(), progress=False,
                    scenario=read_scenario(job.scenario) if job.scenario else None,
                    workdir=workdir)


def parameter_values(sim: Simulation) -> dict[str, dict[str, float]]:
    """Every parameter of every component as the run sets it: the FMU's start value,
    then the bindings and overrides in order."""
    values = {}
    for comp, fmu in sim.interfaces.items():
        number = {"Real": float, "Integer": int}
        v = {name: number[var.kind](var.start) for name, var in fmu.variables.items()
             if var.causality == "parameter" and var.kind in number}
        for var, value in sim.plan[comp]:
            if var.kind in number:
                v[var.name] = number[var.kind](value)
        values[comp] = v
    return values


def _kept(names, keep) -> list[str]:
    return [n for n in names if any(n == k or n.startswith(k) for k in keep)]


def run_job(systems: dict, job: Job, workdir: str | None = None) -> dict:
    """Run one job, its FMUs unzipped into ``workdir`` (None: the temporary folder);
    ``systems``: variant -> system. A plain dict: key, metrics, time, the kept columns,
    the parameter values."""
    system = systems[job.variant]
    if job.hold_q is not None or job.in_process:
        return _run_in_process(system, job)
    with Simulation(system, settings_of(job, workdir)) as sim:
        rec = sim.run()
        values = parameter_values(sim)
    columns = {n: rec.column(n) for n in rec.names}
    return {"key": job.key, "metrics": run_metrics(rec.time, columns),
            "time": rec.time.copy(),
            "columns": {n: columns[n].copy() for n in _kept(rec.names, job.keep)},
            "values": values}


def _run_in_process(system, job: Job) -> dict:
    """The cores in the master's Gauss-Seidel order (controller at t, actuator with the
    command held, plant with the force held), q̂ overwritten after each controller step
    when ``job.hold_q`` is set."""
    sim = Simulation(system, settings_of(job))  # resolves the parameters; loads no FMU
    values = parameter_values(sim)
    riser = plant.RiserModel(plant.RiserParameters(**values[RISER.plant]))
    riser.reset(sim.t0)
    act_values = dict(values[RISER.actuator])
    act_kernel = act_values.pop("kernel", 1) == 1  # as the actuator FMU takes it
    act = actuator.Actuator(actuator.ActuatorParameters.from_flat(act_values), kernel=act_kernel)
    ctl = make_controller(job.variant, values[RISER.controller])
    ctl.reset(sim.t0)
    n, h = sim.n_steps, sim.h
    t = sim.times
    tips, forces = np.empty((n + 1, 3)), np.zeros((n + 1, 3))
    energy = np.empty(n + 1)
    out = riser.outputs()
    tips[0], energy[0] = out[:3], out[list(plant.OUTPUT_NAMES).index("energy")]
    if job.hold_q is not None:
        ctl.state["q_hat"][:] = job.hold_q
    for k in range(n):
        ctl.step(float(t[k]), h, np.asarray(riser.outputs()[:12]))
        if job.hold_q is not None:
            ctl.state["q_hat"][:] = job.hold_q
        act.step(ctl.command, h, t_start=float(t[k]))
        riser.step(act.force, h)
        out = riser.outputs()
        tips[k + 1], forces[k + 1] = out[:3], act.force
        energy[k + 1] = out[list(plant.OUTPUT_NAMES).index("energy")]
    columns = {RISER.energy: energy}
    for i, j in enumerate(DIRECTIONS):
        columns[RISER.tip(j)] = tips[:, i]
        columns[RISER.force(j)] = forces[:, i]
    return {"key": job.key, "metrics": run_metrics(t, columns), "time": np.asarray(t).copy(),
            "columns": {n: columns[n] for n in _kept(list(columns), job.keep)},
            "values": values}


def run_jobs(systems: dict, jobs: list[Job], workers: int | None = None,
             runner: batch.Batch | None = None, on_done=None) -> Results:
    """Run every job (longest first) as one batch: on ``runner`` (an open
    :class:`~ssp.riser.batch.Batch`, for many batches on one cluster), else here one by
    one with ``workers`` = 0, else on a LocalCluster of ``workers`` processes (default
    one per CPU) made for this batch. Returns key -> result; a failed job is a result
    with an ``error``; ``on_done(result)`` as each job ends."""
    if len({j.key for j in jobs}) != len(jobs):
        raise ValueError("job keys must be unique")
    systems = {k: sweep.absolute_sources(s) for k, s in systems.items()}
    order = sorted(jobs, key=lambda j: -j.cost)
    func = functools.partial(run_job, systems)
    report = None if on_done is None else (lambda done: on_done(_result(done)))
    if runner is not None:
        done = runner.map(func, order, report)
    else:
        done = batch.run(func, order, workers=workers, on_done=report)
    return Results((d.task.key, _result(d)) for d in done)


def _result(done: batch.Done) -> dict:
    return done.value if done.ok else {"key": done.task.key, "error": done.error}


def require_ok(results: Results) -> None:
    failed = [(k, r["error"]) for k, r in results.items() if "error" in r]
    if failed:
        key, error = failed[0]
        raise UserError(f"run {key.text} failed: {error}"
                        + (f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""))
