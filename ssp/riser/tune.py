"""``riser-cosim tune``: tune chosen controller parameters against a named objective.

The optimiser is scipy's differential evolution (``scipy.optimize.differential_evolution``,
no gradient, bounded), without its final gradient polish (the objective comes from whole
co-simulations and is piecewise constant in places: settling times move in steps of the
communication step). Each generation's population is one batch of co-simulations, run
in parallel on Dask like a sweep (:mod:`ssp.riser.batch`), or one by one here.

A tuned variable is ``--tune NAME[,NAME...]=low:high``: one value set into every named
controller parameter (``k_d,k_e=1e6:1.6e7`` keeps d and e equal). Ranges whose bounds are
positive and a decade or more apart are searched in log10.

The objective is a weighted sum of terms (``--objective TERM[=WEIGHT]``), each
dimensionless:

- ``settling``: the worst direction's settling time into the band over the run length;
  if some direction never settles, 1 + the worst max |tip| over the last 20 s / band
  (so a value below 1 means every direction settles, and a smaller residual is better);
- ``rms_force``, ``chattering``, ``peak_force``: the worst direction's value over that of
  the reference run (the controller with its parameters before tuning);
- any metric column of the comparison report (``max_tip_last20_d``, ...): its value over
  the reference's.

Default: ``settling``, ``rms_force`` and ``chattering``, weight 1 each.

A term over the reference cannot be computed when the reference's value is zero: the
terms of the control effort (force and command) for a controller that commands nothing
(``none``) are refused before any run (:func:`check_terms`), and any other zero (or
missing) reference value right after the reference run, before the tuning runs; both
errors name the term and the controller.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from ..description.values import convert
from ..errors import UserError
from .metrics import BAND, METRIC_COLUMNS
from .runs import Job, RunKey, run_jobs
from .signals import DIRECTIONS

DEFAULT_OBJECTIVE = (("settling", 1.0), ("rms_force", 1.0), ("chattering", 1.0))
WORST_TERMS = ("rms_force", "chattering", "peak_force")
FAILED = 1e3   # the objective of a run that fails (diverges): worse than any result
#: metrics of the control effort (the actuator's force, the command): all zero for a
#: controller that commands nothing
EFFORT = ("peak_force", "rms_force", "chattering", "command_chattering")


@dataclass(frozen=True)
class TunedVariable:
    names: tuple[str, ...]   # controller parameters that take the value
    low: float
    high: float
    text: str

    @property
    def log(self) -> bool:
        return self.low > 0 and self.high / self.low >= 10.0

    def value(self, u: float) -> float:
        """The parameter value at the search coordinate ``u``."""
        return float(10.0 ** u) if self.log else float(u)

    @property
    def bounds(self) -> tuple[float, float]:
        return ((math.log10(self.low), math.log10(self.high)) if self.log
                else (self.low, self.high))

    @property
    def label(self) -> str:
        return ",".join(self.names)


def parse_tuned(text: str) -> TunedVariable:
    """``NAME[,NAME...]=low:high`` (controller parameter names) -> a TunedVariable."""
    names, eq, rest = text.partition("=")
    low_text, colon, high_text = rest.partition(":")
    items = tuple(n.strip() for n in names.split(","))
    if not (eq and colon and all(items)):
        raise UserError(f"--tune {text!r}: expected NAME[,NAME...]=low:high")
    low, high = (convert(bound.strip(), "Real", f"--tune {text!r}")
                 for bound in (low_text, high_text))
    if not low < high:
        raise UserError(f"--tune {text!r}: need finite bounds with low < high")
    if len(set(items)) != len(items):
        raise UserError(f"--tune {text!r}: a name is listed twice")
    return TunedVariable(items, low, high, text)


def parse_objective(texts: list[str]) -> tuple[tuple[str, float], ...]:
    """``TERM[=WEIGHT]`` items -> ((term, weight), ...); the default when empty."""
    if not texts:
        return DEFAULT_OBJECTIVE
    terms = []
    for text in texts:
        name, eq, weight_text = text.partition("=")
        name = name.strip()
        if name not in ("settling", *WORST_TERMS, *METRIC_COLUMNS):
            raise UserError(f"--objective {text!r}: unknown term '{name}' (settling, "
                            f"{', '.join(WORST_TERMS)} or a metric column such as "
                            f"max_tip_last20_d)")
        try:
            weight = float(weight_text) if eq else 1.0
        except ValueError:
            raise UserError(f"--objective {text!r}: weight {weight_text!r} is not a "
                            f"number") from None
        if not (math.isfinite(weight) and weight > 0):
            raise UserError(f"--objective {text!r}: the weight must be positive")
        terms.append((name, weight))
    return tuple(terms)


def is_effort(name: str) -> bool:
    """Whether the term ``name`` measures the control effort (``rms_force``,
    ``command_chattering_d``, ...)."""
    return name in WORST_TERMS or name.rsplit("_", 1)[0] in EFFORT


def commands_nothing(variant: str) -> bool:
    """Whether ``variant`` is a controller of ours whose command is always zero."""
    from controller.pd import ZeroController
    from controller.variants import VARIANTS, make_controller

    return variant in VARIANTS and isinstance(make_controller(variant), ZeroController)


def check_terms(terms, variant: str) -> None:
    """Refuse, before any run, a term that ``variant``'s reference run cannot scale: a
    term of the control effort when the controller commands nothing (its denominator
    would be zero)."""
    if not commands_nothing(variant):
        return
    for name, _ in terms:
        if is_effort(name):
            raise UserError(
                f"tune: objective term '{name}' cannot be computed for controller "
                f"'{variant}': it commands nothing, so the reference run's {name} (the "
                f"term's denominator) is 0; choose --objective terms such as settling, "
                f"max_tip_last20_d or final_energy")


def reference_value(name: str, reference: dict) -> float | None:
    """The denominator of the term ``name`` from the reference run (None: settling,
    which has none)."""
    if name == "settling":
        return None
    if name in WORST_TERMS:
        return max(reference[f"{name}_{j}"] for j in DIRECTIONS)
    return reference[name]


def check_reference(terms, reference: dict, variant: str) -> None:
    """Refuse a term whose denominator from the reference run is zero or not a number
    (a metric the run did not record)."""
    for name, _ in terms:
        value = reference_value(name, reference)
        if value is not None and not (math.isfinite(value) and value != 0.0):
            raise UserError(
                f"tune: objective term '{name}' cannot be computed for controller "
                f"'{variant}': the reference run's {name} (the term's denominator) is "
                f"{value:g}")


def term_value(name: str, metrics: dict, reference: dict, stop: float) -> float:
    """One dimensionless term of the objective (module docstring)."""
    if name == "settling":
        times = [metrics[f"settling_{j}"] for j in DIRECTIONS]
        if all(math.isfinite(t) for t in times):
            return max(times) / stop
        return 1.0 + max(metrics[f"max_tip_last20_{j}"] for j in DIRECTIONS) / BAND
    if name in WORST_TERMS:
        return max(metrics[f"{name}_{j}"] for j in DIRECTIONS) / reference_value(name, reference)
    return metrics[name] / reference_value(name, reference)


def objective_value(terms, metrics: dict | None, reference: dict, stop: float):
    """(total, {term: value}); a failed or non-finite run scores FAILED."""
    if metrics is None:
        return FAILED, {}
    parts = {name: term_value(name, metrics, reference, stop) for name, _ in terms}
    total = sum(w * parts[name] for name, w in terms)
    if not math.isfinite(total):
        return FAILED, parts
    return float(total), parts


class Tuner:
    """Evaluates parameter vectors by co-simulation, in batches, and remembers them."""

    def __init__(self, systems, variant, variables, terms, base_params, step, stop,
                 scenario, run_length, runner=None):
        self.systems, self.variant = systems, variant
        self.variables, self.terms = variables, terms
        self.base_params = tuple(base_params)
        self.step, self.stop, self.scenario = step, stop, scenario
        self.run_length = run_length
        self.runner = runner   # an open ssp.riser.batch.Batch (None: here, one by one)
        self.history: list[dict] = []
        self._cache: dict[tuple, dict] = {}
        self.reference = None

    def params_of(self, x) -> dict[str, float]:
        return {name: var.value(u) for var, u in zip(self.variables, x) for name in var.names}

    def _job(self, key: RunKey, params: dict) -> Job:
        extra = tuple(("controller", n, repr(v)) for n, v in params.items())
        return Job(key, self.variant, self.base_params + extra, step=self.step,
                   stop=self.stop, scenario=self.scenario)

    def run(self, param_sets: list[dict]) -> list[dict]:
        """Metrics (or None for a failed run) of each parameter set, in order."""
        keys = [tuple(sorted(p.items())) for p in param_sets]
        todo = {k: p for k, p in zip(keys, param_sets) if k not in self._cache}
        if todo:
            jobs = [self._job(RunKey("eval", str(len(self._cache) + i)), p)
                    for i, p in enumerate(todo.values())]
            results = run_jobs(self.systems, jobs, workers=0, runner=self.runner)
            for key, job in zip(todo, jobs):
                res = results[job.key]
                self._cache[key] = res.get("metrics") if "error" not in res else None
        return [self._cache[k] for k in keys]

    def evaluate(self, xs) -> list[float]:
        xs = [np.asarray(x, dtype=float) for x in xs]
        params = [self.params_of(x) for x in xs]
        out = []
        for p, metrics in zip(params, self.run(params)):
            total, parts = objective_value(self.terms, metrics, self.reference,
                                           self.run_length)
            self.history.append({"parameters": p, "objective": total, "terms": parts})
            out.append(total)
        return out

    def map(self, func, xs):
        """scipy's ``workers`` hook: the whole population as one batch of runs (``func``
        is scipy's wrapper of :meth:`evaluate` for one vector, giving the same values)."""
        return self.evaluate(list(xs))


