"""``riser-cosim new-controller``: a ready pythonfmu controller for the riser system.

:func:`write_controller` writes, into a folder of its own,

- ``NAME.py``: a plain pythonfmu 0.7.0 slave script with the exact interface every
  controller of the riser system shares (the twelve tip inputs, the three ``command_j``
  outputs, optional monitors) and a documented ``compute(...)`` to fill in. As written,
  it is a damper, ``command_j = -damping_j * tip_vel_j``;
- ``pythonfmu_compat.py``: the workarounds for pythonfmu 0.7.0's binary, which the
  script imports (so ``pythonfmu build -f NAME.py pythonfmu_compat.py`` works as well as
  ``riser-cosim build-controller NAME.py``);
- ``test_NAME.py``: a pytest file that builds the FMU, validates the riser system with it
  swapped in and runs it;
- ``README.md``: the commands and the interface table.

The interface is taken from the controller package (``controller.interface``), the one
home of the names, so the generated script cannot drift from the shipped variants.
"""
from __future__ import annotations

import keyword
import re
import shutil
import sys
from pathlib import Path

from controller.interface import COMMAND_NAMES, MEASUREMENT_NAMES, MONITOR_TABLE
from fmus import build as builder

from ..errors import UserError
from .signals import DIRECTIONS

#: base name -> (unit, meaning) of the twelve inputs, in the order the plant outputs them
INPUTS = {
    "tip": ("m", "tip offset (vessel position) from the straight riser"),
    "tip_vel": ("m/s", "tip velocity"),
    "tip_slope": ("rad", "riser slope at the tip, dj/dz at z = L"),
    "tip_slope_rate": ("rad/s", "rate of the tip slope"),
}
#: names a controller may not take: the modules packed beside it, and what it imports
_RESERVED = {"pythonfmu", "pythonfmu_compat", "slavekit", "numpy", "scipy", "controller",
             "plant", "actuator", "fmus", "ssp"}


def check_name(name: str) -> str:
    """``name`` if it can be the FMU's model identifier (a Python class and module name);
    else a UserError naming it."""
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name or ""):
        raise UserError(f"new-controller {name!r}: a name is a letter followed by letters, "
                        f"digits and underscores (it is the FMU's model identifier and the "
                        f"script's class name)")
    if keyword.iskeyword(name) or name in _RESERVED or name in sys.stdlib_module_names:
        raise UserError(f"new-controller {name!r}: the name of a Python module or keyword; "
                        f"choose another")
    return name


def contract_rows() -> list[tuple[str, str, str, str]]:
    """(variables, causality, unit, meaning) of the controller interface."""
    assert MEASUREMENT_NAMES == [f"{b}_{j}" for b in INPUTS for j in DIRECTIONS]
    assert COMMAND_NAMES == [f"command_{j}" for j in DIRECTIONS]
    rows = [(f"`{base}_d`, `{base}_e`, `{base}_f`", "input", unit, meaning)
            for base, (unit, meaning) in INPUTS.items()]
    rows.append(("`command_d`, `command_e`, `command_f`", "output", "N",
                 "command w_j to the actuator, held over the next step"))
    rows += [(f"`{base}_j`", "output, optional", unit or "(none)", text.replace("|", "\\|"))
             for base, unit, text in MONITOR_TABLE]
    return rows


def contract_table() -> str:
    """The controller interface as one Markdown table (README and controller/README.md)."""
    lines = ["| variables | causality | unit | meaning |", "|---|---|---|---|"]
    lines += [f"| {names} | {causality} | {unit} | {meaning} |"
              for names, causality, unit, meaning in contract_rows()]
    return "\n".join(lines) + "\n"


# -- the files ---------------------------------------------------------------------------

