"""``riser-cosim paper``: the paper reproduction regenerated from runs.

:func:`jobs` lists every run the document needs, :func:`analyse` turns their results
into one plain dict of numbers (``paper_data.json``), :func:`render` writes the document
(``paper.md``) from that dict alone, and :func:`write_figures` draws the figures from the
runs. The document's prose is the Jinja2 template ``templates/paper.md.jinja``; small
functions here hand it the data and the numbers derived from it. So every number of the
document comes from a run: the template holds none (the tests render it with every number
replaced and find no digit outside equation, figure and file names), and the committed
document is what the command writes. Every file :func:`make` writes is checked before
the first run (:func:`output_files`, ``ssp.cosim.files.check_outputs``) against every
file it reads: the system, its parameter sets and FMUs, the shipped scenarios and the
tuning results in the document's folder.

Time alignment of the controller's columns (``fmus/controller_slave.py``): the row at
t_{k+1} holds the command, π, π̇ and s of the law evaluated at t_k (from the measurements
of row k and the estimates of row k) and the estimates already advanced to t_{k+1}.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import jinja2
import numpy as np

from controller.fuzzy import fuzzy_basis_of_sum
from plant.reference import GAMMA_GAIN

from ..cosim.files import atomic_path, check_outputs, ensure_folder, write_text
from ..errors import UserError
from ..inputs import read_text
from . import shipped_scenarios
from .metrics import BAND, WINDOW, chattering_index, max_abs_last
from .plot import plain_text, plot_deflection
from .report import HEADINGS, format_cell
from .runs import Job, RunKey, run_jobs
from .signals import DIRECTIONS, RISER

VARIANTS = ("none", "pd", "afftc", "afftc_nonsmooth", "afftc_no_inverse")
NO_CURRENT = (("plant", "current_load", "0"),)
ALL = ("plant.", "actuator.", "controller.")
TIPS = ("plant.tip_", "actuator.force_")
STEPS = (0.1, 0.02, 0.01)
HELD_Q = (2.0, 1.0, 0.5)
SMALL_P = ("1e-4", "1e-6")
K_SCAN = ("1.2e7", "8e6", "4e6", "2e6", "1e6")   # k_d = k_e below the paper's
DATA_FILE = "paper_data.json"
DOCUMENT = "paper.md"
TIMING_PREFIX = "Run time:"
#: the seconds of the run Fig. 3 shows step by step
ZOOM = (100.0, 103.0)
FIGURES = {"fig2": "paper_fig2_deflection.png", "fig3": "paper_fig3_command_force.png",
           "decay": "paper_decay.png", "estimates": "paper_estimates.png"}


def _per_dir(name: str, value: str) -> tuple:
    return tuple(("controller", f"{name}_{j}", value) for j in DIRECTIONS)


def _tuned_params(tuned: dict | None) -> tuple:
    if not tuned:
        return ()
    return tuple(("controller", n, repr(float(v))) for n, v in tuned["parameters"].items())


def scenario_cases() -> list[tuple[str, str | None, tuple]]:
    """(label, scenario file, extra parameters) of the fault cases of the comparison."""
    cases = [("paper", None, ()), ("paper, no current", None, NO_CURRENT)]
    for name, path in shipped_scenarios().items():
        cases.append((name, str(path), ()))
    return cases


def jobs(values: dict, tuned: dict[str, dict | None]) -> list[Job]:
    """Every run of the document. ``values``: the parameter values of the paper scenario
    (component -> name -> value); ``tuned``: "afftc"/"pd" -> a tune result or None."""
    out = []
    for phi, extra in (("paper", ()), ("nocur", NO_CURRENT)):
        for v in VARIANTS:
            keep = ALL if v in ("afftc", "none") else TIPS + ("controller.",)
            out.append(Job(RunKey(v, phi=phi), v, extra, keep=keep))
        for p in SMALL_P:
            out.append(Job(RunKey("afftc_P", p, phi), "afftc", extra + _per_dir("P", p)))
        out.append(Job(RunKey("theta_true", phi=phi), "afftc",
                       extra + _true_theta_box(values), keep=TIPS + ("controller.",)))
        for q in HELD_Q:
            out.append(Job(_held_key(q, phi), "afftc", extra, hold_q=q, keep=TIPS))
        for key, params, step in _sensitivity_cases(values):
            out.append(Job(RunKey("sens", key, phi), "afftc", extra + params, step=step))
    out.append(Job(RunKey("in_process", phi="paper"), "afftc", (), in_process=True,
                   keep=TIPS))
    for k in K_SCAN:
        out.append(Job(RunKey("k_scan", k), "afftc", (("controller", "k_d", k),
                                                      ("controller", "k_e", k))))
    for label, scen, extra in scenario_cases():
        for name, variant, params in _controllers(tuned):
            if scen is None and not params and variant in ("afftc", "pd"):
                continue   # the same runs as above
            out.append(Job(_fault_key(label, name), variant, extra + params, scenario=scen))
    return out


def _held_key(q: float, phi: str) -> RunKey:
    return RunKey("held_q", f"{q:g}", phi)


def _fault_key(label: str, controller: str) -> RunKey:
    return RunKey("faults", f"{label}:{controller}")


def _controllers(tuned):
    rows = [("afftc (paper gains)", "afftc", ()), ("pd (our design)", "pd", ())]
    for name in ("afftc", "pd"):
        if tuned.get(name):
            rows.append((f"{name} (tuned)", name, _tuned_params(tuned[name])))
    return rows


def _true_theta_box(values) -> tuple:
    """A box one unit wide at the true backlash: the leakage keeps θ̂ on the face nearest
    0, which is the true value (θ̂ = [ρ, ρ B_r, ρ B_l] exactly)."""
    act = values["actuator"]
    params = []
    for j in DIRECTIONS:
        rho, br, bl = act[f"slope_{j}"], act[f"gap_right_{j}"], act[f"gap_left_{j}"]
        for name, lo, hi, init in (("slope", rho, rho + 1e-6, rho),
                                   ("gap_right", rho * br, rho * br + 1.0, rho * br),
                                   ("gap_left", rho * bl - 1.0, rho * bl, rho * bl)):
            params += [("controller", f"{name}_min_{j}", repr(lo)),
                       ("controller", f"{name}_max_{j}", repr(hi)),
                       ("controller", f"{name}_init_{j}", repr(init))]
    return tuple(params)


def _sensitivity_cases(values):
    """(key, parameters, step) of the choices the paper leaves open."""
    c = values["controller"]
    upper = tuple(p for j in DIRECTIONS for p in (
        ("controller", f"slope_init_{j}", repr(c[f"slope_max_{j}"])),
        ("controller", f"gap_right_init_{j}", repr(c[f"gap_right_max_{j}"])),
        ("controller", f"gap_left_init_{j}", repr(c[f"gap_left_min_{j}"]))))
    cases = [(f"step {h:g}", (), h) for h in STEPS]
    cases += [("exact adaptation", (("controller", "adaptive_integration", "1"),), None),
              ("r_decay 0", (("controller", "r_decay", "0"),), None),
              ("r_decay 1", (("controller", "r_decay", "1"),), None),
              ("q0 0.1", _per_dir("q_hat_init", "0.1"), None),
              ("q0 5", _per_dir("q_hat_init", "5"), None),
              ("theta0 upper corner", upper, None)]
    return cases


# -- analysis: numbers only ----------------------------------------------------------------

def _at(t, x, when):
    k = int(np.argmin(np.abs(t - when)))
    return float(t[k]), float(x[k])


def _col(result, name):
    return result["columns"][name]


def _law_terms(res, values):
    """The terms of eqs. (24)-(27) of the law at t_k (rows k = 0 .. n-1), recomputed from
    the recorded inputs and estimates, each times -q̂ (so in N, parts of π); and π as the
    controller recorded it (row k+1)."""
    c = values["controller"]
    t = res["time"]
    cols = res["columns"]
    get = {q: np.stack([cols[f"controller.{q}_{j}"] for j in DIRECTIONS], axis=1)
           for q in ("tip_vel", "tip_slope", "tip_slope_rate", "Lambda_hat", "sigma_hat",
                     "q_hat", "pi", "command", "rho_hat", "pi_rate")}
    vel, slope, srate = get["tip_vel"], get["tip_slope"], get["tip_slope_rate"]
    s = vel + c["c_pi"] * c["riser_length"] * slope
    total = slope.sum(axis=1)[:, None] + vel + srate            # eqs. (55)-(56)
    eps = np.stack([fuzzy_basis_of_sum(row) for row in total])
    eps_sq = np.einsum("kjl,kjl->kj", eps, eps)
    iota = np.array([c[f"iota_{j}"] for j in DIRECTIONS])
    k_gain = np.array([c[f"k_{j}"] for j in DIRECTIONS])
    r = np.exp(np.maximum(-c["r_decay"] * t, -700.0))[:, None]
    sig, lam, q = get["sigma_hat"], get["Lambda_hat"], get["q_hat"]
    parts = {"robust": s * sig**2 / np.hypot(s * sig, r),      # eq. (25)
             "fuzzy": lam * s / (4.0 * iota * eps_sq),
             "inertia": c["vessel_mass"] * c["c_pi"] * c["riser_length"] * srate,
             "damping": 2.0 * k_gain * vel}
    y = sum(parts.values())
    terms = {n: (-q * v)[:-1] for n, v in parts.items()}
    return {"t": t[:-1], "terms": terms, "y": y[:-1], "s": s[:-1], "q": q[:-1],
            "vel": vel[:-1], "pi_re": (-q * y)[:-1], "pi": get["pi"][1:],
            "command": get["command"][1:], "rho_hat": get["rho_hat"][:-1],
            "pi_rate": get["pi_rate"][1:], "lambda_max": lam.max(axis=0)}


def _rms(x):
    return np.sqrt(np.mean(x * x, axis=0))


def _triple(x):
    return [float(v) for v in x]


def _metric_row(result):
    return {k: float(v) for k, v in result["metrics"].items()}


def _decay(res, values, label_window):
    """Claim: the transverse decay is a cubic damper, d^(2/3) linear in t."""
    t, d = res["time"], _col(res, "plant.tip_d")
    p, a, c = values["plant"], values["actuator"], values["controller"]
    samples = [_at(t, d, w) for w in np.linspace(t[0], t[-1], 5)]
    fit_range = t >= label_window
    u = d[fit_range] ** (2.0 / 3.0)
    slope, icept = np.polyfit(t[fit_range], u, 1)
    resid = float(np.max(np.abs(u - np.polyval([slope, icept], t[fit_range]))))
    lslope, licept = np.polyfit(t[fit_range], np.log(d[fit_range]), 1)
    lres = float(np.max(np.abs(np.log(d[fit_range]) - np.polyval([lslope, licept],
                                                                   t[fit_range]))))
    rho_hat = float(_col(res, "controller.rho_hat_d")[-1])
    eta, gamma, k = a["effectiveness_d"], c["gamma_d"], c["k_d"]
    cubic = eta / rho_hat * gamma * (2.0 * k) ** 2
    spring_tl = p["T"] / p["L"]
    spring = (1.0 - p["model_uncertainty"]) * p["T"] / p["L"] \
        - GAMMA_GAIN[0] * p["vessel_disturbance"]
    pred = {name: (2.0 / 3.0) * (kr / cubic) ** (1.0 / 3.0)
            for name, kr in (("tl", spring_tl), ("seen", spring))}
    band = 0.5
    d0 = p["initial_tip_offset"]
    # the ingredients, from the monitors (medians over the middle of the run)
    law = _law_terms(res, values)
    mid = (law["t"] > label_window) & (law["t"] < t[-1] - label_window)
    qs = np.median(law["q"][mid, 0] / (gamma * law["s"][mid, 0] * law["y"][mid, 0]))
    yv = np.median(law["y"][mid, 0] / (2.0 * k * law["vel"][mid, 0]))
    sv = np.median(law["s"][mid, 0] / law["vel"][mid, 0])
    force = _col(res, "actuator.force_d")[1:][mid]
    pi = law["pi"][mid, 0]
    fslope, foff = np.linalg.lstsq(np.vstack([pi, np.ones_like(pi)]).T, force, rcond=None)[0]
    theta3 = float(_col(res, "controller.gap_left_hat_d")[-1])
    return {"samples": [[ts, x, x ** (2.0 / 3.0)] for ts, x in samples],
            "fit_from": float(label_window), "slope": float(-slope), "intercept": float(icept),
            "max_resid": resid, "range": float(np.ptp(u)),
            "log_tau": float(-1.0 / lslope), "log_resid": lres,
            "log_range": float(np.ptp(np.log(d[fit_range]))),
            "cubic": float(cubic), "rho_hat": rho_hat, "eta": eta, "gamma": gamma, "k": k,
            "spring_tl": float(spring_tl), "spring": float(spring),
            "uncertainty": p["model_uncertainty"], "gamma_gain": float(GAMMA_GAIN[0]),
            "pred_tl": float(pred["tl"]), "pred": float(pred["seen"]),
            "pred_settling": float((d0 ** (2 / 3) - band ** (2 / 3)) / pred["seen"]),
            "d0": d0, "band": band,
            "q_over_gsy": float(qs), "y_over_2kv": float(yv), "s_over_v": float(sv),
            "force_slope": float(fslope), "force_offset": float(foff),
            "model_slope": float(eta / rho_hat),
            "model_offset": float(eta * (theta3 / rho_hat - a["gap_left_d"]))}


def _qhat(res, results, values, phi):
    t = res["time"]
    q = _col(res, "controller.q_hat_d")
    qf = _col(res, "controller.q_hat_f")
    a, c, p = values["actuator"], values["controller"], values["plant"]
    rho_hat = float(_col(res, "controller.rho_hat_d")[-1])
    spring = (1.0 - p["model_uncertainty"]) * p["T"] / p["L"] \
        - GAMMA_GAIN[0] * p["vessel_disturbance"]
    window_start = t[-1] - 20.0
    held = []
    for qv in HELD_Q:
        m = results[_held_key(qv, phi)]["metrics"]
        tau = a["effectiveness_d"] / rho_hat * qv * 2.0 * c["k_d"] / spring
        held.append({"q": qv, "max_tip": m["max_tip_last20_d"], "settling": m["settling_d"],
                     "tau": float(tau),
                     "linear": float(p["initial_tip_offset"] * math.exp(-window_start / tau))})
    kf = int(np.argmax(qf))
    return {"samples": [list(_at(t, q, w)) for w in (1.0, 10.0, 50.0, 100.0, 150.0, t[-1])],
            "peak": float(q.max()), "peak_t": float(t[int(np.argmax(q))]),
            "f_peak": float(qf[kf]), "f_peak_t": float(t[kf]), "f_end": float(qf[-1]),
            "inverse_eta": 1.0 / a["effectiveness_d"], "held": held}


def _theta(res, results, values, phi):
    t = res["time"]
    c, a = values["controller"], values["actuator"]
    box = {j: {"lo": [c[f"slope_min_{j}"], c[f"gap_right_min_{j}"], c[f"gap_left_min_{j}"]],
               "hi": [c[f"slope_max_{j}"], c[f"gap_right_max_{j}"], c[f"gap_left_max_{j}"]]}
           for j in DIRECTIONS}
    stay = {}
    for j in DIRECTIONS:
        th = np.stack([_col(res, f"controller.{n}_{j}") for n in
                       ("rho_hat", "gap_right_hat", "gap_left_hat")], axis=1)
        lo, hi = np.array(box[j]["lo"]), np.array(box[j]["hi"])
        # the corner nearest 0 (where the unit leakage alone would put theta)
        corner = np.where(np.abs(lo) < np.abs(hi), lo, hi)
        at = np.all(th == corner, axis=1)
        k = int(np.argmax(at)) if at.any() else len(t) - 1
        after = th[k:]
        stay[j] = {"reached": float(t[k]), "corner": _triple(corner),
                   "share_at": float(np.mean(at[k:])),
                   "gaps_stay": bool(np.all(after[:, 1:] == corner[1:])),
                   "rho_excursion": float(np.max(np.abs(after[:, 0] - corner[0]))
                                          / (hi[0] - lo[0]))}
    rate = np.stack([_col(res, f"controller.pi_rate_{j}")[1:] for j in DIRECTIONS], axis=1)
    flips = np.mean(np.sign(rate[1:]) * np.sign(rate[:-1]) < 0, axis=0)
    th_true = results[RunKey("theta_true", phi=phi)]
    tt = th_true["time"]
    tv_pi = [chattering_index(tt, _col(th_true, f"controller.pi_{j}")) for j in DIRECTIONS]
    eta = [a[f"effectiveness_{j}"] for j in DIRECTIONS]
    rho = [a[f"slope_{j}"] for j in DIRECTIONS]
    d = stay["d"]["corner"]
    return {"stay": stay, "box_lo": box["d"]["lo"], "box_hi": box["d"]["hi"],
            "true": [a["slope_d"], a["slope_d"] * a["gap_right_d"],
                     a["slope_d"] * a["gap_left_d"]],
            "width_est": float((d[1] - d[2]) / d[0]),
            "width_true": float(a["gap_right_d"] - a["gap_left_d"]),
            "flips": _triple(flips),
            "chatter": {k: _triple([results[RunKey(k, phi=phi)]["metrics"][f"chattering_{j}"]
                                    for j in DIRECTIONS])
                        for k in ("afftc", "afftc_no_inverse", "afftc_nonsmooth",
                                  "theta_true")},
            "eta_tv_pi_true": [e / r * x for e, r, x in zip(eta, rho, tv_pi)],
            "true_tip": _triple([th_true["metrics"][f"max_tip_last20_{j}"]
                                 for j in DIRECTIONS]),
            "true_settling": _triple([th_true["metrics"][f"settling_{j}"]
                                      for j in DIRECTIONS])}


def _smoothing(res, values):
    c = values["controller"]
    rate = np.stack([_col(res, f"controller.pi_rate_{j}")[1:] for j in DIRECTIONS], axis=1)
    p = np.array([c[f"P_{j}"] for j in DIRECTIONS])
    smooth = np.abs(np.tanh(p * rate)) < 0.999
    return {"median_rate": _triple(np.median(np.abs(rate), axis=0)),
            "share_smooth": _triple(np.mean(smooth, axis=0)), "tanh_level": 0.999,
            "P": _triple(p)}


def _terms(res, values):
    law = _law_terms(res, values)
    pi, w, rho = law["pi"], law["command"], law["rho_hat"]
    out = {"check": float(np.max(np.abs(law["pi_re"] - pi)) / np.max(np.abs(pi))),
           "lambda_max": _triple(law["lambda_max"])}
    for name, x in law["terms"].items():
        out[name] = {"of_pi": _triple(_rms(x) / _rms(pi)),
                     "of_command": _triple(_rms(x / rho) / _rms(w)),
                     "peak": _triple(np.abs(x).max(axis=0) / np.abs(pi).max(axis=0))}
    out["inverse_part"] = _triple(_rms(w - pi / rho) / _rms(w))
    out["pi_part"] = _triple(_rms(pi / rho) / _rms(w))
    return out


def _headline(res):
    t, d = res["time"], _col(res, "plant.tip_d")
    win = t >= t[-1] - 20.0 - 1e-9
    k = int(np.argmax(np.abs(d[win])))
    return {"max_last": float(np.abs(d[win]).max()), "max_at": float(t[win][k]),
            "end": float(d[-1]), "end_t": float(t[-1]),
            "end_f": float(_col(res, "plant.tip_f")[-1])}


def _no_control(res):
    t = res["time"]
    out = {}
    for j in DIRECTIONS:
        x = np.abs(_col(res, f"plant.tip_{j}"))
        out[j] = {"first": float(x[t < 20.0].max()), "last": max_abs_last(t, x)}
    return out


def analyse(results: dict, values: dict, tuned: dict, settings: dict) -> dict:
    """Every number of the document, from the runs."""
    data = {"settings": settings, "metrics": {}, "claims": {}}
    for phi in ("paper", "nocur"):
        data["metrics"][phi] = [
            {"label": label, "metrics": _metric_row(results[key])} for label, key in (
                [(v, RunKey(v, phi=phi)) for v in VARIANTS]
                + [(f"afftc (P = {p})", RunKey("afftc_P", p, phi)) for p in SMALL_P])]
    base, nocur = results[RunKey("afftc", phi="paper")], results[RunKey("afftc", phi="nocur")]
    claims = data["claims"]
    claims["no_control"] = {phi: _no_control(results[RunKey("none", phi=phi)])
                            for phi in ("paper", "nocur")}
    claims["headline"] = {"paper": _headline(base), "nocur": _headline(nocur)}
    claims["decay"] = {"paper": _decay(base, values, 5.0), "nocur": _decay(nocur, values, 5.0)}
    claims["qhat"] = {"paper": _qhat(base, results, values, "paper"),
                      "nocur": _qhat(nocur, results, values, "nocur")}
    claims["theta"] = {"paper": _theta(base, results, values, "paper"),
                       "nocur": _theta(nocur, results, values, "nocur")}
    claims["smoothing"] = {"paper": _smoothing(base, values), "nocur": _smoothing(nocur, values)}
    claims["terms"] = {"paper": _terms(base, values), "nocur": _terms(nocur, values)}
    ip, cs = results[RunKey("in_process", phi="paper")], base
    claims["in_process_check"] = max(
        float(np.max(np.abs(_col(ip, RISER.tip(j)) - _col(cs, RISER.tip(j)))))
        for j in DIRECTIONS)
    sens = []
    for key, _, step in _sensitivity_cases(values):
        sens.append({"key": key, "step": step,
                     **{phi: _metric_row(results[RunKey("sens", key, phi)])
                        for phi in ("paper", "nocur")}})
    data["sensitivity"] = sens
    data["k_scan"] = _k_scan(results, values, claims["decay"]["paper"])
    data["faults"] = _faults(results, tuned)
    data["tuned"] = {name: tuned.get(name) for name in ("afftc", "pd")}
    data["values"] = {"k": [values["controller"][f"k_{j}"] for j in DIRECTIONS],
                      "gamma": [values["controller"][f"gamma_{j}"] for j in DIRECTIONS],
                      "Kp": [values["controller"][f"Kp_{j}"] for j in DIRECTIONS],
                      "Kd": [values["controller"][f"Kd_{j}"] for j in DIRECTIONS],
                      "eta": values["actuator"]["effectiveness_d"],
                      "initial_tip_offset": values["plant"]["initial_tip_offset"]}
    return data


def _k_scan(results, values, decay):
    """Settling against k_d = k_e, with the cubic-damper prediction of claim 3."""
    rows = []
    for k_text in K_SCAN:
        k = float(k_text)
        m = results[RunKey("k_scan", k_text)]["metrics"]
        cubic = decay["eta"] / decay["rho_hat"] * decay["gamma"] * (2.0 * k) ** 2
        slope = (2.0 / 3.0) * (decay["spring"] / cubic) ** (1.0 / 3.0)
        rows.append({"k": k, "metrics": _metric_row(results[RunKey("k_scan", k_text)]),
                     "predicted": float((decay["d0"] ** (2 / 3) - decay["band"] ** (2 / 3))
                                        / slope),
                     "settles_all": all(math.isfinite(m[f"settling_{j}"])
                                        for j in DIRECTIONS)})
    return rows


def _faults(results, tuned):
    rows = []
    for label, _, _ in scenario_cases():
        for name, variant, _ in _controllers(tuned):
            key = _fault_key(label, name)
            if key not in results:
                key = RunKey(variant, phi="paper" if label == "paper" else "nocur")
            rows.append({"scenario": label, "controller": name,
                         "metrics": _metric_row(results[key])})
    return rows


# -- the document: the numbers of templates/paper.md.jinja --------------------------------
#
# The prose lives in the template; the functions below hand it the data and the few
# numbers derived from it, and the filters n, ns and pct (the only way numbers get into
# the document) format them.

TEMPLATE = "paper.md.jinja"


def _n(x, spec=".3g") -> str:
    """A number of the document (the only way numbers get into it)."""
    if isinstance(x, float) and math.isinf(x):
        return "never"
    return format(x, spec)


def _ns(xs, spec=".3g", sep=" / ") -> str:
    return sep.join(_n(x, spec) for x in xs)


def _pct(x, spec=".3g") -> str:
    return _n(100.0 * x, spec) + " %"


def _paragraph(text: str) -> str:
    """The lines of a template paragraph as one line of the document."""
    return " ".join(text.splitlines()) + "\n"


def _by_direction(metrics: dict, key: str) -> list:
    """The d, e, f values of one metric of a metrics row."""
    return [metrics[f"{key}_{j}"] for j in DIRECTIONS]


def _headings(s) -> list[tuple[str, str, str]]:
    """The metrics of the comparison report (``report.HEADINGS``), titled with the run's
    window and band."""
    titles = {"max_tip_last20": f"max abs tip, last {_n(s['window'], 'g')} s (m)",
              "settling": f"settling into {_n(s['band'], 'g')} m (s)"}
    return [(key, titles.get(key, title), pattern) for key, title, pattern in HEADINGS]


def _metrics_table(rows: list, s: dict) -> dict:
    """Head and cells of a metrics table, in the comparison report's number formats."""
    heads = _headings(s)
    return {"head": ["variant"] + [f"{title}, d / e / f" for _, title, _ in heads],
            "rows": [[row["label"]] + [" / ".join(_cell(v, pattern) for v in
                                                  _by_direction(row["metrics"], key))
                                       for key, _, pattern in heads] for row in rows]}


