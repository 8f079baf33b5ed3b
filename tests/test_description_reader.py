"""The SSD/SSV reader: schema validation, safe parsing, archives, the shipped files."""
import zipfile
from pathlib import Path

import pytest

from ssp.description import ssd
from ssp.riser import DEFAULT_SSD, PARAMETER_SETS
from ssp.errors import UserError
from systems import loop_ssd_text

SSP_DIR = DEFAULT_SSD.parent


def test_riser_ssd_is_the_paper_system():
    system = ssd.read_ssd(DEFAULT_SSD)
    assert system.component_names() == ["plant", "actuator", "controller"]
    assert len(system.connections) == 18
    assert system.experiment.start_time == 0.0
    assert system.experiment.stop_time == 200.0
    assert system.experiment.step_size == 0.06
    # libcosim applies only the first binding of a component: one each, the paper set
    for comp in system.components:
        assert len(comp.bindings) == 1
        assert Path(comp.bindings[0].source).name == "paper.ssv"
        assert comp.source_text.startswith("resources/")


def test_riser_ssd_meets_libcosim_requirements():
    text = DEFAULT_SSD.read_text()
    assert 'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"' in text
    assert '<osp:FixedStepAlgorithm baseStepSize="0.06"/>' in text
    for prefix in ("ssd", "ssc", "ssv"):  # libcosim needs these literal prefixes
        assert f"xmlns:{prefix}=" in text
    root = ssd.parse_xml(DEFAULT_SSD.read_bytes(), "riser.ssd")
    connectors = root.findall(".//ssd:Connector", ssd.NS)
    assert connectors and all(len(list(c)) == 1 for c in connectors)  # a type element each


@pytest.mark.parametrize("name", PARAMETER_SETS)
def test_parameter_sets_validate(name):
    pset = ssd.read_ssv(SSP_DIR / name)
    assert pset.name == Path(name).stem
    values = {p.name: p.value for p in pset.parameters}
    assert values["initial_tip_offset"] == 4.0 and values["n_segments"] == 20
    if name == "paper_no_current.ssv":
        assert values["current_load"] == 0.0
    if name == "faults_midrun.ssv":
        assert all(values[f"{k}_{j}"] == 60.0 for k in ("effectiveness_start", "fault_start")
                   for j in "def")


