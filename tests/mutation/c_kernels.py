"""Mutation testing of the C kernels (plant/, actuator/, controller/ kernel.c).

    python tests/mutation/c_kernels.py [--survivors] [--shard I/N] [plant|actuator|controller ...]
    python tests/mutation/c_kernels.py --score         (the score of outcomes/c.txt)

(from the project root; tests/mutation/run c runs the first at nice 19). universalmutator
(``pip install --no-deps universalmutator python-levenshtein tabulate``, command
``mutate``) writes the mutants of each kernel;
each one is compiled with the kernels' own flags (ckernel.FLAGS) straight to a library in
mutants/c/, and only the kernel's comparison tests run against it (the fast tests of
tests/test_<core>_kernel.py and tests/test_<core>_midrun.py, with -x), in a child forked
from a process that has imported them, with ckernel.load handing that library to the core.

Outcomes, one "name: outcome" line per mutant (name: kernel:line#index) in
tests/mutation/outcomes/c.txt:

- killed, timeout (a child that runs longer than TIMEOUT), crashed (the child died of a
  signal, a segfault most often): detected;
- survived: the tests pass with the mutant; error (pytest exit N): its tests broke down
  (both count against the score, and a rerun tests them again);
- not compiled: counted apart, neither for nor against the score;
- equivalent (same machine code): the library is byte for byte the unmutated kernel's;
  a mutant whose library equals an earlier mutant's takes that one's outcome.

The score of a kernel is detected / (compiled - equivalent), the equivalent ones being
those of the same machine code and those listed with their reasons in
tests/mutation/equivalent_c.txt (one a line: name, then the reason).

Before the first mutant the run refuses to start, with a one-line reason, unless the
unmutated kernel, compiled and loaded the same way, passes the same tests with the same
numbers of passed and skipped tests as a normal pytest run of those files.

Outcomes go to mutants/c/<core>/outcomes-<hash of kernel.c>.txt as they come: a run that
is stopped keeps them, and a rerun of the same kernel source continues from them,
testing again the mutants that survived (tests added since may kill them; with
--survivors, only those). A mutant killed stays killed while tests are only added;
after a test is changed or removed, delete mutants/c/ and run afresh.
outcomes/c.txt is written from the progress files as the run goes and at its end.
"""
from __future__ import annotations

import difflib
import hashlib
import itertools
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WORK = ROOT / "mutants" / "c"
OUTCOMES = ROOT / "tests" / "mutation" / "outcomes" / "c.txt"
EQUIVALENT = ROOT / "tests" / "mutation" / "equivalent_c.txt"
# the core -> the module that loads its kernel (holds KERNEL_SOURCE)
CORES = {"actuator": "actuator.hydraulic", "controller": "controller.afftc",
         "plant": "plant.riser"}
OPTIONS = ["-x", "-q", "-p", "no:cacheprovider", "-m", "not slow", "--no-header", "--tb=no"]
TIMEOUT = 120.0    # seconds of wall time for one mutant's tests (they take under 10)
COMPILE_TIMEOUT = 120.0
DETECTED = ("killed", "timeout", "crashed")
SAME_CODE = "equivalent (same machine code)"


class RefusalError(Exception):
    """The run cannot be trusted: one line saying why."""


def kernel_of(core: str) -> Path:
    return ROOT / core / "kernel.c"


def tests_of(core: str) -> list[str]:
    return [f"tests/test_{core}_kernel.py", f"tests/test_{core}_midrun.py"]


def mutable_text(source: str) -> str:
    """The kernel as universalmutator can read it, line for line the same code: comments
    blanked (it skips every line with a /* in it) and no "{-" (which it takes for the
    start of a Haskell comment, so it skips the rest of the file)."""
    blank = re.sub(r"/\*.*?\*/", lambda m: re.sub(r"[^\n]", " ", m.group()), source,
                   flags=re.S)
    return re.sub(r"//[^\n]*", "", blank).replace("{-", "{ -")