def _variant(data, phi, label):
    return next(row["metrics"] for row in data["metrics"][phi] if row["label"] == label)


def _cell(value, pattern):
    if math.isinf(value) or math.isnan(value):
        return format_cell(value, pattern)
    return _n(value, pattern[2:-1])


def _claims_context(data: dict) -> dict:
    """The numbers of the claims, the AFFTC's metrics rows and what follows from them."""
    c, s = data["claims"], data["settings"]
    afftc_nocur = _variant(data, "nocur", "afftc")
    stay = c["theta"]["paper"]["stay"]
    return {"no_control": c["no_control"], "d0": data["values"]["initial_tip_offset"],
            "afftc": _variant(data, "paper", "afftc"), "afftc_nocur": afftc_nocur,
            "no_inverse": _variant(data, "paper", "afftc_no_inverse"),
            "headline": c["headline"]["paper"], "headline_nocur": c["headline"]["nocur"],
            "before_end": s["stop"] - afftc_nocur["settling_d"],
            "decay": c["decay"]["paper"], "decay_nocur": c["decay"]["nocur"],
            "qhat": c["qhat"]["paper"], "qhat_nocur": c["qhat"]["nocur"],
            "held": list(zip(c["qhat"]["paper"]["held"], c["qhat"]["nocur"]["held"])),
            "in_process_check": c["in_process_check"],
            "theta": c["theta"]["paper"], "stay": stay,
            "gaps_stay": all(stay[j]["gaps_stay"] for j in DIRECTIONS),
            "chatter": c["theta"]["paper"]["chatter"],
            "chatter_nocur": c["theta"]["nocur"]["chatter"],
            "smoothing": c["smoothing"]["paper"], "smoothing_nocur": c["smoothing"]["nocur"],
            "smooth_pct": [100 * x for x in c["smoothing"]["paper"]["share_smooth"]],
            "terms": c["terms"]["paper"], "terms_nocur": c["terms"]["nocur"]}


