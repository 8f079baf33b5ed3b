"""Every bad input: one line on stderr naming it, a non-zero exit, no traceback, no file."""
import zipfile

import pytest

from ssp.cli import main
from systems import damage_binary, loop_ssd_text, write_loop_ssd


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)


def fails(capsys, argv, *needles, code=2, out=None):
    status = main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == code, captured.err
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("riser-cosim: error: ")
    assert "Traceback" not in captured.err
    for needle in needles:
        assert needle in lines[0], lines[0]
    if out is not None:
        assert not out.exists()
        assert not list(out.parent.glob("*.tmp")) if out.parent.exists() else True
    return lines[0]


def test_malformed_xml(capsys, loop):
    loop.write_text(loop.read_text().replace("</ssd:Elements>", "</ssd:Elem>"))
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--out", str(out)], "loop.ssd", "malformed XML", out=out)


def test_schema_invalid(capsys, loop):
    loop.write_text(loop.read_text().replace('kind="input"', 'kind="sideways"', 1))
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--out", str(out)], "loop.ssd", "SSP schema", "sideways",
          out=out)


def test_entity_declaration(capsys, loop):
    text = loop.read_text().replace('?>', '?>\n<!DOCTYPE x [<!ENTITY e "boom">]>', 1)
    loop.write_text(text)
    fails(capsys, ["validate", str(loop)], "loop.ssd", "DOCTYPE")


def test_missing_fmu(capsys, loop):
    (loop.parent / "resources" / "gain.fmu").unlink()
    out = loop.parent / "r.csv"
    line = fails(capsys, ["run", str(loop), "--no-build", "--out", str(out)],
                 "component 'gain'", "FMU not found", "gain.fmu", out=out)
    assert line == (f"riser-cosim: error: component 'gain': FMU not found: "
                    f"{loop.parent / 'resources' / 'gain.fmu'} (source 'resources/gain.fmu')")


def test_a_missing_fmu_of_ours_comes_with_the_command_that_builds_it(capsys, loop,
                                                                     monkeypatch):
    from ssp.riser import builds
    monkeypatch.setattr(builds, "fmus_folder", lambda: loop.parent / "no_builds")
    loop.write_text(loop.read_text().replace("resources/gain.fmu", "resources/afftc.fmu"))
    line = fails(capsys, ["validate", str(loop)], "component 'gain'")
    assert line == (f"riser-cosim: error: component 'gain': FMU not found: "
                    f"{loop.parent / 'resources' / 'afftc.fmu'} (source "
                    f"'resources/afftc.fmu'); run 'riser-cosim build' or fix the source")


def test_unknown_connector(capsys, loop):
    loop.write_text(loop.read_text().replace('startConnector="y" endElement="gain"',
                                             'startConnector="speed" endElement="gain"'))
    fails(capsys, ["validate", str(loop)], "component 'integrator'", "'speed'")


def test_unknown_component_in_connection(capsys, loop):
    loop.write_text(loop.read_text().replace('endElement="gain"', 'endElement="gian"'))
    fails(capsys, ["validate", str(loop)], "unknown component 'gian'")


@pytest.mark.parametrize("param, message", [
    ("gain.kk=1", "--param gain.kk=1: component 'gain' (gain.fmu) has no variable 'kk'"),
    ("gian.k=1", "--param gian.k=1: unknown component 'gian' (components: integrator, gain)"),
    ("gain.k=fast", "--param gain.k=fast: 'fast' is not a number"),
    (" gain . k = 2x", "--param gain.k=2x: '2x' is not a number"),
    ("gain.k", "run: argument --param: --param 'gain.k': expected component.name=value"),
])
def test_bad_param(capsys, loop, param, message):
    out = loop.parent / "r.csv"
    line = fails(capsys, ["run", str(loop), "--param", param, "--out", str(out)], out=out)
    assert line == f"riser-cosim: error: {message}"


@pytest.mark.parametrize("extra, needle", [
    (["--step", "0"], "step 0.0 must be > 0"),
    (["--step", "-0.1"], "must be > 0"),
    (["--step", "abc"], "step 'abc' is not a number"),
    (["--stop", "0"], "stop 0.0 must be > start 0.0"),
    (["--start", "3", "--stop", "1"], "must be > start"),
    (["--algorithm", "euler"], "invalid choice: 'euler'"),
])
def test_bad_times(capsys, loop, extra, needle):
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--out", str(out), *extra], needle, out=out)


