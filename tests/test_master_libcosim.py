"""Our master in Jacobi mode agrees with libcosim on the same .ssd."""
import pytest

from ssp.crosscheck import compare_with_libcosim
from ssp.testing import build_test_fmus, riser_fmus, riser_folder, write_loop_ssd

pytest.importorskip("libcosimpy")
pytestmark = pytest.mark.integration


def test_loop_agrees_exactly(tmp_path):
    fmus = build_test_fmus(tmp_path / "fmus")
    ssd = write_loop_ssd(tmp_path / "sys", fmus, name="SystemStructure.ssd")
    errors = compare_with_libcosim(ssd, stop=2.0)
    assert len(errors) == 4 and max(errors.values()) == 0.0


def test_riser_agrees_for_30_s(request, tmp_path_factory):
    ssd = riser_folder(tmp_path_factory.mktemp("riser_lc"), riser_fmus(request, tmp_path_factory))
    errors = compare_with_libcosim(ssd, stop=30.0)
    assert len(errors) == 36  # 18 connections, both ends
    worst = max(errors, key=errors.get)
    assert errors[worst] < 1e-9, f"{worst}: {errors[worst]:.3g}"