def _sensitivity_context(data: dict) -> dict:
    """The sensitivity rows, and the coarsest and finest communication step of them."""
    steps = [row for row in data["sensitivity"] if row["step"] is not None]
    return {"sensitivity": data["sensitivity"], "step_coarse": steps[0],
            "step_fine": steps[-1]}


def _faults_context(data: dict) -> dict:
    """The paper's gains, the tuned controllers present, the fault and k-scan rows."""
    tuned = [(name, data["tuned"][name]) for name in ("afftc", "pd") if data["tuned"].get(name)]
    return {"paper_values": data["values"], "tuned": tuned, "tuned_missing": len(tuned) < 2,
            "faults": data["faults"], "k_scan": data["k_scan"]}


def _document_context(data: dict) -> dict:
    """What the template reads: the data, and the numbers derived from it."""
    s = data["settings"]
    return {"s": s, "P0": s["phi0"], "figures": FIGURES, "timing_prefix": TIMING_PREFIX,
            "directions": DIRECTIONS,
            "metrics": {phi: _metrics_table(data["metrics"][phi], s) for phi in ("paper", "nocur")},
            **_claims_context(data), **_sensitivity_context(data), **_faults_context(data)}


def _template() -> jinja2.Template:
    """The document template: a block tag's line leaves no blank line, an unknown name
    is an error, and the filters n, ns, pct and paragraph are at hand."""
    env = jinja2.Environment(loader=jinja2.PackageLoader(__package__, "templates"),
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                             undefined=jinja2.StrictUndefined, autoescape=False)
    env.filters.update(n=_n, ns=_ns, pct=_pct, paragraph=_paragraph)
    env.globals["by_direction"] = _by_direction
    return env.get_template(TEMPLATE)