def test_archive_escaping_the_folder(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    archive = tmp_path / "evil.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("SystemStructure.ssd", loop_ssd_text())
        z.writestr("../../outside.fmu", b"x")
    fails(capsys, ["run", str(archive)], "evil.ssp", "'../../outside.fmu'", "escapes")
    assert not (tmp_path.parent.parent / "outside.fmu").exists()
    assert not (tmp_path / "results").exists()


def test_missing_system(capsys, tmp_path):
    fails(capsys, ["run", str(tmp_path / "none.ssd")], "none.ssd", "not found")


def test_swap_errors(capsys, loop, test_fmus):
    fails(capsys, ["run", str(loop), "--swap", f"mixer={test_fmus['gain']}"],
          "unknown component 'mixer'")
    fails(capsys, ["run", str(loop), "--swap", "gain=elsewhere/gain2.fmu"], "FMU not found")
    # a variant without the output 'y' that the system connects: stop before simulating
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--swap", f"gain={test_fmus['gain_renamed']}",
                   "--out", str(out)], "lacks the output 'y'", out=out)


def test_bad_ssv(capsys, loop, tmp_path):
    fails(capsys, ["run", str(loop), "--ssv", str(tmp_path / "no.ssv")], "no.ssv", "not found")


def test_failure_mid_run_writes_good_rows(capsys, loop, test_fmus):
    out = loop.parent / "r.csv"
    line = fails(capsys, ["run", str(loop), "--swap", f"integrator={test_fmus['failing']}",
                          "--out", str(out)],
                 "component 'integrator'", "failing.fmu", "t = 1 s", "deliberate failure",
                 code=1)
    assert str(out) in line
    rows = out.read_text().splitlines()
    assert rows[0] == "time,integrator.u,integrator.y,gain.u,gain.y"
    assert len(rows) == 12 and rows[-1].startswith("1.0,")  # t = 0 .. 1, the good steps


def test_help_for_every_subcommand(capsys):
    for command in ("build", "run", "compare", "validate"):
        assert main([command, "--help"]) == 0
        assert f"usage: riser-cosim {command}" in capsys.readouterr().out
    assert main(["--help"]) == 0
    assert "host-env" in capsys.readouterr().out


def test_unknown_command(capsys):
    fails(capsys, ["simulate"], "invalid choice: 'simulate'")


def test_host_env_hands_its_arguments_over(monkeypatch):
    from fmus import hostenv

    seen = []
    monkeypatch.setattr(hostenv, "main", lambda argv: seen.append(argv) or 0)
    assert main(["host-env", "--json"]) == 0
    assert seen == [["--json"]]


# -- checks before any run, FMUs that refuse or misbehave, what a run leaves behind ------

def _variant_csvs(folder):
    return sorted(p.name for p in folder.glob("*.csv")) if folder.exists() else []


def test_compare_checks_every_variant_before_running(capsys, loop, test_fmus):
    out = loop.parent / "cmp"
    line = fails(capsys, ["compare", str(loop), "--out", str(out),
                          "--swap", f"gain={test_fmus['gain']}",
                          "--swap", f"gain={test_fmus['gain']}@kk=1"],
                 f"--swap gain={test_fmus['gain']}@kk=1", "no variable 'kk'")
    assert "--param" not in line
    assert _variant_csvs(out) == []


def test_compare_checks_every_variant_initialisation_before_running(capsys, loop, test_fmus):
    out = loop.parent / "cmp"
    fails(capsys, ["compare", str(loop), "--out", str(out),
                   "--swap", f"integrator={test_fmus['integrator']}",
                   "--swap", f"integrator={test_fmus['flaky']}@x0=-1"],
          "component 'integrator' (flaky.fmu) rejected its parameters", "x0")
    assert _variant_csvs(out) == []


def test_compare_names_the_duplicated_variant(capsys, loop, test_fmus):
    line = fails(capsys, ["compare", str(loop), "--out", str(loop.parent / "cmp"),
                          "--swap", f"integrator={test_fmus['integrator']}",
                          "--swap", f"gain={test_fmus['gain']}",
                          "--swap", f"gain={test_fmus['gain']}"],
                 "variant 'gain'", "given twice")
    assert "'integrator'" not in line


