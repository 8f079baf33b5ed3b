"""OMSimulator's model exchange systems (../shared/thirdparty/omsimulator): ``dcmotor``
(tests/dcmotor.py: SSP 2.0, a nested system SuT, three model exchange FMUs) and
``pwmtest`` (tests/pwmtest.py: a nested system SCSystem with a model exchange RL
circuit fed by a pulse FMU; its FMUs carry Windows binaries only, so here it is read,
not run).

The scripts' expected output lists the parameters each FMU gets, the stop time (10 s
for dcmotor, set by the script; pwmtest's DefaultExperiment 1 s), the largest step
0.001 s and, for pwmtest, the CVODE tolerance 1e-4; it prints no results. The tests
run the packed systems with those settings and check what the numbers imply: the
parameters read back from the FMUs, dcmotor's steady state and transient against the
linear motor equations, pwmtest's pulse train and the circuit's current against the
exact solution of its equation under the held input.

Each system is run twice: as OMSimulator packs it, and flattened by hand into an SSP
1.0 system of the same FMUs, parameters and connections (the model exchange parts
without the nesting and SSP 2.0)."""
from __future__ import annotations

import zipfile

import fmpy
import numpy as np
import pytest
from scipy.linalg import expm

from omsimulator import OMSIMULATOR, needs_omsimulator, pack, result_block
from ssp.cosim import Settings, Simulation
from ssp.cosim.modelexchange import ModelExchange
from ssp.cosim.observers import Observer
from ssp.description import load_system
from ssp.description.interface import read_interfaces
from typed_systems import write_system

pytestmark = [pytest.mark.integration, needs_omsimulator]

RESOURCES = OMSIMULATOR / "resources"

# the parameter listing of tests/dcmotor.py's expected output
DCMOTOR_PARAMETERS = {
    "edrive_mass": {"inertia.J": 0.002, "damper.d": 0.001},
    "emachine_model": {"resistor.T_ref": 300.15, "resistor.T": 300.15,
                       "resistor.alpha": 0.0, "inductor.L": 0.001, "emf.k": 0.1,
                       "resistor.R": 0.5},
    "stimuli_model": {"Voltage_step.offset": 0.0, "Voltage_step.startTime": 0.0,
                      "Voltage_step.height": 12.0, "MLoad.k": -0.5},
}
# and of tests/pwmtest.py's
PULSE_PARAMETERS = {"width": 50.0, "startTime": 0.0, "period": 0.02, "offset": 0.0,
                    "amplitude": 220.0, "nperiod": -1}
MAX_STEP = 0.001  # "maximum step size for 'model.root': 0.001000"


def test_the_scripts_list_the_parameters_the_tests_use():
    dcmotor = "\n".join(result_block("dcmotor.py"))
    for values in DCMOTOR_PARAMETERS.values():
        for name, value in values.items():
            assert f"(Real {name}, {value!r}," in dcmotor, name
    assert "maximum step size for 'model.root': 0.001000" in dcmotor
    pwm = "\n".join(result_block("pwmtest.py"))
    for name, value in PULSE_PARAMETERS.items():
        kind = "Integer" if isinstance(value, int) else "Real"
        assert f"({kind} {name}, {value!r}," in pwm, name
    assert "(name=solver2, method=cvode, tolerance=0.0001)" in pwm


def _binding(values: dict) -> str:
    params = "".join(
        f'<ssv:Parameter name="{name}"><ssv:{"Integer" if isinstance(v, int) else "Real"} '
        f'value="{v!r}"/></ssv:Parameter>' for name, v in values.items())
    return ('<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" '
            f'name="p"><ssv:Parameters>{params}</ssv:Parameters></ssv:ParameterSet>'
            '</ssd:ParameterValues></ssd:ParameterBinding>')


def _flat(tmp_path, folder: str, components: dict[str, str], connections, me, bindings,
          stop: float):
    fmus = {name: RESOURCES / folder / "resources" / file
            for name, file in components.items()}
    ssd = write_system(tmp_path / "flat", fmus, {n: n for n in fmus}, connections,
                       stop=stop, step=MAX_STEP,
                       bindings={n: _binding(v) for n, v in bindings.items()})
    text = ssd.read_text()
    for name in me:
        text = text.replace(f'<ssd:Component name="{name}" ',
                            f'<ssd:Component name="{name}" implementation="ModelExchange" ')
    ssd.write_text(text)
    return load_system(ssd)


