"""Mutation score from ``mutmut results --all true`` on stdin, per group of mutant globs.

    python -m mutmut results --all true | python tests/mutation/score.py GLOB...

score = detected / (mutants - equivalent), where detected is killed, timeout or segfault
(a mutant that makes the tests hang or crash is caught too), killed in a fresh process
(mutants/fresh-kills.txt, from tests/mutation/fresh.py), or killed or timed out under
tests/mutation/targeted.py (marked "(targeted)" in combined outcomes), and the equivalent
mutants are those of tests/mutation/equivalent.txt (one per line: name, then its reason). Every
other outcome (survived, no tests, suspicious, not checked) counts against the score
and is listed. The cores are plant, actuator, controller; the engine ssp.cosim and
ssp.description.

    ... | python tests/mutation/score.py --previous EARLIER.txt GLOB...

takes the outcome of every mutant this run did not check from EARLIER.txt (lines
"name: outcome", as ``mutmut results --all true`` prints them, saved from a complete run
of the same source): a rerun of some mutants after tests were added (mutmut then forgets
the others) scores with the complete run's outcomes for the rest. Several files,
``--previous LATER.txt,EARLIER.txt``, are read newest first.

    ... | python tests/mutation/score.py --outcomes [--previous ...] GLOB...

prints the combined outcomes instead (one "name: outcome" line each, fresh-process kills
included), for tests/mutation/outcomes/.
"""
from __future__ import annotations

import fnmatch
import sys
from pathlib import Path

DETECTED = {"killed", "timeout", "segfault", "killed in a fresh process",
            "killed (targeted)", "timeout (targeted)"}  # the last two: tests/mutation/targeted.py
GROUPS = {"cores": ("plant.*", "actuator.*", "controller.*"),
          "engine": ("ssp.cosim.*", "ssp.description.*")}


def equivalents(path: Path) -> dict[str, str]:
    found = {}
    for line in path.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, reason = line.partition(" ")
            found[name] = reason.strip()
    return found


def read_outcomes(lines) -> dict[str, str]:
    found = {}
    for line in lines:
        name, sep, state = line.strip().rpartition(": ")
        if sep:
            found[name] = state
    return found


def main(globs: list[str]) -> int:
    status = read_outcomes(sys.stdin)
    outcomes = globs[:1] == ["--outcomes"]
    globs = globs[1:] if outcomes else globs
    if globs[:1] == ["--previous"]:
        for path in globs[1].split(","):  # newest first: each fills what is still open
            earlier = read_outcomes(Path(path).read_text().splitlines())
            for name, state in status.items():
                if state == "not checked" and name in earlier:
                    status[name] = earlier[name]
        globs = globs[2:] or ["*"]
    equivalent = equivalents(Path(__file__).with_name("equivalent.txt"))
    fresh = Path("mutants/fresh-kills.txt")
    for name in (fresh.read_text().split() if fresh.is_file() else ()):
        if status.get(name) == "survived":
            status[name] = "killed in a fresh process"
    wanted = [n for n in status if any(fnmatch.fnmatchcase(n, g) for g in globs)]
    if outcomes:
        print("".join(f"{n}: {status[n]}\n" for n in sorted(wanted)), end="")
        return 0
    for group, patterns in GROUPS.items():
        names = [n for n in wanted if any(fnmatch.fnmatchcase(n, p) for p in patterns)]
        if not names:
            continue
        eq = [n for n in names if n in equivalent]
        live = [n for n in names if n not in equivalent]
        detected = [n for n in live if status[n] in DETECTED]
        missed = sorted(n for n in live if status[n] not in DETECTED)
        score = 100.0 * len(detected) / len(live) if live else 100.0
        print(f"{group}: {len(names)} mutants, {len(eq)} equivalent, {len(detected)} of "
              f"{len(live)} detected: {score:.1f} %")
        unchecked = [n for n in missed if status[n] == "not checked"]
        if unchecked:
            checked = len(live) - len(unchecked)
            print(f"    {len(unchecked)} not checked (an interrupted run); of the {checked} "
                  f"checked, {100.0 * len(detected) / max(checked, 1):.1f} % detected")
        for n in missed:
            if status[n] != "not checked":
                print(f"    {status[n]}: {n}")
    stale = sorted(n for n in set(equivalent) - set(status)
                   if any(fnmatch.fnmatchcase(n, g) for g in globs))
    if stale:
        print(f"equivalent.txt names {len(stale)} mutants mutmut no longer makes: "
              + ", ".join(stale[:5]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or ["*"]))