def test_compare_same_stem_from_two_folders(capsys, loop, test_fmus, tmp_path):
    import shutil

    other = tmp_path / "other"
    other.mkdir()
    shutil.copy2(test_fmus["gain"], other / "gain.fmu")
    out = tmp_path / "cmp"
    assert main(["compare", str(loop), "--out", str(out), "--no-plots",
                 "--swap", f"gain={test_fmus['gain']}",
                 "--swap", f"gain={other / 'gain.fmu'}"]) == 0, capsys.readouterr().err
    err = capsys.readouterr().err
    first = f"{test_fmus['gain'].parent.name}/gain"
    assert f"running {first}" in err and "running other/gain" in err
    assert _variant_csvs(out) == sorted(["metrics.csv", "other_gain.csv",
                                         f"{first.replace('/', '_')}.csv"])


def test_parameter_rejected_at_initialisation_is_bad_input(capsys, loop, test_fmus):
    out = loop.parent / "r.csv"
    line = fails(capsys, ["run", str(loop), "--swap", f"integrator={test_fmus['flaky']}",
                          "--param", "integrator.x0=-1", "--out", str(out)],
                 "component 'integrator' (flaky.fmu) rejected its parameters",
                 "parameter 'x0' = -1.0: must be >= 0", code=2, out=out)
    assert line.count("exitInitializationMode") <= 1


def test_corrupt_fmu_names_component_and_file(capsys, loop):
    fmu = loop.parent / "resources" / "gain.fmu"
    damage_binary(fmu)
    out = loop.parent / "r.csv"
    line = fails(capsys, ["run", str(loop), "--no-build", "--out", str(out)],
                 "component 'gain'", "gain.fmu", code=2, out=out)
    assert "unexpected" not in line


def test_validate_goes_through_initialisation(capsys, loop, test_fmus):
    fails(capsys, ["validate", str(loop), "--swap", f"integrator={test_fmus['flaky']}",
                   "--param", "integrator.x0=-1"],
          "component 'integrator' (flaky.fmu) rejected its parameters", "x0")
    assert main(["validate", str(loop), "--param", "gain.k=3"]) == 0
    assert "initialisation" in capsys.readouterr().out


def test_validate_names_the_archive(capsys, loop):
    archive = loop.parent / "loop.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.write(loop, "SystemStructure.ssd")
        for fmu in (loop.parent / "resources").iterdir():
            z.write(fmu, f"resources/{fmu.name}")
    assert main(["validate", str(archive)]) == 0
    assert capsys.readouterr().out.startswith(f"{archive}: valid: 2 components")


def test_numpy_warnings_of_a_failing_fmu_stay_quiet(capsys, loop, test_fmus):
    import warnings

    out = loop.parent / "r.csv"
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        fails(capsys, ["run", str(loop), "--swap", f"integrator={test_fmus['flaky']}",
                       "--param", "integrator.mode=3", "--out", str(out)],
              "component 'integrator'", "state overflowed", code=1)
    assert not [w for w in seen if issubclass(w.category, RuntimeWarning)]


def test_a_failed_run_leaves_no_unzipped_fmus(capsys, loop, test_fmus, private_tmp):
    for mode in ("2", "3"):  # a NaN output; a python error, which pythonfmu reports as fatal
        fails(capsys, ["run", str(loop), "--swap", f"integrator={test_fmus['flaky']}",
                       "--param", f"integrator.mode={mode}", "--out", str(loop.parent / "r.csv")],
              "component 'integrator'", code=1)
        assert list(private_tmp.iterdir()) == []
    fails(capsys, ["run", str(loop), "--swap", f"integrator={test_fmus['flaky']}",
                   "--param", "integrator.x0=-1"], "rejected its parameters", code=2)
    assert list(private_tmp.iterdir()) == []