def generate(core: str) -> tuple[str, list[tuple[str, str]]]:
    """(the mutable text, [(name, mutant text)...]) of a kernel, in universalmutator's
    order; name is kernel:line#index."""
    if shutil.which("mutate") is None:
        raise RefusalError("no universalmutator: pip install --no-deps universalmutator "
                           "python-levenshtein tabulate (command mutate)")
    folder = WORK / core / f"generated-{os.getpid()}"   # one per running process
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    text = mutable_text(kernel_of(core).read_text())
    (folder / "kernel.c").write_text(text)
    done = subprocess.run(["mutate", "kernel.c", "c", "--noCheck", "--noFastCheck",
                           "--mutantDir", "."], cwd=folder, capture_output=True, text=True)
    if done.returncode != 0:
        raise RefusalError(f"mutate {core}/kernel.c failed: {done.stderr.strip()[-200:]}")
    files = sorted(folder.glob("kernel.mutant.*.c"), key=lambda p: int(p.name.split(".")[2]))
    mutants = []
    lines = text.splitlines()
    for path in files:
        mutated = path.read_text()
        first = next((i for i, (a, b) in enumerate(zip(lines, mutated.splitlines()))
                      if a != b), len(lines) - 1)
        mutants.append((f"{core}/kernel.c:{first + 1}#{path.name.split('.')[2]}", mutated))
    shutil.rmtree(folder, ignore_errors=True)
    return text, mutants


def change_of(original: str, mutated: str) -> str:
    """The mutated line as "before  ==>  after" (whitespace squeezed)."""
    old, new = [], []
    for line in difflib.ndiff(original.splitlines(), mutated.splitlines()):
        if line.startswith("- "):
            old.append(" ".join(line[2:].split()))
        elif line.startswith("+ "):
            new.append(" ".join(line[2:].split()))
    return f"{' / '.join(old)}  ==>  {' / '.join(new)}"


def compile_to(text: str, folder: Path) -> bytes | None:
    """Compile ``text`` as folder/kernel.c to folder/kernel.so with the kernels' flags
    (and no undefined symbol);
    the library's bytes, or None if it does not compile. The same file names every time,
    so that two sources of the same machine code give the same bytes."""
    import ckernel
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "kernel.c").write_text(text)
    library = folder / "kernel.so"
    library.unlink(missing_ok=True)
    # -z defs: a mutant that calls a function nowhere defined (i(0-1) for i0) fails to
    # link here instead of failing to load in the tests
    command = [*ckernel.compiler().split(), *ckernel.FLAGS, "-o", "kernel.so", "kernel.c",
               "-lm", "-Wl,-z,defs"]
    try:
        done = subprocess.run(command, cwd=folder, capture_output=True,
                              timeout=COMPILE_TIMEOUT)
    except subprocess.TimeoutExpired:
        return None
    return library.read_bytes() if done.returncode == 0 and library.is_file() else None


class _Counts:
    """A pytest plugin that writes "passed skipped failed" to a file at the end."""

    def __init__(self, path: Path) -> None:
        self.path, self.counts = path, {"passed": 0, "skipped": 0, "failed": 0}

    def pytest_runtest_logreport(self, report) -> None:
        if report.when == "call" or report.outcome != "passed":
            key = report.outcome if report.outcome in self.counts else "failed"
            self.counts[key] += 1

    def pytest_sessionfinish(self) -> None:
        self.path.write_text(" ".join(str(self.counts[k]) for k in self.counts))


def _child(core: str, library: Path, counts: Path | None) -> None:
    """In the forked child: the core's tests with ``library`` as its kernel; never returns."""
    try:
        import ctypes
        import importlib

        import ckernel
        import pytest
        source = Path(importlib.import_module(CORES[core]).KERNEL_SOURCE).resolve()
        original = ckernel.load
        lib = ctypes.CDLL(str(library))

        def load(path):
            return (lib, "") if Path(path).resolve() == source else original(path)

        ckernel.load = load
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        plugins = [_Counts(counts)] if counts else []
        code = pytest.main([*OPTIONS, *tests_of(core)], plugins=plugins)
    except BaseException:
        code = 3
    os._exit(int(code))


def _outcome(status: int) -> str:
    if os.WIFSIGNALED(status):
        return "crashed"
    code = os.waitstatus_to_exitcode(status)
    return {0: "survived", 1: "killed"}.get(code, f"error (pytest exit {code})")