def _unit(sim: Simulation, name: str) -> str:
    """The component called ``name``, or ``name`` inside a nested system."""
    found = [n for n in sim.units if n == name or n.endswith("." + name)]
    assert len(found) == 1, (name, list(sim.units))
    return found[0]


class Reads(Observer):
    """Reads variables that are neither outputs nor connected inputs at each point."""

    def __init__(self, sim: Simulation, variables: list[tuple[str, str]]):
        self.sim, self.variables, self.rows = sim, variables, []

    def simulation_initialized(self, signals) -> None:
        self.step_complete(0, self.sim.t0)

    def step_complete(self, step: int, time: float) -> None:
        self.rows.append([self.sim.read(c, v) for c, v in self.variables])


# -- dcmotor ------------------------------------------------------------------------------

def _dcmotor_flat(tmp_path):
    components = {n: f"{n}.fmu" for n in DCMOTOR_PARAMETERS}
    connections = [("stimuli_model", "M_load", "edrive_mass", "M_B"),
                   ("stimuli_model", "U", "emachine_model", "U"),
                   ("emachine_model", "M", "edrive_mass", "M_A"),
                   ("edrive_mass", "wA", "emachine_model", "w"),
                   ("edrive_mass", "phiA", "emachine_model", "phi")]
    return _flat(tmp_path, "dcmotor", components, connections, list(components),
                 DCMOTOR_PARAMETERS, stop=10.0)


def _dcmotor_packed(tmp_path):
    return load_system(pack("dcmotor", tmp_path))


def motor(t: np.ndarray) -> np.ndarray:
    """(I, w) of the motor from rest: L I' = U - R I - k w, J w' = k I - d w + M_load,
    with the listed parameters (the load torque -0.5 N m brakes)."""
    p = {**DCMOTOR_PARAMETERS["edrive_mass"], **DCMOTOR_PARAMETERS["emachine_model"]}
    L, R, k = p["inductor.L"], p["resistor.R"], p["emf.k"]
    J, d = p["inertia.J"], p["damper.d"]
    stimuli = DCMOTOR_PARAMETERS["stimuli_model"]
    A = np.array([[-R / L, -k / L], [k / J, -d / J]])
    b = np.array([stimuli["Voltage_step.height"] / L, stimuli["MLoad.k"] / J])
    steady = -np.linalg.solve(A, b)
    return np.array([steady - expm(A * ti) @ steady for ti in t])


@pytest.mark.parametrize("make", [_dcmotor_packed, _dcmotor_flat], ids=["packed", "flat"])
def test_dcmotor_runs_its_model_exchange_fmus_to_the_motors_answer(tmp_path, make):
    """Stop 10 s (the script's), communication step = largest step 0.001 s. The steady
    state (w = (k U + R M_load) / (k^2 + R d) = 90.476 rad/s, I = 5.905 A) is the
    fixed point of the coupled FMUs, reached to the integrator's tolerance; the
    transient differs from the monolithic equations by the coupling error of a 1 ms
    exchange against the 2 ms electrical time constant (0.6 % of the peak measured;
    first order in the step): 1 % of the peak is allowed."""
    system = make(tmp_path)
    with Simulation(system, Settings(stop=10.0, step=MAX_STEP, max_step=MAX_STEP)) as sim:
        names = {n: _unit(sim, n) for n in DCMOTOR_PARAMETERS}
        recorder = sim.run()
        for name, values in DCMOTOR_PARAMETERS.items():
            assert isinstance(sim.units[names[name]].adapter, ModelExchange)
            for variable, value in values.items():
                assert sim.read(names[name], variable) == pytest.approx(value), variable
    t = recorder.time
    assert t[-1] == pytest.approx(10.0)
    current = recorder.column(f"{names['emachine_model']}.I")
    speed = recorder.column(f"{names['edrive_mass']}.wB")
    exact = motor(t)
    assert current[-1] == pytest.approx(exact[-1, 0], rel=1e-6)
    assert speed[-1] == pytest.approx(exact[-1, 1], rel=1e-6)
    assert speed[-1] == pytest.approx(0.95 / 0.0105, rel=1e-6)
    for ours, theirs in ((current, exact[:, 0]), (speed, exact[:, 1])):
        assert np.abs(ours - theirs).max() < 0.01 * np.abs(theirs).max()


