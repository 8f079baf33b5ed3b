"""``riser-cosim paper``: the paper reproduction regenerated from runs.

:func:`jobs` lists every run the document needs, :func:`analyse` turns their results
into one plain dict of numbers (``paper_data.json``), :func:`render` writes the document
(``paper.md``) from that dict alone, and :func:`write_figures` draws the figures from the
runs. So every number of the document comes from a run: the template holds none (the
tests render it with every number replaced and find no digit outside equation, figure and
file names), and the committed document is what the command writes.

Time alignment of the controller's columns (``fmus/controller_slave.py``): the row at
t_{k+1} holds the command, π, π̇ and s of the law evaluated at t_k (from the measurements
of row k and the estimates of row k) and the estimates already advanced to t_{k+1}.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from controller.fuzzy import fuzzy_basis_of_sum
from plant.reference import GAMMA_GAIN

from ..cosim.files import write_text
from . import shipped_scenarios
from .metrics import BAND, WINDOW, chattering_index, max_abs_last
from .plot import plot_deflection
from .report import HEADINGS, format_cell
from .runs import Job, run_jobs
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
            out.append(Job(f"{v}/{phi}", v, extra, keep=keep))
        for p in SMALL_P:
            out.append(Job(f"afftc_P{p}/{phi}", "afftc", extra + _per_dir("P", p)))
        out.append(Job(f"theta_true/{phi}", "afftc", extra + _true_theta_box(values),
                       keep=TIPS + ("controller.",)))
        for q in HELD_Q:
            out.append(Job(f"held_q{q:g}/{phi}", "afftc", extra, hold_q=q, keep=TIPS))
        for key, params, step in _sensitivity_cases(values):
            out.append(Job(f"sens:{key}/{phi}", "afftc", extra + params, step=step))
    out.append(Job("in_process/paper", "afftc", (), in_process=True, keep=TIPS))
    for k in K_SCAN:
        out.append(Job(f"k_scan{k}", "afftc", (("controller", "k_d", k),
                                               ("controller", "k_e", k))))
    for label, scen, extra in scenario_cases():
        for name, variant, params in _controllers(tuned):
            key = f"faults:{label}:{name}"
            if scen is None and not params and variant in ("afftc", "pd"):
                continue   # the same runs as above
            out.append(Job(key, variant, extra + params, scenario=scen))
    return out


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
        m = results[f"held_q{qv:g}/{phi}"]["metrics"]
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
    th_true = results[f"theta_true/{phi}"]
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
            "chatter": {k: _triple([results[f"{k}/{phi}"]["metrics"][f"chattering_{j}"]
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
                [(v, f"{v}/{phi}") for v in VARIANTS]
                + [(f"afftc (P = {p})", f"afftc_P{p}/{phi}") for p in SMALL_P])]
    base, nocur = results["afftc/paper"], results["afftc/nocur"]
    claims = data["claims"]
    claims["no_control"] = {phi: _no_control(results[f"none/{phi}"])
                            for phi in ("paper", "nocur")}
    claims["headline"] = {"paper": _headline(base), "nocur": _headline(nocur)}
    claims["decay"] = {"paper": _decay(base, values, 5.0), "nocur": _decay(nocur, values, 5.0)}
    claims["qhat"] = {"paper": _qhat(base, results, values, "paper"),
                      "nocur": _qhat(nocur, results, values, "nocur")}
    claims["theta"] = {"paper": _theta(base, results, values, "paper"),
                       "nocur": _theta(nocur, results, values, "nocur")}
    claims["smoothing"] = {"paper": _smoothing(base, values), "nocur": _smoothing(nocur, values)}
    claims["terms"] = {"paper": _terms(base, values), "nocur": _terms(nocur, values)}
    ip, cs = results["in_process/paper"], base
    claims["in_process_check"] = max(
        float(np.max(np.abs(_col(ip, RISER.tip(j)) - _col(cs, RISER.tip(j)))))
        for j in DIRECTIONS)
    sens = []
    for key, _, step in _sensitivity_cases(values):
        sens.append({"key": key, "step": step,
                     **{phi: _metric_row(results[f"sens:{key}/{phi}"])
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
        m = results[f"k_scan{k_text}"]["metrics"]
        cubic = decay["eta"] / decay["rho_hat"] * decay["gamma"] * (2.0 * k) ** 2
        slope = (2.0 / 3.0) * (decay["spring"] / cubic) ** (1.0 / 3.0)
        rows.append({"k": k, "metrics": _metric_row(results[f"k_scan{k_text}"]),
                     "predicted": float((decay["d0"] ** (2 / 3) - decay["band"] ** (2 / 3))
                                        / slope),
                     "settles_all": all(math.isfinite(m[f"settling_{j}"])
                                        for j in DIRECTIONS)})
    return rows


def _faults(results, tuned):
    rows = []
    for label, _, _ in scenario_cases():
        for name, variant, _ in _controllers(tuned):
            key = f"faults:{label}:{name}"
            if key not in results:
                phi = "paper" if label == "paper" else "nocur"
                key = f"{variant}/{phi}"
            rows.append({"scenario": label, "controller": name,
                         "metrics": _metric_row(results[key])})
    return rows


# -- the document ------------------------------------------------------------------------

def _n(x, spec=".3g") -> str:
    """A number of the document (the only way numbers get into it)."""
    if isinstance(x, float) and math.isinf(x):
        return "never"
    return format(x, spec)


def _ns(xs, spec=".3g", sep=" / ") -> str:
    return sep.join(_n(x, spec) for x in xs)


def _pct(x, spec=".3g") -> str:
    return _n(100.0 * x, spec) + " %"


def _headings(s) -> list[tuple[str, str, str]]:
    """The metrics of the comparison report (``report.HEADINGS``), titled with the run's
    window and band."""
    titles = {"max_tip_last20": f"max abs tip, last {_n(s['window'], 'g')} s (m)",
              "settling": f"settling into {_n(s['band'], 'g')} m (s)"}
    return [(key, titles.get(key, title), pattern) for key, title, pattern in HEADINGS]


def _metrics_table(rows: list, s: dict) -> list[str]:
    heads = _headings(s)
    head = ["variant"] + [f"{title}, d / e / f" for _, title, _ in heads]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        m = row["metrics"]
        cells = [row["label"]] + [" / ".join(_cell(m[f"{key}_{j}"], pattern)
                                             for j in DIRECTIONS)
                                  for key, _, pattern in heads]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _variant(data, phi, label):
    return next(row["metrics"] for row in data["metrics"][phi] if row["label"] == label)


def _cell(value, pattern):
    if math.isinf(value) or math.isnan(value):
        return format_cell(value, pattern)
    return _n(value, pattern[2:-1])


def render(data: dict) -> str:
    s = data["settings"]
    P0 = s["phi0"]  # noqa: N806
    L = []  # noqa: N806 (the lines of the document)
    add = L.append
    add("# The paper's results, reproduced from runs")
    add("")
    add("Written by `riser-cosim paper` from its own runs (nothing here is typed by hand; "
        "the numbers are also in `paper_data.json`). The paper scenario: `ssp/riser/"
        f"paper.ssv`, {_n(s['stop'], 'g')} s at a communication step of "
        f"{_n(s['step'], 'g')} s, Gauss-Seidel. \"{P0}\" is the same without our ocean "
        "current (the paper gives Φ only by reference, so this is the case an independent "
        "implementation can check). Values are d / e / f unless said otherwise; "
        f"settling is the first time after which |tip| stays within {_n(s['band'], 'g')} m.")
    add("")
    add("## Figures 2 and 3")
    add("")
    add(f"![Fig. 2 analogue]({FIGURES['fig2']})")
    add("")
    add("The analogue of the paper's Fig. 2: the deflections d, e, f over depth and time "
        "without control and with the AFFTC (paper scenario).")
    add("")
    add(f"![Fig. 3 analogue]({FIGURES['fig3']})")
    add("")
    add("The analogue of Fig. 3: command w and force u of the AFFTC over the run (left) and "
        "over a few seconds in the middle (right), with the force of the variant without "
        "backlash inverse for comparison.")
    add("")
    add("## Metrics, with and without the current")
    add("")
    for phi, title in (("paper", "Paper scenario (with our ocean current)"),
                       ("nocur", s["phi0"])):
        add(f"{title}:")
        add("")
        L.extend(_metrics_table(data["metrics"][phi], s))
        add("")
    add("## The paper's claims, checked against the monitors")
    add("")
    _render_claims(add, data)
    add("## Sensitivity to the choices the paper leaves open")
    add("")
    _render_sensitivity(add, data)
    add("## Tuned gains against the paper's, under faults")
    add("")
    _render_faults(add, data)
    add("## How this was made")
    add("")
    add(f"`riser-cosim paper` ran {_n(s['runs'], 'd')} co-simulations and in-process "
        f"loops on {s['where']}.")
    add("")
    add(f"{TIMING_PREFIX} {_n(s['seconds'], '.0f')} s.")
    return "\n".join(L) + "\n"


def _render_claims(add, data):
    c, s = data["claims"], data["settings"]
    P0, W, B = s["phi0"], _n(s["window"], "g"), _n(s["band"], "g")  # noqa: N806
    nc = c["no_control"]
    d0 = _n(data["values"]["initial_tip_offset"], "g")
    add(f"**1. Without control the tip keeps swinging at about {d0} m and slowly grows** "
        f"(Fig. 2). Max |tip| in the first and the last {W} s: "
        + "; ".join(f"{j}: {_n(nc['paper'][j]['first'])} → {_n(nc['paper'][j]['last'])} m"
                    for j in DIRECTIONS)
        + f" ({P0}: " + "; ".join(f"{j}: {_n(nc['nocur'][j]['first'])} → "
                                  f"{_n(nc['nocur'][j]['last'])} m" for j in DIRECTIONS)
        + f"). Holds. Mechanism: Γ's +{_n(c['decay']['paper']['gamma_gain'], 'g')} d_t term of "
        "Assumption 2 is a negative damping.")
    add("")
    mp, mn = _variant(data, "paper", "afftc"), _variant(data, "nocur", "afftc")
    h, hn = c["headline"]["paper"], c["headline"]["nocur"]
    add("**2. With the AFFTC the deflection converges, the axial offset first.** Axially "
        f"the tip is inside the band from {_n(mp['settling_f'], '.1f')} s "
        f"({P0}: {_n(mn['settling_f'], '.1f')} s). Transversely, with the current, the "
        f"tip falls from {_n(data['values']['initial_tip_offset'], 'g')} m to "
        f"{_n(h['end'])} m at {_n(h['end_t'], 'g')} s and never enters the band; the "
        f"maximum over the last {W} s, {_n(h['max_last'])} m, is its value at "
        f"{_n(h['max_at'], 'g')} s (the decay is monotone), not the end value. With {P0} "
        f"it enters the band at {_n(mn['settling_d'], '.1f')} s, "
        f"{_n(s['stop'] - mn['settling_d'], '.2g')} s before the end (max over the last "
        f"{W} s {_n(hn['max_last'])} m, {_n(hn['end'])} m at the end). So the headline "
        f"\"converges\" holds; \"inside {B} m within {_n(s['stop'], 'g')} s\" depends on Φ.")
    add("")
    d, dn = c["decay"]["paper"], c["decay"]["nocur"]
    add("**3. The transverse decay is a cubic damper: d^(2/3) falls linearly in time.** "
        "Measured tip_d, and tip_d^(2/3), with the current:")
    add("")
    add("| t (s) | tip_d (m) | tip_d^(2/3) |")
    add("|---|---|---|")
    for ts, x, u in d["samples"]:
        add(f"| {_n(ts, 'g')} | {_n(x, '.4g')} | {_n(u, '.4g')} |")
    add("")
    add(f"A straight line fits d^(2/3) from {_n(d['fit_from'], 'g')} s on with slope "
        f"{_n(d['slope'], '.3g')} /s and largest residual {_n(d['max_resid'], '.2g')} "
        f"(of a range of {_n(d['range'], '.3g')}); {P0}: {_n(dn['slope'], '.3g')} /s, "
        f"residual {_n(dn['max_resid'], '.2g')}. An exponential fits worse: ln d has "
        f"time constant {_n(d['log_tau'], '.3g')} s with residuals up to "
        f"{_n(d['log_resid'], '.2g')} (of {_n(d['log_range'], '.3g')}), so the \"time "
        "constant\" is only an average over a decay that speeds up in log terms.")
    add("")
    add("Mechanism, each step checked on the monitors (medians over the middle of the run): "
        f"q̂ sits on its quasi-static value γ s Υ (q̂ / (γ s Υ) = {_n(d['q_over_gsy'], '.4g')}; "
        "the unit leakage of eq. (37) relaxes at unit rate), Υ is the damping term "
        f"(Υ / (2k d_t) = {_n(d['y_over_2kv'], '.4g')}), and s ≈ d_t "
        f"(s / d_t = {_n(d['s_over_v'], '.3g')}). So π = -q̂ Υ ≈ -γ (2k)² d_t³: a cubic "
        "damper. The force follows the going-down branch of the backlash: a least-squares "
        f"fit gives u = {_n(d['force_slope'], '.4g')} π {_n(d['force_offset'], '+.3g')} N "
        f"against the model η/ρ̂ = {_n(d['model_slope'], '.4g')} and "
        f"η(θ̂₃/ρ̂ - B_l) = {_n(d['model_offset'], '.3g')} N. With the vessel overdamped "
        "(m d_tt negligible), c |d_t|³ = k_r d with c = (η/ρ̂) γ (2k)² = "
        f"{_n(d['cubic'], '.3g')} N s³/m³, hence d/dt d^(2/3) = -(2/3)(k_r/c)^(1/3), a "
        f"constant. Predicted slope with the spring the vessel sees, k_r = "
        f"(1 - {_n(d['uncertainty'], 'g')}) T/L - {_n(d['gamma_gain'], 'g')} = "
        f"{_n(d['spring'], '.4g')} N/m (Θ removes a share of T d_z, Γ adds its d term): "
        f"**{_n(d['pred'], '.3g')} /s** (with T/L alone {_n(d['pred_tl'], '.3g')} /s), "
        f"against {_n(d['slope'], '.3g')} /s measured with the current and "
        f"{_n(dn['slope'], '.3g')} /s at {P0}. The same law predicts settling into the "
        f"band at {_n(d['pred_settling'], '.3g')} s when nothing else pushes the vessel.")
    add("")
    add(f"![The decay law]({FIGURES['decay']})")
    add("")
    q, qn = c["qhat"]["paper"], c["qhat"]["nocur"]
    add("**4. q̂ is the loop gain** (not an estimate of 1/η = "
        f"{_n(q['inverse_eta'], 'g')}): q̂_d = "
        + ", ".join(f"{_n(v, '.3g')} at {_n(ts, 'g')} s" for ts, v in q["samples"])
        + f"; axially q̂_f peaks at {_n(q['f_peak'], '.3g')} ({_n(q['f_peak_t'], 'g')} s) "
        f"and ends at {_n(q['f_end'], '.2g')}. No parameter can hold q̂ (γ must be positive, "
        "and the unit leakage pulls q̂ to γ s Υ whatever its start), so the runs below hold "
        "it in an in-process loop of the same cores (which reproduces the co-simulation to "
        f"{_n(c['in_process_check'], '.1e')} m). Max |tip_d| over the last {W} s and "
        "settling with q̂ held:")
    add("")
    add(f"| q̂ held at | with the current: max \\|tip_d\\| (m), settling d (s) | {P0} | "
        "linear damper: τ = (η/ρ̂) q̂ 2k / k_r (s), d₀ e^(-t/τ) at the window start (m) |")
    add("|---|---|---|---|")
    for a, b in zip(q["held"], qn["held"]):
        add(f"| {_n(a['q'], 'g')} | {_n(a['max_tip'])}, {_n(a['settling'], '.1f')} | "
            f"{_n(b['max_tip'])}, {_n(b['settling'], '.1f')} | {_n(a['tau'], '.3g')}, "
            f"{_n(a['linear'], '.2g')} |")
    add("")
    add(f"![The estimates]({FIGURES['estimates']})")
    add("")
    add("The estimates over the run: q̂_d on its quasi-static value (left), θ̂ in its box "
        "(middle; d solid, f dotted), and tip_d with q̂ held (right).")
    add("")
    add("With q̂ held the law is a linear damper, and a smaller q̂ settles sooner; the "
        f"{P0} values follow the linear-damper estimate, with the current a residual offset "
        "remains. The adaptation of q̂ is what makes the damper cubic.")
    add("")
    th, thn = c["theta"]["paper"], c["theta"]["nocur"]
    ch, chn = th["chatter"], thn["chatter"]
    st = th["stay"]
    sm, smn = c["smoothing"]["paper"], c["smoothing"]["nocur"]
    add("**5. θ̂ runs to a corner of its box, and the backlash inverse adds chattering.** "
        f"θ̂_d reaches the corner [{_ns(st['d']['corner'], '.3g', ', ')}] of its box "
        f"([{_ns(th['box_lo'], '.3g', ', ')}] to [{_ns(th['box_hi'], '.3g', ', ')}]; true "
        f"[{_ns(th['true'], '.3g', ', ')}]) at {_n(st['d']['reached'], 'g')} s (θ̂_f at "
        f"{_n(st['f']['reached'], 'g')} s). The gap estimates stay on their faces "
        f"{'to the end' if all(st[j]['gaps_stay'] for j in DIRECTIONS) else 'most of the time'}"
        ": the unit leakage -θ̂ of eq. (31) outweighs Δ s ν there. ρ̂ is pushed onto its "
        "lower face by the gradient Δ s w, since s w ≈ -2k q̂ s²/ρ̂, which is never "
        "positive; it leaves the face on the steps where the exact s w is: it sits on the face on "
        f"{_pct(st['d']['share_at'], '.3g')} (d) and {_pct(st['f']['share_at'], '.3g')} (f) "
        "of the steps after, with excursions up to "
        f"{_pct(st['d']['rho_excursion'], '.2g')} (d) and "
        f"{_pct(st['f']['rho_excursion'], '.3g')} (f) of the box width. The estimated gap "
        "width at the corner "
        f"(θ̂₂ - θ̂₃)/θ̂₁ = {_n(th['width_est'], '.3g')} N differs from the true "
        f"{_n(th['width_true'], '.3g')} N, and π̇ changes sign on "
        f"{_pct(th['flips'][0])} (d) and {_pct(th['flips'][2])} (f) of the steps, so at each "
        "flip the command jumps across the gap and overshoots it. Chattering index "
        "(N/s):")
    add("")
    add(f"| inverse | with the current | {P0} |")
    add("|---|---|---|")
    for key, label in (("afftc", f"smooth (paper, P = {_n(sm['P'][0], 'g')}), θ̂ adaptive"),
                       ("afftc_nonsmooth", "nonsmooth, θ̂ adaptive"),
                       ("theta_true", "smooth, θ̂ held at the true values"),
                       ("afftc_no_inverse", "none (w = π)")):
        add(f"| {label} | {_ns(ch[key])} | {_ns(chn[key])} |")
    add("")
    add(f"At P = {_n(sm['P'][0], 'g')} the inverse raises the chattering against no inverse "
        f"({_n(ch['afftc'][0])} against {_n(ch['afftc_no_inverse'][0])} N/s, d). With θ̂ at "
        f"the true values the index falls to about the no-inverse level only at {P0} "
        f"({_n(chn['theta_true'][0])} against {_n(chn['afftc_no_inverse'][0])} N/s); with "
        f"the current it stays at {_n(ch['theta_true'][0])} N/s, which is η TV(π)/ρ "
        f"= {_n(th['eta_tv_pi_true'][0])} N/s: a perfect inverse passes π's own chatter "
        "through, which the gap absorbs when there is no inverse. (With θ̂ true the tip "
        f"ends at {_ns(th['true_tip'])} m over the last {W} s, settling "
        f"{_ns(th['true_settling'], '.1f')} s.)")
    add("")
    sm, smn = c["smoothing"]["paper"], c["smoothing"]["nocur"]
    add("**6. The smooth inverse does not smooth at the paper's P.** π̇ is in N/s: the "
        f"median |π̇| over the run is {_ns(sm['median_rate'])} N/s ({P0}: "
        f"{_ns(smn['median_rate'])}), so with P = {_n(sm['P'][0], 'g')} s/N, "
        f"|tanh(P π̇)| < {_n(sm['tanh_level'], 'g')} on only "
        f"{_ns([100 * x for x in sm['share_smooth']], '.2g')} % of the steps: G_r is a "
        "step, and the smooth and nonsmooth inverses give the same chattering "
        f"({_n(ch['afftc'][0])} and {_n(ch['afftc_nonsmooth'][0])} N/s, d). The metrics "
        "table shows what a smaller P does.")
    add("")
    t, tn = c["terms"]["paper"], c["terms"]["nocur"]
    add("**7. Which terms of the law carry the control** (eqs. (24)-(27), recomputed from "
        "the recorded inputs and estimates; the recomputed π equals the recorded one to "
        f"{_n(t['check'], '.1e')} relative). RMS of each term of π = -q̂ Υ:")
    add("")
    add("| term | share of π (RMS) | its share of the command w (RMS of term/ρ̂) | "
        f"peak \\|term\\| / peak \\|π\\| | {P0}: share of π |")
    add("|---|---|---|---|---|")
    for key, label in (("robust", "robust s σ̂²/√(s²σ̂² + r²)"),
                       ("fuzzy", "fuzzy Λ̂ s/(4ι εᵀε)"),
                       ("inertia", "inertia m c_π L j_zt"),
                       ("damping", "damping 2k j_t")):
        add(f"| {label} | {_ns(t[key]['of_pi'])} | {_ns(t[key]['of_command'])} | "
            f"{_ns(t[key]['peak'])} | {_ns(tn[key]['of_pi'])} |")
    add("")
    add(f"The damping term 2k j_t carries the control; the inertia term adds "
        f"{_pct(t['inertia']['of_pi'][0], '.2g')} (d). The robust term stays near "
        f"{_n(t['robust']['of_pi'][0], '.1e')} of π because σ̂ follows s (eq. (34)), a "
        "velocity, and the fuzzy term is numerically inert: Λ̂ stays at most "
        f"{_ns(t['lambda_max'], '.2g')}, a share of about "
        f"{_n(t['fuzzy']['of_pi'][0], '.0e')} (d) of π. So the \"fuzzy\" of AFFTC does no "
        "work in this scenario. Of the command, π/ρ̂ makes "
        f"{_ns(t['pi_part'], '.2g')} and the inverse's gap offset (θ̂₂ G_r + θ̂₃ G_l)/θ̂₁ "
        f"{_ns(t['inverse_part'], '.2g')} (RMS shares; they overlap, so they need not add "
        "to one).")
    add("")
    noinv = _variant(data, "paper", "afftc_no_inverse")
    add("**8. The inverse matters axially:** without it the axial residual over the last "
        f"{W} s is {_n(noinv['max_tip_last20_f'])} m instead of {_n(mp['max_tip_last20_f'])} "
        "m.")
    add("")


def _render_sensitivity(add, data):
    s = data["settings"]
    P0, W = s["phi0"], _n(s["window"], "g")  # noqa: N806
    add(f"Max |tip| over the last {W} s (d, f; m), settling (d, f; s) and chattering index "
        f"(d, f; N/s) of the AFFTC, with the current and at {P0}. Φ itself is the pair of "
        "columns.")
    add("")
    add("| change | current: max \\|tip\\| d, f | settling d, f | chattering d, f | "
        f"{s['phi0']}: max \\|tip\\| d, f | settling d, f | chattering d, f |")
    add("|---|---|---|---|---|---|---|")
    rows = [{"key": "baseline (paper choices)", "paper": _variant(data, "paper", "afftc"),
             "nocur": _variant(data, "nocur", "afftc")}] + data["sensitivity"]
    for row in rows:
        cells = [row["key"]]
        for phi in ("paper", "nocur"):
            m = row[phi]
            cells += [f"{_n(m['max_tip_last20_d'])}, {_n(m['max_tip_last20_f'])}",
                      f"{_n(m['settling_d'], '.1f')}, {_n(m['settling_f'], '.1f')}",
                      f"{_n(m['chattering_d'])}, {_n(m['chattering_f'])}"]
        add("| " + " | ".join(cells) + " |")
    add("")
    add("Keys: `step h` is the communication step; `exact adaptation` integrates the "
        "adaptive laws exactly over each step (`controller.adaptive_integration = 1`) "
        "instead of forward Euler; `r_decay` sets r(t) = e^(-r_decay t) (`r_decay = 0`: "
        "`r ≡ 1`); `q0` is the initial q̂ in every direction; `theta0 upper corner` starts θ̂ at the "
        "upper bounds of ρ̂ and θ̂₂ and the lower bound of θ̂₃.")
    add("")
    steps = [row for row in data["sensitivity"] if row["step"] is not None]
    coarse, fine = steps[0], steps[-1]
    base_p = _variant(data, "paper", "afftc")
    base_n = _variant(data, "nocur", "afftc")
    add("What changes a conclusion: **Φ** (with the current the transverse tip never "
        f"enters the band; at {P0} it does at {_n(base_n['settling_d'], '.1f')} s), and "
        f"for the chattering index **the communication step at {s['phi0']}** "
        f"({_n(coarse['nocur']['chattering_d'])}, "
        f"{_n(base_n['chattering_d'])} and "
        f"{_n(fine['nocur']['chattering_d'])} N/s at h = {_n(coarse['step'], 'g')}, "
        f"{_n(data['settings']['step'], 'g')} and {_n(fine['step'], 'g')} s: it grows like "
        "1/h, a per-step switching of the discrete-time loop rather than a physical "
        "frequency, so an index in N/s is a property of the step as much as of the law; "
        "with the current it moves only from "
        f"{_n(coarse['paper']['chattering_d'])} to "
        f"{_n(fine['paper']['chattering_d'])} N/s). The tip and the settling do not move "
        "with the step, the integrator of the adaptive laws, r(t) or the initial "
        f"estimates (baseline {_n(base_p['max_tip_last20_d'])} m): the initial estimates "
        "are forgotten within about a second (unit leakage), and r(t) enters only the "
        "robust term, which is negligible (the terms of the law above).")
    add("")


def _render_faults(add, data):
    tuned = data["tuned"]
    v = data["values"]
    W = _n(data["settings"]["window"], "g")  # noqa: N806
    add("A comparison of the paper's AFFTC gains against a tuned PD says little, so "
        "both controllers were tuned against the same objective with `riser-cosim tune` "
        "(commands below) in the paper scenario, and then run in every shipped fault "
        "scenario (`ssp/riser/scenarios/`, each starting from a healthy actuator).")
    add("")
    add("| controller | gains |")
    add("|---|---|")
    add(f"| afftc (paper gains) | k = {_ns(v['k'], '.3g')}, γ = {_ns(v['gamma'], '.3g')} |")
    add(f"| pd (our design) | Kp = {_ns(v['Kp'], '.4g')}, Kd = {_ns(v['Kd'], '.4g')} |")
    for name in ("afftc", "pd"):
        t = tuned.get(name)
        if t:
            gains = ", ".join(f"{n} = {_n(x, '.4g')}" for n, x in t["parameters"].items())
            add(f"| {name} (tuned) | {gains} (objective {_n(t['objective'], '.4g')} against "
                f"{_n(t['reference_objective'], '.4g')} at the defaults) |")
    add("")
    if not all(tuned.get(n) for n in ("afftc", "pd")):
        add("(A tuned controller is missing: run the `tune` commands below with "
            "`--out` into this folder, then `riser-cosim paper` again.)")
        add("")
    add(f"| scenario | controller | max \\|tip\\|, last {W} s (m), d / e / f | settling (s), "
        "d / e / f | peak force (N), d / e / f | RMS force (N), d / e / f | chattering "
        "(N/s), d / e / f |")
    add("|---|---|---|---|---|---|---|")
    for row in data["faults"]:
        m = row["metrics"]
        cells = [row["scenario"], row["controller"]]
        for key, spec in (("max_tip_last20", ".3g"), ("settling", ".1f"),
                          ("peak_force", ".3g"), ("rms_force", ".3g"),
                          ("chattering", ".3g")):
            cells.append(_ns([m[f"{key}_{j}"] for j in DIRECTIONS], spec))
        add("| " + " | ".join(cells) + " |")
    add("")
    add("Why the paper's AFFTC does not settle, and which gains do: a scan of k_d = k_e "
        "(paper scenario, other gains at the paper's values) against the settling time the "
        "cubic-damper law of claim 3 predicts, (d₀^(2/3) - band^(2/3)) / slope:")
    add("")
    add(f"| k_d = k_e (N s/m) | settling d / e / f (s) | predicted (s) | max \\|tip\\|, "
        f"last {W} s, d / f (m) | chattering d (N/s) |")
    add("|---|---|---|---|---|")
    for row in data["k_scan"]:
        m = row["metrics"]
        add(f"| {_n(row['k'], '.3g')} | {_ns([m[f'settling_{j}'] for j in DIRECTIONS], '.1f')} "
            f"| {_n(row['predicted'], '.3g')} | {_n(m['max_tip_last20_d'])} / "
            f"{_n(m['max_tip_last20_f'])} | {_n(m['chattering_d'])} |")
    add("")
    add("A smaller k settles sooner, as predicted, but leaves a larger residual: the law has "
        "no position or integral action, so the current's mean push stays.")
    add("")
    for name in ("afftc", "pd"):
        t = tuned.get(name)
        if t:
            add(f"Tuning the {name}: `{t['command']}`; {_n(t['evaluations'], 'd')} "
                f"co-simulations. {t['note']}")
            add("")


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


def write_figures(results: dict, values: dict, out_dir: Path) -> dict[str, Path]:
    import matplotlib  # optional: the plots extra

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = {k: out_dir / v for k, v in FIGURES.items()}
    plt.rcParams["svg.hashsalt"] = "riser"
    save = {"dpi": 80, "metadata": {"Software": None}}
    plot_deflection([("no control", _Series(results["none/paper"])),
                     ("AFFTC", _Series(results["afftc/paper"]))], paths["fig2"])
    base, noinv = results["afftc/paper"], results["afftc_no_inverse/paper"]
    t = base["time"]
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex="col", layout="constrained")
    zoom = (t >= 100.0) & (t <= 103.0)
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
        for ax in axes[row]:
            ax.set_ylabel(f"direction {j} (N)")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[0, 1].legend(fontsize=8, loc="upper right")
    axes[0, 0].set_title("AFFTC, whole run")
    axes[0, 1].set_title("a few steps in the middle: the command jumps across the gap")
    axes[-1, 0].set_xlabel("t (s)")
    axes[-1, 1].set_xlabel("t (s)")
    fig.savefig(paths["fig3"], **save)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), layout="constrained")
    for phi, label, colour in (("paper", "with the current", "C0"), ("nocur", "Φ = 0", "C1")):
        res = results[f"afftc/{phi}"]
        d = _col(res, "plant.tip_d")
        axes[0].plot(res["time"], np.abs(d) ** (2 / 3), color=colour, lw=1.5,
                     label=f"measured, {label}")
        axes[1].semilogy(res["time"], np.abs(d), color=colour, lw=1.5, label=label)
    dec = _decay(base, values, 5.0)
    d0 = values["plant"]["initial_tip_offset"] ** (2 / 3)
    axes[0].plot(t, d0 - dec["pred"] * t, "k--", lw=1,
                 label="predicted slope -(2/3)(k_r/c)^(1/3)")
    axes[0].axhline(0.5 ** (2 / 3), color="0.5", lw=0.8, ls=":", label="band 0.5 m")
    axes[0].set_ylim(0, None)
    axes[0].set_xlabel("t (s)")
    axes[0].set_ylabel("|tip_d|^(2/3)  (m^(2/3))")
    axes[0].set_title("cubic damper: d^(2/3) falls linearly")
    axes[0].legend(fontsize=8)
    axes[1].axhline(0.5, color="0.5", lw=0.8, ls=":")
    axes[1].set_xlabel("t (s)")
    axes[1].set_ylabel("|tip_d| (m), log scale")
    axes[1].set_title("not an exponential: ln d is curved")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.savefig(paths["decay"], **save)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), layout="constrained")
    law = _law_terms(base, values)
    gamma = values["controller"]["gamma_d"]
    axes[0].plot(law["t"], gamma * law["s"][:, 0] * law["y"][:, 0], color="0.7", lw=0.5,
                 label="γ s Υ (its quasi-static value)")
    axes[0].plot(t, _col(base, "controller.q_hat_d"), lw=1.5, label="q̂_d")
    axes[0].axhline(1.0 / values["actuator"]["effectiveness_d"], color="C3", lw=0.8,
                    ls=":", label="1/η")
    axes[0].set_ylim(0, 2.5)
    axes[0].set_xlabel("t (s)")
    axes[0].set_title("q̂ is the loop gain")
    axes[0].legend(fontsize=8)
    c = values["controller"]
    for name, box, colour in (("rho_hat", "slope", "C0"), ("gap_right_hat", "gap_right", "C1"),
                              ("gap_left_hat", "gap_left", "C2")):
        for j, style in (("d", "-"), ("f", ":")):
            lo, hi = c[f"{box}_min_{j}"], c[f"{box}_max_{j}"]
            x = _col(base, f"controller.{name}_{j}")
            axes[1].plot(t, (x - lo) / (hi - lo), style, color=colour, lw=1.3,
                         label=f"{name}_{j}")
    axes[1].set_ylabel("position in the box (0 = lower face, 1 = upper)")
    axes[1].set_ylim(-0.05, 1.05)
    axes[1].set_xscale("symlog", linthresh=1.0)
    axes[1].set_xlabel("t (s), linear to 1 s, then log")
    axes[1].set_title("θ̂ runs to a corner of its box")
    axes[1].legend(fontsize=8)
    axes[2].plot(t, _col(base, "plant.tip_d"), color="k", lw=1.5, label="q̂ adaptive")
    for q, colour in zip(HELD_Q, ("C3", "C1", "C2")):
        res = results[f"held_q{q:g}/paper"]
        axes[2].plot(res["time"], _col(res, "plant.tip_d"), color=colour, lw=1.0,
                     label=f"q̂ held at {q:g}")
    axes[2].axhline(0.5, color="0.5", lw=0.8, ls=":")
    axes[2].set_xlabel("t (s)")
    axes[2].set_ylabel("tip_d (m)")
    axes[2].set_title("holding q̂ (with the current)")
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.savefig(paths["estimates"], **save)
    plt.close(fig)
    return paths


# -- the command -------------------------------------------------------------------------

def read_tuned(path: Path) -> dict | None:
    path = Path(path)
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def make(system, out_dir: Path, workers: int | None = None, build: bool = True,
         plots: bool = True, say=print) -> dict[str, Path]:
    """Run everything, write paper_data.json, paper.md and the figures into out_dir."""
    from ..cosim import Simulation, Settings

    from .runs import controller_system, parameter_values

    started = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    systems = {v: controller_system(system, v, build=build, say=say) for v in VARIANTS}
    sim = Simulation(systems["afftc"], Settings())
    values = parameter_values(sim)
    tuned = {name: read_tuned(out_dir / f"tune_{name}.json") for name in ("afftc", "pd")}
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


__all__ = ["analyse", "jobs", "make", "render", "strip_timing"]