def run_tests(core: str, library: Path, counts: Path | None = None,
              timeout: float = TIMEOUT) -> str:
    """The outcome of the core's tests against ``library`` (one forked child)."""
    pid = os.fork()
    if pid == 0:
        os.setpgid(0, 0)
        _child(core, library, counts)
    start = time.monotonic()
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return _outcome(status)
        if time.monotonic() - start > timeout:
            os.killpg(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return "timeout"
        time.sleep(0.01)


def normal_counts(core: str) -> tuple[int, int, int]:
    """(passed, skipped, failed) of a normal pytest run of the core's test files."""
    done = subprocess.run([sys.executable, "-m", "pytest", *OPTIONS[1:], "-rN",
                           *tests_of(core)], cwd=ROOT, capture_output=True, text=True)
    last = (done.stdout.strip().splitlines() or [""])[-1]
    found = {word: int(n) for n, word in re.findall(r"(\d+) (\w+)", last)}
    return (found.get("passed", 0), found.get("skipped", 0),
            found.get("failed", 0) + found.get("error", 0) + found.get("errors", 0))


def self_check(core: str, text: str) -> bytes:
    """The unmutated library's bytes, once the unmutated kernel, compiled and loaded as
    the mutants are, passes the same tests as a normal run; RefusalError otherwise."""
    folder = WORK / core / f"original-{os.getpid()}"
    library = compile_to(text, folder)
    if library is None:
        raise RefusalError(f"{core}/kernel.c: the unmutated kernel does not compile with "
                           f"ckernel.FLAGS")
    if compile_to(text, folder) != library:
        raise RefusalError(f"{core}/kernel.c: two compiles of the same source differ, so "
                           f"'same machine code' cannot be judged")
    normal = normal_counts(core)
    if normal[0] == 0 or normal[2]:
        raise RefusalError(f"{core}: a normal run of {' '.join(tests_of(core))} gives "
                           f"{normal[0]} passed, {normal[2]} failed: fix the tests first")
    counts = folder / "counts.txt"
    counts.unlink(missing_ok=True)
    outcome = run_tests(core, folder / "kernel.so", counts)
    mine = tuple(int(n) for n in counts.read_text().split()) if counts.is_file() else None
    if outcome != "survived" or mine != normal:
        got = "a pass" if outcome == "survived" else outcome
        raise RefusalError(f"{core}: the unmutated kernel gives {got} with (passed, skipped, "
                           f"failed) = {mine} in the mutation run, {normal} in a normal "
                           f"run: the run would not measure the tests")
    return library


def read_outcomes(path: Path) -> dict[str, str]:
    found = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            name, sep, state = line.rpartition(": ")
            if sep and not line.startswith("#"):
                found[name] = state
    return found


class Kernel:
    """The mutants of one kernel, checked and ready: its unmutated library, and its
    progress file (one per source of the kernel; a rerun resumes from it)."""

    def __init__(self, core: str) -> None:
        self.core = core
        self.text, self.mutants = generate(core)
        self.original = self_check(core, self.text)
        self.progress = progress_file(core)
        self.done = read_outcomes(self.progress)
        self.by_library: dict[str, str] = {}
        random.Random(0).shuffle(self.mutants)   # a run stopped early scored a random sample
        (WORK / core / "changes.txt").write_text("".join(
            f"{name}: {change_of(self.text, mutated)}\n" for name, mutated in self.mutants))

    def pending(self, survivors_only: bool) -> list[tuple[str, str]]:
        """The mutants to test: those not done yet (unless ``survivors_only``) and those
        whose tests passed or broke down, which the tests as they are now may kill (but
        those listed as equivalent)."""
        listed = equivalents()
        retest = [n for n, state in self.done.items() if n not in listed
                  and (state == "survived" or state.startswith("error"))]
        return [(n, m) for n, m in self.mutants
                if n in retest or (n not in self.done and not survivors_only)]

    def test(self, name: str, mutated: str) -> str:
        """The outcome of one mutant, written to the progress file."""
        folder = WORK / self.core / f"mutant-{os.getpid()}"   # one per running process
        library = compile_to(mutated, folder)
        key = hashlib.sha256(library).hexdigest() if library is not None else ""
        if library is None:
            outcome = "not compiled"
        elif library == self.original:
            outcome = SAME_CODE
        elif key in self.by_library:
            outcome = self.by_library[key]
        else:
            outcome = run_tests(self.core, folder / "kernel.so")
            self.by_library[key] = outcome
        with self.progress.open("a") as out:
            out.write(f"{name}: {outcome}\n")
        self.done[name] = outcome
        return outcome


def progress_file(core: str) -> Path:
    """The outcomes so far of the mutants of the kernel's current source, one line each
    as they come (the last line of a mutant wins)."""
    digest = hashlib.sha256(kernel_of(core).read_bytes()).hexdigest()[:16]
    return WORK / core / f"outcomes-{digest}.txt"


def mutate(cores: list[str], log, survivors_only: bool = False,
           shard: tuple[int, int] = (0, 1)) -> None:
    """The pending mutants of the kernels (Kernel.pending), the kernels' samples
    interleaved (a run stopped early has scored a random sample of each); with
    shard = (i, n), every n-th of them from the i-th (n runs side by side share them)."""
    kernels = [Kernel(core) for core in cores]
    queues = [[(k, n, m) for n, m in k.pending(survivors_only)][shard[0]::shard[1]]
              for k in kernels]
    for count, row in enumerate(itertools.zip_longest(*queues)):
        for kernel, name, mutated in filter(None, row):
            if kernel.test(name, mutated) == "survived":
                log(f"survived: {name}  {change_of(kernel.text, mutated)}")
        if count % 20 == 19:
            write_outcomes()
    write_outcomes()


def write_outcomes() -> None:
    """outcomes/c.txt from every kernel's progress file of its current sources."""
    rows = {}
    for core in CORES:
        rows.update(read_outcomes(progress_file(core)))
    if rows:
        OUTCOMES.write_text("".join(f"{n}: {rows[n]}\n" for n in sorted(rows, key=_order)))


def _order(name: str):
    kernel, _, rest = name.partition(":")
    line, _, index = rest.partition("#")
    return kernel, int(line), int(index)


def score(outcomes: dict[str, str], equivalent: dict[str, str]) -> list[str]:
    lines = []
    for core in CORES:
        names = [n for n in outcomes if n.startswith(f"{core}/")]
        if not names:
            continue
        built = [n for n in names if outcomes[n] != "not compiled"]
        same = [n for n in built if outcomes[n] == SAME_CODE]
        listed = [n for n in built if n in equivalent and outcomes[n] != SAME_CODE]
        live = [n for n in built if outcomes[n] != SAME_CODE and n not in equivalent]
        detected = [n for n in live if outcomes[n] in DETECTED]
        percent = 100.0 * len(detected) / len(live) if live else 100.0
        lines.append(f"{core}/kernel.c: {len(names)} mutants, {len(names) - len(built)} not "
                     f"compiled, {len(same) + len(listed)} equivalent ({len(same)} same "
                     f"machine code, {len(listed)} in equivalent_c.txt), {len(detected)} of "
                     f"{len(live)} detected: {percent:.1f} %")
        lines += [f"    {outcomes[n]}: {n}" for n in sorted(set(live) - set(detected),
                                                          key=_order)]
    killed = sorted((n for n in equivalent if outcomes.get(n) in DETECTED), key=_order)
    if killed:
        lines.append(f"equivalent_c.txt lists {len(killed)} mutants the tests detect, so "
                     f"not equivalent: " + ", ".join(killed[:5]))
    stale = sorted(set(equivalent) - set(outcomes))
    if stale:
        lines.append(f"equivalent_c.txt names {len(stale)} mutants not in the outcomes: "
                     + ", ".join(stale[:5]))
    return lines


def equivalents() -> dict[str, str]:
    found = {}
    if EQUIVALENT.is_file():
        for line in EQUIVALENT.read_text().splitlines():
            if line.strip() and not line.startswith("#"):
                name, _, reason = line.partition(" ")
                found[name] = reason.strip()
    return found


def main(argv: list[str]) -> int:
    os.chdir(ROOT)
    survivors_only = argv[:1] == ["--survivors"]
    argv = argv[1:] if survivors_only else argv
    shard = (0, 1)
    if argv[:1] == ["--shard"]:
        index, _, count = argv[1].partition("/")
        shard, argv = (int(index), int(count)), argv[2:]
    if argv == ["--score"]:
        if not OUTCOMES.is_file():
            print(f"c_kernels: no outcomes yet ({OUTCOMES.relative_to(ROOT)})")
            return 2
        print("\n".join(score(read_outcomes(OUTCOMES), equivalents())))
        return 0
    cores = argv or list(CORES)
    unknown = [c for c in cores if c not in CORES]
    if unknown:
        print(f"c_kernels: unknown kernel {unknown[0]!r} (choose from {', '.join(CORES)})")
        return 2
    sys.path[:0] = [str(ROOT), str(ROOT / "tests")]
    import pytest
    files = [f for core in cores for f in tests_of(core)]
    stdout = os.dup(1)
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    collected = pytest.main([*OPTIONS, "--collect-only", *files])  # imports them, once
    os.dup2(stdout, 1)
    if collected != 0:
        print(f"c_kernels: refusing to start: {' '.join(files)} do not collect")
        return 2
    start = time.monotonic()
    try:
        mutate(cores, lambda line: print(line, flush=True), survivors_only, shard)
    except RefusalError as why:
        print(f"c_kernels: refusing to start: {why}")
        return 2
    print(f"c_kernels {' '.join(cores)}: {time.monotonic() - start:.0f} s", flush=True)
    print("\n".join(score(read_outcomes(OUTCOMES), equivalents())))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