# -- pwmtest ------------------------------------------------------------------------------

def _pwm_flat(tmp_path):
    return _flat(tmp_path, "pwmtest", {"pulse": "0001_replacepulse.fmu",
                                       "circuit": "0004_circuit.fmu"},
                 [("pulse", "y", "circuit", "u")], ["circuit"],
                 {"pulse": PULSE_PARAMETERS}, stop=1.0)


def _pwm_packed(tmp_path):
    return load_system(pack("pwmtest", tmp_path))


def _has_binary(fmu) -> bool:
    with zipfile.ZipFile(fmu) as archive:
        return any(n.startswith(f"binaries/{fmpy.platform}/") for n in archive.namelist())


PWM_BINARIES = all(_has_binary(RESOURCES / "pwmtest" / "resources" / f)
                   for f in ("0001_replacepulse.fmu", "0004_circuit.fmu")
                   ) if RESOURCES.is_dir() else False


@pytest.mark.parametrize("make", [_pwm_packed, _pwm_flat], ids=["packed", "flat"])
def test_pwmtest_runs_the_circuit_as_model_exchange_and_the_pulse_as_co_simulation(
        tmp_path, make):
    """The circuit offers model exchange only (and the .ssd asks for it); the pulse
    offers both and the .ssd asks for neither: co-simulation."""
    interfaces = read_interfaces(make(tmp_path))
    chosen = {name.rpartition(".")[2]: fmu.implementation
              for name, fmu in interfaces.items()}
    assert chosen == {"pulse": "CoSimulation", "circuit": "ModelExchange"}


@pytest.mark.skipif(not PWM_BINARIES, reason="pwmtest's FMUs have no binaries for "
                    "this platform (OMSimulator runs the script on Windows only)")
@pytest.mark.parametrize("make", [_pwm_packed, _pwm_flat], ids=["packed", "flat"])
def test_pwmtest_drives_the_model_exchange_circuit_with_the_pulse(tmp_path, make):
    """Jacobi, step 0.001 s, CVODE at the script's tolerance 1e-4. The pulse (both
    interfaces offered, none asked: co-simulation) is 220 V for the first half of each
    0.02 s period; the circuit (model exchange only) is L i' = u - R i with u held over
    each step, so i_{k+1} = u_k / R + (i_k - u_k / R) exp(-R h / L) exactly, and CVODE
    keeps to it within its tolerance (1e-4 of the peak current 2.2 A allowed)."""
    system = make(tmp_path)
    settings = Settings(stop=1.0, step=MAX_STEP, algorithm="jacobi",
                        relative_tolerance=1e-4, max_step=MAX_STEP)
    with Simulation(system, settings) as sim:
        pulse, circuit = _unit(sim, "pulse"), _unit(sim, "circuit")
        reads = sim.add_observer(Reads(sim, [(circuit, "inductor.i")]))
        recorder = sim.run()
        assert not isinstance(sim.units[pulse].adapter, ModelExchange)
        assert isinstance(sim.units[circuit].adapter, ModelExchange)
        L, R = sim.read(circuit, "inductor.L"), sim.read(circuit, "resistor.R")
    t = recorder.time
    u = recorder.column(f"{pulse}.y")
    phase = np.round(t / MAX_STEP).astype(int) % 20
    np.testing.assert_array_equal(u, np.where(phase < 10, 220.0, 0.0))
    np.testing.assert_array_equal(recorder.column(f"{circuit}.u"), u)
    current = np.array(reads.rows)[:, 0]
    decay = np.exp(-R * MAX_STEP / L)
    exact = np.zeros_like(t)
    for k in range(len(t) - 1):
        exact[k + 1] = u[k] / R + (exact[k] - u[k] / R) * decay
    assert exact.max() > 2.0
    np.testing.assert_allclose(current, exact, rtol=0, atol=1e-4 * 2.2)