def _write(tmp_path, text, name="bad.ssd"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_doctype_and_entity_refused_before_parsing(tmp_path):
    bomb = ('<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">'
            '<!ENTITY lol2 "&lol;&lol;&lol;">]>\n<ssd:SystemStructureDescription/>')
    with pytest.raises(UserError, match="DOCTYPE declarations are not allowed"):
        ssd.read_ssd(_write(tmp_path, bomb))
    entity = '<?xml version="1.0"?><!ENTITY x SYSTEM "file:///etc/passwd"><a/>'
    with pytest.raises(UserError, match="ENTITY declarations are not allowed"):
        ssd.read_ssv(_write(tmp_path, entity, "bad.ssv"))


def test_malformed_xml_names_file_and_line(tmp_path):
    path = _write(tmp_path, loop_ssd_text().replace("</ssd:System>", "</ssd:Sys>"))
    with pytest.raises(UserError, match=r"bad\.ssd: malformed XML at line \d+") as info:
        ssd.read_ssd(path)
    assert "\n" not in str(info.value)


def test_schema_invalid_ssd(tmp_path):
    text = loop_ssd_text().replace('endConnector="u"/>', '/>', 1)
    with pytest.raises(UserError, match="not valid against the SSP schema.*endConnector"):
        ssd.read_ssd(_write(tmp_path, text))


def test_inline_parameter_set_checked_against_ssv_schema(tmp_path):
    # the SSD schema lets an inline ssv:ParameterSet through (lax); the SSV schema does not
    text = loop_ssd_text(k=None, gain_binding=(
        '<ssd:ParameterBinding><ssd:ParameterValues>'
        '<ssv:ParameterSet version="1.0" name="s"><ssv:Parameters>'
        '<ssv:Parameter name="k"><ssv:Real value="not-a-number"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'))
    with pytest.raises(UserError, match="inline parameter set 's'.*SystemStructureParameterValues"):
        ssd.read_ssd(_write(tmp_path, text))


def test_unknown_component_in_connection(tmp_path):
    text = loop_ssd_text(extra_connection=(
        '<ssd:Connection startElement="gain" startConnector="y" endElement="nowhere" '
        'endConnector="u"/>'))
    with pytest.raises(UserError, match="unknown component 'nowhere'"):
        ssd.read_ssd(_write(tmp_path, text))


def test_sources_fall_back_to_the_built_fmus_by_name(tmp_path):
    built = tmp_path / "built"
    built.mkdir()
    (built / "gain.fmu").write_bytes(b"")
    path = _write(tmp_path, loop_ssd_text(), "loop.ssd")
    system = ssd.read_ssd(path, fallbacks=(built,))
    assert system.component("gain").source == built / "gain.fmu"
    # a missing source stays relative to the .ssd, for the error message
    assert system.component("integrator").source == tmp_path / "resources" / "integrator.fmu"


@pytest.mark.parametrize("member", ["../escaped.txt", "/tmp/absolute.txt", "a/../../up.txt"])
def test_archive_member_escaping_is_refused(tmp_path, member):
    archive = tmp_path / "evil.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("SystemStructure.ssd", loop_ssd_text())
        z.writestr(member, "x")
    with pytest.raises(UserError, match="escapes the extraction folder"):
        ssd.load_system(archive)
    assert not (tmp_path.parent / "escaped.txt").exists()


def test_archive_is_read(tmp_path):
    archive = tmp_path / "ok.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("SystemStructure.ssd", loop_ssd_text())
        z.writestr("resources/gain.fmu", b"")
    system = ssd.load_system(archive)
    assert system.component("gain").source.name == "gain.fmu"
    assert system.component("gain").source.is_file()


def test_system_argument_forms(tmp_path):
    with pytest.raises(UserError, match="not found"):
        ssd.ssd_path(tmp_path / "nothing.ssd")
    with pytest.raises(UserError, match="not a system description"):
        ssd.ssd_path(_write(tmp_path, "x", "notes.txt"))
    (tmp_path / "SystemStructure.ssd").write_text(loop_ssd_text())
    assert ssd.ssd_path(tmp_path) == tmp_path / "SystemStructure.ssd"


def test_metrics_on_known_signals():
    import numpy as np

    from ssp.riser import metrics
    t = np.linspace(0.0, 100.0, 1001)
    x = 4.0 * np.exp(-t / 10.0)
    assert metrics.settling_time(t, x) == pytest.approx(10.0 * np.log(8.0), abs=0.1)
    assert metrics.settling_time(t, np.full_like(t, 4.0)) == np.inf
    assert metrics.max_abs_last(t, x) == pytest.approx(4.0 * np.exp(-8.0), rel=1e-12)
    u = 3.0 * np.sin(2 * np.pi * t / 20.0)  # 5 periods, TV = 4 * 3 per period
    assert metrics.chattering_index(t, u) == pytest.approx(5 * 12.0 / 100.0, rel=1e-3)
    assert metrics.rms(u) == pytest.approx(3.0 / np.sqrt(2), rel=1e-3)
    assert metrics.peak(-u) == pytest.approx(3.0, rel=1e-3)


def test_a_nan_sample_is_not_settled():
    import numpy as np

    from ssp.riser import metrics
    t = np.linspace(0.0, 10.0, 11)
    x = np.zeros_like(t)
    x[-1] = np.nan
    assert metrics.settling_time(t, x) == np.inf
    x[-1], x[5] = 0.0, np.nan
    assert metrics.settling_time(t, x) == 6.0


def test_metrics_heading_says_the_real_window():
    import numpy as np

    from ssp.riser import metrics, report
    names = ["plant.tip_d", "plant.tip_e", "plant.tip_f", "actuator.force_d",
             "actuator.force_e", "actuator.force_f", "plant.energy"]

    t = np.linspace(0.0, 1.2, 21)
    m = metrics.run_metrics(t, {n: np.ones_like(t) for n in names})
    assert metrics.final_window(t) == 1.2
    short = report.markdown_table([("short", m)], [metrics.final_window(t)]).splitlines()[0]
    assert "last 1.2 s" in short and "last 20 s" not in short
    assert "last 20 s" in report.markdown_table([("long", m)], [20.0]).splitlines()[0]
    mixed = report.markdown_table([("a", m), ("b", m)], [1.2, 20.0]).splitlines()[0]
    assert "last 1.2 to 20 s" in mixed


def test_an_unknown_encoding_is_malformed_xml_on_one_line(tmp_path):
    path = tmp_path / "bad.ssd"
    path.write_bytes(b'<?xml version="1.0" encoding="bogus"?>\n<a/>')
    with pytest.raises(UserError, match=r"bad\.ssd: malformed XML: unknown encoding: bogus$"):
        ssd.read_ssd(path)


def test_a_corrupt_archive_member_names_itself_and_leaves_nothing(tmp_path):
    archive = tmp_path / "bad.ssp"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_STORED) as z:
        z.writestr("SystemStructure.ssd", loop_ssd_text())
    data = bytearray(archive.read_bytes())
    data[data.index(b"<ssd:System ") + 1] ^= 1  # the stored text no longer fits its CRC
    archive.write_bytes(bytes(data))
    left = set(Path(ssd.tempfile.gettempdir()).glob("riser_ssp_*"))
    with pytest.raises(UserError, match=r"bad\.ssp: cannot extract the archive: Bad CRC-32 "
                                        r"for file 'SystemStructure\.ssd'$"):
        ssd.load_system(archive)
    assert set(Path(ssd.tempfile.gettempdir()).glob("riser_ssp_*")) == left