def render(data: dict) -> str:
    """The document (``paper.md``) from the data (``paper_data.json``) alone."""
    return _template().render(_document_context(data))


def rerender(folder: Path | str) -> Path:
    """Write ``folder/paper.md`` again from ``folder/paper_data.json``, without the runs
    (after an edit of the template); return the document's path."""
    source = Path(folder) / DATA_FILE
    if not source.exists():
        raise UserError(f"{source}: no such file (riser-cosim paper writes it)")
    target = source.parent / DOCUMENT
    check_outputs([("paper: the document", target)], [source])
    try:
        text = render(json.loads(read_text(source, "paper data")))
    except (OSError, ValueError, LookupError, TypeError, jinja2.UndefinedError) as error:
        raise UserError(f"{source}: not the data of riser-cosim paper "
                        f"({type(error).__name__}: {error})") from None
    return write_text(target, text)


# -- figures -----------------------------------------------------------------------------

class _Series:
    """What plot.plot_deflection reads from a recorder, for a result dict."""

    def __init__(self, result):
        self.time = result["time"]
        self._columns = result["columns"]
        self.names = list(self._columns)
        self.rows = len(self.time)

    def column(self, name):
        return self._columns[name]

    def __contains__(self, name):
        return name in self._columns


def _pyplot():
    import matplotlib  # optional: the plots extra

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _figure(cols: int, figsize: tuple[float, float], rows: int = 1, **kwargs):
    """A figure of ``rows`` x ``cols`` axes laid out to fit their labels."""
    return _pyplot().subplots(rows, cols, figsize=figsize, layout="constrained", **kwargs)