def tune(tuner: Tuner, maxiter: int, popsize: int, seed: int) -> dict:
    """Run differential evolution; the result as plain data."""
    defaults = tuner.run([{}])[0]
    if defaults is None:
        raise UserError("tune: the controller fails with its parameters before tuning")
    check_reference(tuner.terms, defaults, tuner.variant)
    tuner.reference = defaults
    ref_total, ref_parts = objective_value(tuner.terms, defaults, defaults, tuner.run_length)
    result = differential_evolution(
        lambda x: tuner.evaluate([x])[0], [v.bounds for v in tuner.variables],
        maxiter=maxiter, popsize=popsize, seed=seed, polish=False, tol=0.0,
        updating="deferred", workers=tuner.map, init="sobol")
    best = min(tuner.history, key=lambda h: h["objective"])
    best_metrics = tuner.run([best["parameters"]])[0]
    settled = (best_metrics is not None
               and all(math.isfinite(best_metrics[f"settling_{j}"]) for j in DIRECTIONS))
    return {"controller": tuner.variant,
            "variables": [{"names": list(v.names), "low": v.low, "high": v.high,
                           "log": v.log} for v in tuner.variables],
            "objective_terms": [[n, w] for n, w in tuner.terms],
            "parameters": best["parameters"], "objective": best["objective"],
            "terms": best["terms"], "metrics": best_metrics,
            "reference_objective": ref_total, "reference_terms": ref_parts,
            "reference_metrics": defaults, "evaluations": len(tuner._cache),
            "generations": int(result.nit), "settles_all": settled,
            "band": BAND}


def _dirs(m: dict, key: str, spec: str) -> str:
    return " / ".join("never" if math.isinf(m[f"{key}_{j}"]) else format(m[f"{key}_{j}"], spec)
                      for j in DIRECTIONS)


def note(result: dict) -> str:
    """One paragraph: what the tuned controller reaches, in the tuned run's numbers."""
    m, ref = result["metrics"], result["reference_metrics"]
    if m is None:
        return "The best run failed."
    verdict = ("settles every direction into the band" if result["settles_all"] else
               "does not settle every direction into the band: none of the gains "
               "evaluated in the box did")
    return (f"The tuned {result['controller']} {verdict} (settling "
            f"{_dirs(m, 'settling', '.1f')} s, against {_dirs(ref, 'settling', '.1f')} s "
            f"before tuning; max |tip| over the last 20 s {_dirs(m, 'max_tip_last20', '.3g')} "
            f"m; RMS force {_dirs(m, 'rms_force', '.3g')} N; chattering "
            f"{_dirs(m, 'chattering', '.3g')} N/s).")
