"""Our master in Jacobi mode agrees with libcosim on the same .ssd."""
import pytest

from ssp.riser import builds
from ssp.riser.crosscheck import compare_with_libcosim
from systems import write_loop_ssd

pytest.importorskip("libcosimpy")
pytestmark = pytest.mark.integration


def test_loop_agrees_exactly(tmp_path, test_fmus):
    ssd = write_loop_ssd(tmp_path / "sys", test_fmus, name="SystemStructure.ssd")
    errors = compare_with_libcosim(ssd, stop=2.0)
    assert len(errors) == 4 and max(errors.values()) == 0.0


@pytest.mark.parametrize("edition", ["built_fmus", "native_fmus"])
def test_riser_agrees_for_30_s(request, tmp_path, edition):
    ssd = builds.write_folder(tmp_path / "riser_lc", request.getfixturevalue(edition).values())
    errors = compare_with_libcosim(ssd, stop=30.0)
    assert len(errors) == 36  # 18 connections, both ends
    worst = max(errors, key=errors.get)
    assert errors[worst] < 1e-9, f"{worst}: {errors[worst]:.3g}"