def _finish(ax, title=None, xlabel="t (s)", ylabel=None, legend=True):
    """The set-up every axes of the figures shares: a light grid, labels, small legend."""
    if title:
        ax.set_title(title)
    if xlabel:
        ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    if legend:
        ax.legend(fontsize=8, **({} if legend is True else {"loc": legend}))
    ax.grid(alpha=0.3)


def _save(fig, path: Path) -> Path:
    """Write ``fig`` as PNG (no software name in it, so the bytes depend on the data
    only), atomically, and close it."""
    try:
        with atomic_path(path, suffix=".png.tmp") as tmp:
            fig.savefig(tmp, format="png", dpi=80, metadata={"Software": None})
    finally:
        _pyplot().close(fig)
    return path


def _fig2_deflection(results, path: Path) -> Path:
    """Fig. 2: the deflections over depth and time, without control and with the AFFTC."""
    return plot_deflection([("no control", _Series(results["none/paper"])),
                            ("AFFTC", _Series(results["afftc/paper"]))], path)


def _fig3_command_force(results, path: Path) -> Path:
    """Fig. 3: command w and force u of the AFFTC, the whole run and a few steps of it,
    with the force of the variant without backlash inverse."""
    base, noinv = results["afftc/paper"], results["afftc_no_inverse/paper"]
    t = base["time"]
    fig, axes = _figure(2, (12, 8), rows=3, sharex="col")
    start, end = ZOOM
    zoom = (t >= start) & (t <= end)
    for row, j in enumerate(DIRECTIONS):
        w, u = _col(base, f"controller.command_{j}"), _col(base, f"actuator.force_{j}")
        axes[row, 0].plot(t, w, lw=0.4, color="0.6", label="command w")
        axes[row, 0].plot(t, u, lw=0.8, color="C0", label="force u")
        axes[row, 1].step(t[zoom], w[zoom], lw=0.8, color="0.6", where="post",
                          label="command w")
        axes[row, 1].step(t[zoom], u[zoom], lw=1.2, color="C0", where="post",
                          label="force u (AFFTC)")
        axes[row, 1].step(t[zoom], _col(noinv, f"actuator.force_{j}")[zoom], lw=1.0,
                          color="C3", where="post", label="force u (no inverse)")
        last = row == len(DIRECTIONS) - 1
        for ax in axes[row]:
            _finish(ax, xlabel="t (s)" if last else None, ylabel=f"direction {j} (N)",
                    legend="upper right" if row == 0 else False)
    axes[0, 0].set_title("AFFTC, whole run")
    axes[0, 1].set_title(f"t = {start:g} to {end:g} s: the command jumps across the gap")
    return _save(fig, path)