_SCRIPT = '''\
"""{name}: a controller FMU for the riser-vessel system of riser-cosim.

A plain pythonfmu 0.7.0 slave script. Fill in compute() below; the class under it is the
FMU plumbing and can stay as it is. As written, the controller is a damper,
command_j = -damping_j * tip_vel_j.

Build it (either command writes {name}.fmu beside this script):

    riser-cosim build-controller {name}.py
    pythonfmu build -f {name}.py pythonfmu_compat.py

Swap it into the riser system, check it and run it:

    riser-cosim validate --swap controller={name}.fmu
    riser-cosim run --swap controller={name}.fmu --stop 60 --out results/{name}.csv
    riser-cosim plot results/{name}.csv

The interface every controller of the riser system shares (directions d and e are
transverse, f axial; every signal is taken at the vessel, z = L):

{interface}
"""
import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from xml.etree.ElementTree import Element, SubElement

# pythonfmu 0.7.0's binary releases references it does not own; this module (packed
# beside the script) keeps them. See its docstring.
from pythonfmu_compat import keep_class_namespace, keep_on_error

#: FMI parameters: name -> (default, unit, description). Set them from an .ssv file or
#: with --param controller.NAME=VALUE; compute() gets them in ``params``.
PARAMETERS = {{
    "damping_d": (1.0e7, "N.s/m", "velocity gain of the damper, direction d"),
    "damping_e": (1.0e7, "N.s/m", "velocity gain of the damper, direction e"),
    "damping_f": (1.0e7, "N.s/m", "velocity gain of the damper, direction f"),
}}

#: Optional monitors, recorded with the results: base name -> unit. Each one is three
#: outputs, NAME_d, NAME_e, NAME_f, and compute() returns its values, e.g.
#: MONITORS = {{"pi": "N", "s": "m/s"}} (names and units of the shipped monitors above).
MONITORS = {{}}


def compute(t, h, tip, tip_vel, tip_slope, tip_slope_rate, params, state):
    """The control law: the command to the actuator from the plant's tip signals at t.

    t: time (s); h: communication step (s): the command is held over [t, t + h].
    tip (m), tip_vel (m/s), tip_slope (rad), tip_slope_rate (rad/s): numpy arrays of
    shape (3,), directions d, e, f.
    params: {{name: value}} of PARAMETERS, as set for this run.
    state: a dict kept from step to step (empty at the start of a run) for the
    controller's own states (estimates, filters, the previous time).

    Returns (command, monitors): command, shape (3,), in N (the actuator's command_j);
    monitors: {{base name: shape (3,) values}} for every name in MONITORS.
    """
    damping = np.array([params["damping_d"], params["damping_e"], params["damping_f"]])
    command = -damping * tip_vel
    return command, {{}}


DIRECTIONS = ("d", "e", "f")
INPUTS = {inputs}


class {name}(Fmi2Slave):  # noqa: N801 (the class name is the FMI model identifier)
    description = "controller {name} for the riser-vessel system (riser-cosim)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        keep_class_namespace(type(self))
        self.units = {{}}
        self.params = {{}}
        self.state = {{}}
        for name, (default, unit, text) in PARAMETERS.items():
            self._register(name, float(default), unit, text, Fmi2Causality.parameter,
                           Fmi2Variability.fixed)
        for base, unit in INPUTS.items():
            for j in DIRECTIONS:
                self._register(f"{{base}}_{{j}}", 0.0, unit, f"plant output {{base}}_{{j}}",
                               Fmi2Causality.input, Fmi2Variability.continuous)
        outputs = [("command", "N", "command to the actuator")]
        outputs += [(base, unit, "monitor") for base, unit in MONITORS.items()]
        for base, unit, text in outputs:
            for j in DIRECTIONS:
                self._register(f"{{base}}_{{j}}", 0.0, unit, f"{{text}}, direction {{j}}",
                               Fmi2Causality.output, Fmi2Variability.continuous)

    def _register(self, name, start, unit, text, causality, variability):
        setattr(self, name, start)
        self.units[name] = unit
        self.register_variable(Real(name, causality=causality, variability=variability,
                                    description=text))

    def exit_initialization_mode(self):
        self.params = {{name: float(getattr(self, name)) for name in PARAMETERS}}
        self.state = {{}}

    def do_step(self, current_time, step_size):
        try:
            signals = [np.array([getattr(self, f"{{base}}_{{j}}") for j in DIRECTIONS])
                       for base in INPUTS]
            command, monitors = compute(current_time, step_size, *signals, self.params,
                                        self.state)
            values = {{"command": command, **{{base: monitors[base] for base in MONITORS}}}}
            for base, value in values.items():
                value = np.broadcast_to(np.asarray(value, dtype=float), (3,))
                for j, x in zip(DIRECTIONS, value.tolist()):
                    setattr(self, f"{{base}}_{{j}}", x)
        except Exception as error:  # the importer gets one log line, then the step fails
            self.log(f"doStep at t = {{current_time:g}} s: {{type(error).__name__}}: {{error}}",
                     Fmi2Status.error)
            keep_on_error(self)
            raise
        return True

    def to_xml(self, model_options=dict()):  # noqa: B006 (pythonfmu's signature)
        """pythonfmu's model description with the units and the model structure that
        pythonfmu 0.7.0 leaves out (so that fmpy validate reports no problems)."""
        root = super().to_xml(model_options)
        definitions = Element("UnitDefinitions")
        for unit in sorted({{u for u in self.units.values() if u}}):
            SubElement(definitions, "Unit", {{"name": unit}})
        root.insert(list(root).index(root.find("CoSimulation")) + 1, definitions)
        for variable in root.find("ModelVariables"):
            if self.units.get(variable.get("name")):
                variable.find("Real").set("unit", self.units[variable.get("name")])
        structure = root.find("ModelStructure")
        initial = SubElement(structure, "InitialUnknowns")
        for unknown in structure.find("Outputs"):
            unknown.set("dependencies", "")  # computed in doStep only
            SubElement(initial, "Unknown", {{"index": unknown.get("index")}})
        return root
'''