SSV = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet version="1.0" name="p" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">'
       '<ssv:Parameters><ssv:Parameter name="k"><ssv:Real value="2.5"/></ssv:Parameter>'
       '</ssv:Parameters></ssv:ParameterSet>\n')


@pytest.mark.parametrize("text, message", [
    (None, "{ssv}: parameter set not found"),
    (SSV.replace("</ssv:Parameters>", "</ssv:Parameter>"), "{ssv}: malformed XML at line 2, "),
    (SSV.replace("ssv:ParameterSet", "ssv:ParameterSets"),
     "{ssv}: not an SSP parameter set (root element 'ParameterSets', expected "
     "ssv:ParameterSet)"),
    (SSV.replace(' name="k"', ""), "{ssv}: not valid against the SSP schema"),
    ('<ParameterSet version="1.0" name="p"/>', "{ssv}: not an SSP parameter set (root "
     "element 'ParameterSet', expected ssv:ParameterSet)"),  # no namespace
    (SSV.replace('ParameterSet version="1.0"', 'ParameterSet version="3.0"'),
     "{ssv}: SSP version '3.0' (the version of ParameterSet) is not supported; this reader "
     "reads SSP 1.0 and 2.0 files"),
])
def test_an_ssv_file_error_names_the_file(tmp_path, text, message):
    path = tmp_path / "p.ssv"
    if text is not None:
        path.write_text(text)
    with pytest.raises(UserError) as info:
        ssd.read_ssv(path)
    assert str(info.value).startswith(message.format(ssv=path)), info.value


def test_an_ssv_file_is_read_with_its_path_as_origin_and_source(tmp_path):
    path = tmp_path / "p.ssv"
    path.write_text(SSV)
    pset = ssd.read_ssv(path)
    assert (pset.name, pset.origin, pset.source) == ("p", str(path), str(path))
    assert [(q.name, q.kind, q.value) for q in pset.parameters] == [("k", "Real", 2.5)]


def test_an_ssv_file_gives_every_kind_of_value_as_the_schema_reads_it(tmp_path):
    values = [("r", '<ssv:Real value=" -1.5e3 "/>'), ("i", '<ssv:Integer value="+7"/>'),
              ("t", '<ssv:Boolean value="true"/>'), ("one", '<ssv:Boolean value="1"/>'),
              ("f", '<ssv:Boolean value="false"/>'), ("zero", '<ssv:Boolean value="0"/>'),
              ("spaced", '<ssv:Boolean value=" true "/>'),  # xs:boolean collapses it
              ("s", '<ssv:String value=" a b "/>'), ("empty", '<ssv:String value=""/>')]
    parameters = "".join(f'<ssv:Parameter name="{name}">{value}</ssv:Parameter>'
                         for name, value in values)
    path = tmp_path / "p.ssv"
    path.write_text(SSV.replace(
        '<ssv:Parameter name="k"><ssv:Real value="2.5"/></ssv:Parameter>', parameters))
    got = [(q.name, q.kind, q.value) for q in ssd.read_ssv(path).parameters]
    assert got == [("r", "Real", -1500.0), ("i", "Integer", 7), ("t", "Boolean", True),
                   ("one", "Boolean", True), ("f", "Boolean", False),
                   ("zero", "Boolean", False), ("spaced", "Boolean", True),
                   ("s", "String", " a b "), ("empty", "String", "")]
    assert [type(v) for _, _, v in got] == [float, int] + [bool] * 5 + [str] * 2


def test_a_swapped_source_is_named_by_what_was_given_and_a_component_by_its_name(tmp_path):
    from ssp.description.interface import read_interface
    system = ssd.read_ssd(_write(tmp_path, loop_ssd_text(), "loop.ssd"))
    swapped = system.with_source("gain", "elsewhere/none.fmu")
    gain = swapped.component("gain")
    assert (gain.source, gain.source_text) == (Path("elsewhere/none.fmu"), "elsewhere/none.fmu")
    assert swapped.component("integrator") == system.component("integrator")
    with pytest.raises(UserError) as info:
        read_interface(gain)
    assert str(info.value) == ("component 'gain': FMU not found: elsewhere/none.fmu (source "
                               "'elsewhere/none.fmu')")
    with pytest.raises(KeyError) as missing:
        system.component("nobody")
    assert missing.value.args == ("nobody",)