def _decay_figure(results, values, path: Path) -> Path:
    """The decay law of claim 3: d^(2/3) against the predicted line, and ln d."""
    fig, axes = _figure(2, (12, 4.2))
    from matplotlib import ticker  # after _figure: matplotlib is the optional plots extra
    for phi, label, colour in (("paper", "with the current", "C0"), ("nocur", "Φ = 0", "C1")):
        res = results[f"afftc/{phi}"]
        d = _col(res, "plant.tip_d")
        axes[0].plot(res["time"], np.abs(d) ** (2 / 3), color=colour, lw=1.5,
                     label=f"measured, {label}")
        axes[1].semilogy(res["time"], np.abs(d), color=colour, lw=1.5, label=label)
    base = results["afftc/paper"]
    t = base["time"]
    dec = _decay(base, values, 5.0)
    d0 = values["plant"]["initial_tip_offset"] ** (2 / 3)
    axes[0].plot(t, d0 - dec["pred"] * t, "k--", lw=1,
                 label="predicted slope -(2/3)(k_r/c)^(1/3)")
    axes[0].axhline(0.5 ** (2 / 3), color="0.5", lw=0.8, ls=":", label="band 0.5 m")
    axes[0].set_ylim(0, None)
    _finish(axes[0], "cubic damper: d^(2/3) falls linearly", ylabel="|tip_d|^(2/3)  (m^(2/3))")
    axes[1].axhline(0.5, color="0.5", lw=0.8, ls=":")
    # ticks 0.5, 1, 2, 3 in plain numbers (not 6×10⁻¹), one of them at the band
    axes[1].yaxis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 3.0, 5.0)))
    axes[1].yaxis.set_major_formatter(ticker.FormatStrFormatter("%g"))
    axes[1].yaxis.set_minor_formatter(ticker.NullFormatter())
    _finish(axes[1], "not an exponential: ln d is curved", ylabel="|tip_d| (m), log scale")
    return _save(fig, path)