def test_an_interrupted_run_leaves_no_unzipped_fmus(capsys, loop, monkeypatch, private_tmp):
    from ssp.cosim.observers import Observer, Recorder

    record = Recorder.step_complete

    def interrupted(self, k, t):
        if k == 3:
            raise KeyboardInterrupt
        record(self, k, t)
    monkeypatch.setattr(Recorder, "step_complete", interrupted)
    # the compiled step loop hands the recorder blocks of rows: point by point instead
    monkeypatch.setattr(Recorder, "steps_complete", Observer.steps_complete)
    fails(capsys, ["run", str(loop), "--out", str(loop.parent / "r.csv")], "interrupted",
          code=130)
    assert list(private_tmp.iterdir()) == []


def test_ctrl_c_inside_an_fmu_is_an_interruption(capsys, loop, test_fmus, private_tmp):
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--swap", f"integrator={test_fmus['flaky']}",
                   "--param", "integrator.mode=4", "--out", str(out)],
          "interrupted by SIGINT; results up to t = 1 s", code=130)
    assert len(out.read_text().splitlines()) == 12
    assert list(private_tmp.iterdir()) == []


def test_result_files_have_the_ordinary_mode(capsys, loop, test_fmus, tmp_path):
    import os

    from ssp.riser import builds
    from ssp.cosim.files import default_mode

    old = os.umask(0o022)
    try:
        out = tmp_path / "r.csv"
        assert main(["run", str(loop), "--out", str(out)]) == 0
        report = tmp_path / "cmp"
        assert main(["compare", str(loop), "--out", str(report), "--no-plots",
                     "--swap", f"gain={test_fmus['gain']}"]) == 0
        archive = builds.write_archive(tmp_path / "riser.ssp", [test_fmus["gain"]])
        for path in (out, report / "metrics.md", report / "metrics.csv", report / "gain.csv",
                     archive):
            assert path.stat().st_mode & 0o777 == 0o644 == default_mode(), path
    finally:
        os.umask(old)


def test_a_non_finite_output_stops_the_run(capsys, loop, test_fmus):
    out = loop.parent / "r.csv"
    line = fails(capsys, ["run", str(loop), "--swap", f"integrator={test_fmus['flaky']}",
                          "--param", "integrator.mode=2", "--out", str(out)],
                 "component 'integrator' (flaky.fmu)", "non-finite output 'y' = nan",
                 "t = 1.1 s", code=1)
    assert str(out) in line
    rows = out.read_text().splitlines()
    assert len(rows) == 12 and rows[-1].startswith("1.0,")
    assert "nan" not in out.read_text()


def test_do_step_returning_false_ends_the_run_as_asked(capsys, loop, test_fmus):
    # pythonfmu answers a do_step returning False with fmi2Discard, fmi2Terminated true
    # and fmi2LastSuccessfulTime the step's start: a request to end the run there
    out = loop.parent / "r.csv"
    for algorithm in ("gauss-seidel", "jacobi"):
        status = main(["run", str(loop), "--swap", f"integrator={test_fmus['flaky']}",
                       "--param", "integrator.mode=1", "--algorithm", algorithm,
                       "--out", str(out)])
        err = capsys.readouterr().err
        assert status == 0, err
        assert ("riser-cosim: note: component 'integrator' (flaky.fmu) asked to end the "
                "simulation in the step from t = 1 s (reached t = 1 s); the run ends at "
                "t = 1 s") in err.splitlines()
        rows = out.read_text().splitlines()
        assert len(rows) == 12 and rows[-1].startswith("1.0,")


def test_swap_skips_parameters_the_new_fmu_lacks(capsys, loop, test_fmus):
    # the system gives gain k = -0.5; an integrator in its place has no k
    out = loop.parent / "r.csv"
    assert main(["run", str(loop), "--swap", f"gain={test_fmus['integrator']}",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("riser-cosim: warning: gain (integrator.fmu) has no parameter k ")
    assert err[0].endswith("; skipped")
    # a --param name stays strict
    assert main(["run", str(loop), "--swap", f"gain={test_fmus['integrator']}",
                 "--param", "gain.k=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert [line for line in err if "error" in line] == [err[-1]]
    assert err[-1].startswith("riser-cosim: error: --param gain.k=1: ")
    assert "no variable 'k'" in err[-1]
    # and without a swap a name no component has is still an error
    loop.write_text(loop.read_text().replace('name="k"', 'name="kk"'))
    fails(capsys, ["run", str(loop)], "parameter 'kk' is not a variable of 'gain'")