_TEST = '''\
"""{name} in the riser system: it builds, validates, runs; compute() keeps the contract.

Run with: python -m pytest {folder}/test_{name}.py (riser-cosim installed).
"""
import csv
import sys
from pathlib import Path

import numpy as np

from ssp.cli import main

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # {name}.py and pythonfmu_compat.py

import {name}  # noqa: E402


def test_compute_gives_a_command_per_direction():
    zeros = np.zeros(3)
    command, monitors = {name}.compute(0.0, 0.06, np.array([1.0, -1.0, 0.5]), zeros, zeros,
                                       zeros, {{k: v[0] for k, v in {name}.PARAMETERS.items()}},
                                       {{}})
    assert np.shape(command) == (3,) and np.isfinite(command).all()
    assert set(monitors) >= set({name}.MONITORS)


def test_builds_validates_and_runs_in_the_riser_system(tmp_path):
    fmu = tmp_path / "{name}.fmu"
    assert main(["build-controller", str(HERE / "{name}.py"), "--out", str(fmu)]) == 0
    assert main(["validate", "--swap", f"controller={{fmu}}"]) == 0
    out = tmp_path / "run.csv"
    assert main(["run", "--swap", f"controller={{fmu}}", "--stop", "6", "--out",
                 str(out)]) == 0
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[-1]["time"]) == 6.0
    for j in "def":
        command = np.array([float(row[f"controller.command_{{j}}"]) for row in rows])
        assert np.isfinite(command).all()
        # the actuator receives exactly what the controller sends
        received = np.array([float(row[f"actuator.command_{{j}}"]) for row in rows])
        assert np.array_equal(received, command)
'''