def _estimates_figure(results, values, path: Path) -> Path:
    """The estimates: q̂_d on its quasi-static value, θ̂ in its box, tip_d with q̂ held."""
    base = results["afftc/paper"]
    t = base["time"]
    fig, axes = _figure(3, (14, 4.2))
    law = _law_terms(base, values)
    gamma = values["controller"]["gamma_d"]
    axes[0].plot(law["t"], gamma * law["s"][:, 0] * law["y"][:, 0], color="0.7", lw=0.5,
                 label="γ s Υ (its quasi-static value)")
    axes[0].plot(t, _col(base, "controller.q_hat_d"), lw=1.5, label="q̂_d")
    axes[0].axhline(1.0 / values["actuator"]["effectiveness_d"], color="C3", lw=0.8,
                    ls=":", label="1/η")
    axes[0].set_ylim(0, 2.5)
    _finish(axes[0], "q̂ is the loop gain", ylabel="q̂_d (no unit)")
    c = values["controller"]
    for name, box, colour in (("rho_hat", "slope", "C0"), ("gap_right_hat", "gap_right", "C1"),
                              ("gap_left_hat", "gap_left", "C2")):
        for j, style in (("d", "-"), ("f", ":")):
            lo, hi = c[f"{box}_min_{j}"], c[f"{box}_max_{j}"]
            x = _col(base, f"controller.{name}_{j}")
            axes[1].plot(t, (x - lo) / (hi - lo), style, color=colour, lw=1.3,
                         label=f"{name}_{j}")
    axes[1].set_ylim(-0.05, 1.05)
    axes[1].set_xscale("symlog", linthresh=1.0)
    axes[1].set_xlim(0.0, t[-1])   # the run starts at 0: no empty negative half
    _finish(axes[1], "θ̂ runs to a corner of its box", xlabel="t (s), linear to 1 s, then log",
            ylabel="position in the box (0 = lower face, 1 = upper)", legend="center")
    axes[2].plot(t, _col(base, "plant.tip_d"), color="k", lw=1.5, label="q̂ adaptive")
    for q, colour in zip(HELD_Q, ("C3", "C1", "C2")):
        res = results[f"held_q{q:g}/paper"]
        axes[2].plot(res["time"], _col(res, "plant.tip_d"), color=colour, lw=1.0,
                     label=f"q̂ held at {q:g}")
    axes[2].axhline(0.5, color="0.5", lw=0.8, ls=":")
    _finish(axes[2], "holding q̂ (with the current)", ylabel="tip_d (m)")
    return _save(fig, path)


