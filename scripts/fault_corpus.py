"""The bad-input corpus of the reliability work: every malformed input that tests/malformed.py
makes from the shipped files' schemas (scenario, occupant, sweep, --set), and output faults
(FAULTS: --out aimed at a user's folder, a file, the current, parent or home directory, /proc,
a name too long), each run through the `vom` command in its own folder, judged on five counts:

    clear     exit status 2 (or 1 for sweeps whose cases failed), one 'Error:' message that
              names the key, no traceback
    traceback an exception escaped (CliRunner's exception is not SystemExit) or 'Traceback' printed
    left      anything in the case's folder besides its input files afterwards (faults: any
              change to the user's files around the run)
    accepted  exit status 0: a malformed input was run as if it were fine
    unnamed   refused but the message does not name the key

Usage: python scripts/fault_corpus.py [--kind scenario|occupant|sweep|set|vehicle|fault] [--show N]
Prints a table and the first failures; exits 1 when any case is not clear.
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import malformed
from click.testing import CliRunner

from vom_mj.cli import main as cli

judge = malformed.judge   # (verdict, output) of one malformed input, in a fresh folder


# ---------------------------------------------------------------------------------------------
# Faults: a valid short run aimed at an output it must not or cannot write. Each runs in a
# folder holding a user's files (mydata/, a file, a link); none of them may change.

SHORT = ["run", "side", "--set", "duration=0.003", "--no-video"]


def _user_files(folder: Path) -> None:
    (folder / "mydata" / "sub").mkdir(parents=True)
    (folder / "mydata" / "results.xlsx").write_bytes(b"precious")
    (folder / "mydata" / "sub" / "notes.txt").write_text("keep me")
    (folder / "file.txt").write_text("mine")
    (folder / "link").symlink_to(folder / "mydata")
    (folder / "work").mkdir()


def _tree(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() and not p.is_symlink()
                                       else None) for p in sorted(root.rglob("*"))}


FAULTS = {  # name -> (--out relative to the case folder, or an absolute path; the key named)
    "user folder": ("mydata", "mydata"),
    "user sub-folder": ("mydata/sub", "sub"),
    "a file": ("file.txt", "file.txt"),
    "under a file": ("file.txt/out", "file.txt"),
    "a symbolic link": ("link", "link"),
    "current directory (.)": (".", "current directory"),
    "current directory (absolute)": ("{cwd}", "current directory"),
    "parent of the current directory": ("..", "holds the current directory"),
    "home directory": ("~", "refused"),
    "file-system root": ("/", "refused"),
    "/proc": ("/proc/vom-out", "/proc"),
    "/sys": ("/sys/vom-out", "/sys"),
    "name too long": ("n" * 300, "too long"),
    "empty --out": ("", "--out"),
}


def fault_cases() -> list[tuple[str, str, str]]:
    return [(name, out, key) for name, (out, key) in FAULTS.items()]


def judge_fault(name: str, out: str, key: str) -> tuple[str, str]:
    with tempfile.TemporaryDirectory(prefix="vom-fault-") as tmp:
        folder = Path(tmp)
        _user_files(folder)
        cwd = folder / "work"
        before = _tree(folder)
        old_home = os.environ.get("HOME")
        os.environ["HOME"] = str(folder)
        old = os.getcwd()
        os.chdir(cwd)
        try:
            target = out.format(cwd=cwd)
            if target and not target.startswith(("/", "~", ".")):
                target = str(folder / target)
            res = CliRunner().invoke(cli, [*SHORT, "--out", target])
        finally:
            os.chdir(old)
            if old_home is None:
                os.environ.pop("HOME", None)
            else:
                os.environ["HOME"] = old_home
        after = _tree(folder)
    text = res.output
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        return "traceback", f"{type(res.exception).__name__}: {res.exception}"
    if "Traceback" in text:
        return "traceback", text
    if res.exit_code == 0:
        return "accepted", text[-300:]
    if after != before:
        changed = sorted(set(after) ^ set(before)) or [k for k in after if after[k] != before[k]]
        return "left", f"changed {changed[:5]}; {text[-200:]}"
    if key.lower() not in text.lower():
        return "unnamed", text[-300:]
    return "clear", text


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kind", choices=["scenario", "occupant", "sweep", "set", "vehicle", "fault"])
    ap.add_argument("--show", type=int, default=15)
    a = ap.parse_args()
    cases = [c for c in malformed.all_cases() if a.kind in (None, c.kind)]
    counts = collections.Counter()
    bad = []
    for case in cases:
        verdict, out = judge(case)
        counts[(case.kind, verdict)] += 1
        if verdict != "clear":
            bad.append((case.label, " ".join(case.args), verdict, out))
    if a.kind in (None, "fault"):
        for name, out, key in fault_cases():
            verdict, text = judge_fault(name, out, key)
            counts[("fault", verdict)] += 1
            cases.append(name)
            if verdict != "clear":
                bad.append((f"fault: {name}", f"--out {out[:60]}", verdict, text))
    kinds = sorted({k for k, _ in counts})
    verdicts = list(malformed.VERDICTS)
    print(f"{'input':10s} {'cases':>6s} " + " ".join(f"{v:>9s}" for v in verdicts))
    for k in kinds:
        n = sum(counts[(k, v)] for v in verdicts)
        print(f"{k:10s} {n:6d} " + " ".join(f"{counts[(k, v)]:9d}" for v in verdicts))
    total = len(cases)
    print(f"{'all':10s} {total:6d} " + " ".join(
        f"{sum(counts[(k, v)] for k in kinds):9d}" for v in verdicts))
    for label, args, verdict, out in bad[:a.show]:
        print(f"\n[{verdict}] {label}\n  {args}\n  {out.strip()[:400]}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
