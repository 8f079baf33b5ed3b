"""``native_repr`` (fmus/csrc/pyrepr.c), which prints every value in a native FMU's
messages: the same text as Python's ``repr`` of the float, so the native editions say
what the pythonfmu editions say (``parameter 'L' = -1.0: must be positive``)."""
import ctypes
import math
import random
import struct
import subprocess

import pytest

import ckernel
from fmus import nativebuild

pytestmark = pytest.mark.skipif(ckernel.compiler() is None, reason="needs a C compiler")


@pytest.fixture(scope="module")
def native_repr(tmp_path_factory):
    library = tmp_path_factory.mktemp("pyrepr") / "pyrepr.so"
    subprocess.run([*ckernel.compiler().split(), *nativebuild.FLAGS, *nativebuild.WARNINGS,
                    "-fPIC", "-shared", "-I", str(nativebuild.CSRC), "-o", str(library),
                    str(nativebuild.CSRC / "pyrepr.c"), "-lm"], check=True)
    function = ctypes.CDLL(str(library)).native_repr
    function.argtypes = [ctypes.c_double, ctypes.c_char_p]
    function.restype = None

    def call(x: float) -> str:
        out = ctypes.create_string_buffer(32)
        function(x, out)
        return out.value.decode("ascii")
    return call


EDGES = [0.0, -0.0, 0.1, -2.5, 3.0, 0.3, 2 / 3, 1e-5, 1e-4, 0.0001234, 1e5, 300000.0,
         1e15, 1e16, 9.999999999999999e15, 123456789012345678.0, 1e22, 1e-7,
         5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
         math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("x", EDGES, ids=repr)
def test_edge_values_read_as_repr(native_repr, x):
    assert native_repr(x) == repr(x)


def test_random_values_read_as_repr(native_repr):
    rng = random.Random(1)
    values = []
    for _ in range(3000):
        values.append(struct.unpack("d", struct.pack("Q", rng.getrandbits(64)))[0])
        values.append(rng.uniform(-1e6, 1e6))
        values.append(rng.random() * 10.0 ** rng.randint(-20, 20))
    wrong = [(repr(x), native_repr(x)) for x in values
             if math.isfinite(x) and native_repr(x) != repr(x)]
    assert wrong == []


def test_powers_of_two_and_their_neighbours_read_as_repr(native_repr):
    """Where the values that read back as x reach less far below it than above (a power
    of two), the nearest digits may not read back while the next ones do."""
    values = []
    for k in range(-1074, 1024):
        x = 2.0 ** k
        values += [math.nextafter(x, 0.0), x, math.nextafter(x, math.inf)]
    wrong = [(repr(x), native_repr(x)) for x in values
             if math.isfinite(x) and native_repr(x) != repr(x)]
    assert wrong == []