@plain_text
def write_figures(results: dict, values: dict, out_dir: Path) -> dict[str, Path]:
    """The four figures of the document, from the runs, into ``out_dir`` (``FIGURES``)."""
    paths = {k: out_dir / v for k, v in FIGURES.items()}
    _pyplot().rcParams["svg.hashsalt"] = "riser"
    _fig2_deflection(results, paths["fig2"])
    _fig3_command_force(results, paths["fig3"])
    _decay_figure(results, values, paths["decay"])
    _estimates_figure(results, values, paths["estimates"])
    return paths


# -- the command -------------------------------------------------------------------------

MAX_TUNED_BYTES = 1 << 20  # a tuning result is a few hundred bytes
#: the fields of a tuning result the document uses, and their types
TUNED_FIELDS = {"parameters": dict, "objective": (int, float),
                "reference_objective": (int, float), "evaluations": int, "command": str,
                "note": str}


def read_tuned(path: Path) -> dict | None:
    """The tuning result ``path`` (written by ``riser-cosim tune``), or None if there is
    none; a UserError naming the file and its first fault when it is not one."""
    path = Path(path)
    if not path.exists():
        return None
    text = read_text(path, "tuning result", MAX_TUNED_BYTES)
    try:
        data = json.loads(text)
    except ValueError as error:
        where = (f" at line {error.lineno} column {error.colno}"
                 if isinstance(error, json.JSONDecodeError) else "")
        raise UserError(f"{path}: not a tuning result of riser-cosim tune (not valid JSON"
                        f"{where})") from None
    fault = _tuned_fault(data)
    if fault:
        raise UserError(f"{path}: not a tuning result of riser-cosim tune ({fault})")
    return data


def _tuned_fault(data) -> str | None:
    """What keeps ``data`` from being a tuning result, or None."""
    if not isinstance(data, dict):
        return "not a JSON object"
    for field, kind in TUNED_FIELDS.items():
        value = data.get(field)
        if value is None or isinstance(value, bool) or not isinstance(value, kind):
            return f"no valid {field!r}"
    for name, value in data["parameters"].items():
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value)):
            return f"parameter {name!r}: {value!r} is not a finite number"
    return None


#: the controllers whose tuning results (``tune_<name>.json``) the document reads
TUNED = ("afftc", "pd")


def output_files(out_dir: Path, plots: bool = True) -> list[tuple[str, Path]]:
    """(label, path) of every file :func:`make` writes into ``out_dir``."""
    out_dir = Path(out_dir)
    files = [("paper: the figure", out_dir / name) for name in FIGURES.values()] if plots else []
    return [*files, ("paper: the data", out_dir / DATA_FILE),
            ("paper: the document", out_dir / DOCUMENT)]


def input_files(systems, out_dir: Path) -> list[Path]:
    """Every file :func:`make` reads: each system's description, parameter sets and
    FMUs, the shipped scenarios and the tuning results in ``out_dir``."""
    files = [Path(out_dir) / f"tune_{name}.json" for name in TUNED]
    files += shipped_scenarios().values()
    for system in systems:
        if system.origin:
            files.append(Path(system.origin))
        for comp in system.components:
            files.append(Path(comp.source))
            files += [Path(b.source) for b in comp.bindings if b.source]
    return files


def make(system, out_dir: Path, workers: int | None = None, build: bool = True,
         plots: bool = True, say=print) -> dict[str, Path]:
    """Run everything, write paper_data.json, paper.md and the figures into out_dir.
    Every output is checked against every input before the first run."""
    from ..cosim import Simulation, Settings

    from .runs import controller_system, parameter_values

    started = time.perf_counter()
    out_dir = Path(out_dir)
    outputs = output_files(out_dir, plots)
    check_outputs(outputs, input_files([system], out_dir))
    ensure_folder(out_dir)
    systems = {v: controller_system(system, v, build=build, say=say) for v in VARIANTS}
    check_outputs(outputs, input_files([system, *systems.values()], out_dir))
    sim = Simulation(systems["afftc"], Settings())
    values = parameter_values(sim)
    tuned = {name: read_tuned(out_dir / f"tune_{name}.json") for name in TUNED}
    job_list = jobs(values, tuned)
    where = "this process" if workers == 0 else "a local Dask cluster"
    say(f"riser-cosim: paper: {len(job_list)} runs on {where}")
    from .runs import require_ok

    results = run_jobs(systems, job_list, workers=workers)
    require_ok(results)
    settings = {"stop": float(sim.stop), "step": float(sim.h), "band": BAND,
                "phi0": f"Φ = {NO_CURRENT[0][2]}",
                "window": WINDOW, "runs": len(job_list),
                "where": "one process" if workers == 0 else "a local Dask cluster",
                "seconds": 0.0}
    data = analyse(results, values, tuned, settings)
    paths = {}
    if plots:
        paths.update(write_figures(results, values, out_dir))
    data["settings"]["seconds"] = time.perf_counter() - started
    paths["data"] = out_dir / DATA_FILE
    write_text(paths["data"], json.dumps(data, indent=1, sort_keys=True) + "\n")
    paths["document"] = out_dir / DOCUMENT
    write_text(paths["document"], render(data))
    return paths


def strip_timing(text: str) -> str:
    """The document without its timing lines (the one part that differs between runs)."""
    return "\n".join(line for line in text.splitlines()
                     if not line.startswith(TIMING_PREFIX)) + "\n"


__all__ = ["analyse", "jobs", "make", "render", "rerender", "strip_timing"]