_README = '''\
# {name}: a controller for the riser-vessel system

Written by `riser-cosim new-controller {name}`. `{name}.py` is a plain pythonfmu 0.7.0 slave
script: fill in `compute(...)` (as written it is a damper, command_j = -damping_j tip_vel_j),
add parameters to `PARAMETERS` and, if you like, monitors to `MONITORS`. Then:

    riser-cosim build-controller {folder}/{name}.py      # writes {folder}/{name}.fmu
    riser-cosim validate --swap controller={folder}/{name}.fmu
    riser-cosim run --swap controller={folder}/{name}.fmu --stop 60 --out results/{name}.csv
    riser-cosim plot results/{name}.csv
    riser-cosim compare --swap controller={folder}/{name}.fmu --swap controller=afftc.fmu --stop 60
    python -m pytest {folder}/test_{name}.py

`pythonfmu build -f {name}.py pythonfmu_compat.py` (in this folder) builds the same FMU with
pythonfmu's own command. `pythonfmu_compat.py` works around faults of pythonfmu 0.7.0's
binary; the script imports it. The riser system's parameter sets bind the AFFTC's gains;
a swapped-in controller that lacks them skips them with one warning line.

The interface (directions d, e transverse and f axial, every signal at the vessel, z = L):

{table}
'''


def _interface_text() -> str:
    """The interface as plain text for the script's docstring."""
    lines = [f"    {base}_j ({unit}): {meaning}, input"
             for base, (unit, meaning) in INPUTS.items()]
    lines.append("    command_j (N): command to the actuator, output")
    lines.append("    monitors (optional outputs): " + ", ".join(
        f"{base}_j ({unit or 'no unit'})" for base, unit, _ in MONITOR_TABLE))
    return "\n".join(lines)


def write_controller(name: str, folder: Path | str | None = None) -> dict[str, Path]:
    """Write the files of controller ``name`` into ``folder`` (default: ``./name``);
    return them by role. Existing files are never overwritten (UserError)."""
    check_name(name)
    folder = Path(folder) if folder is not None else Path(name)
    if folder.exists() and not folder.is_dir():
        raise UserError(f"new-controller: --dir {folder}: not a folder")
    files = {"script": folder / f"{name}.py", "compat": folder / "pythonfmu_compat.py",
             "test": folder / f"test_{name}.py", "readme": folder / "README.md"}
    taken = [p for p in files.values() if p.exists()]
    if taken:
        raise UserError(f"new-controller: {taken[0]} exists; give another --dir or name")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"new-controller: --dir {folder}: {error.strerror}") from None
    inputs = "{" + ", ".join(f'"{base}": "{unit}"' for base, (unit, _) in INPUTS.items()) + "}"
    files["script"].write_text(_SCRIPT.format(name=name, interface=_interface_text(),
                                              inputs=inputs))
    shutil.copyfile(builder.HERE / "pythonfmu_compat.py", files["compat"])
    files["test"].write_text(_TEST.format(name=name, folder=folder.as_posix()))
    files["readme"].write_text(_README.format(name=name, folder=folder.as_posix(),
                                              table=contract_table()))
    return files


def build_controller(script: Path | str, target: Path | str | None = None) -> Path:
    """Build a controller script into an FMU (default: beside it, ``NAME.fmu``), with
    ``fmus.build.build_slave`` (atomic; the pythonfmu 0.7.0 workarounds packed beside it)."""
    script = Path(script)
    if script.suffix != ".py" or not script.is_file():
        raise UserError(f"build-controller {script}: no such Python script")
    target = Path(target) if target is not None else script.with_suffix(".fmu")
    if target.suffix.lower() != ".fmu":
        raise UserError(f"build-controller --out {target}: not an .fmu file name")
    if target.is_dir():
        raise UserError(f"build-controller --out {target}: is a folder; give a file name")
    # the script's folder, so it can import what lies beside it (its own modules); its
    # pythonfmu_compat.py is the one the builder packs anyway
    extra = [p for p in script.parent.glob("*.py")
             if p != script and p.name not in {k.name for k in builder.KIT}
             and not p.name.startswith("test_")]
    added = str(script.parent.resolve())
    sys.path.insert(0, added)
    try:
        return builder.build_slave(script, target, extra)
    except UserError:
        raise
    except Exception as error:  # the script's own fault: one line naming it
        message = " ".join(str(error).split()) or type(error).__name__
        raise UserError(f"build-controller {script}: {type(error).__name__}: {message}"
                        ) from None
    finally:
        sys.path.remove(added)
