"""The hard-case catalog (issue 5) as a table: each case's invariant, its bound, what was measured,
and what the solve cost (seconds, elements, shots), from one run of tests/core/hard_cases.

    .venv/bin/python benchmarks/hard_cases_table.py [-k EXPR]    # about 5 minutes here

Writes benchmarks/results/hard_cases.md. The tests record their measurements (conftest.record); a
row whose test is a strict xfail (a known failure with its measured number) says so. Item 10 (size)
is benchmarks/memory_scaling.py; item 12 (random scenes) asserts invariants without a number."""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "benchmarks", "results", "hard_cases.md")


def outcomes(junit):
    """test name -> passed / failed / xfail / skipped, from pytest's junit XML."""
    out = {}
    for case in ET.parse(junit).getroot().iter("testcase"):
        status = "passed"
        for child in case:
            if child.tag == "skipped":
                status = "xfail" if child.get("type") == "pytest.xfail" else "skipped"
            elif child.tag in ("failure", "error"):
                status = "FAILED"
        out[case.get("name")] = status
    return out


def fmt(x):
    if isinstance(x, float):
        return f"{x:.3g}"
    return "" if x is None else str(x)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-k", default=None, help="pytest -k expression (a subset of the catalog)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        report, junit = os.path.join(tmp, "records.json"), os.path.join(tmp, "junit.xml")
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/core/hard_cases",
               f"--junitxml={junit}"] + (["-k", args.k] if args.k else [])
        proc = subprocess.run(cmd, cwd=ROOT, env=dict(os.environ, HARD_CASES_REPORT=report))
        rows = json.load(open(report)) if os.path.exists(report) else []
        status = outcomes(junit) if os.path.exists(junit) else {}
    lines = ["# Hard-case catalog: measured error and cost", "",
             f"`python benchmarks/hard_cases_table.py` (pytest exit code {proc.returncode}); one row per "
             "recorded measurement. seconds / elements / shots are the solve's own stats (blank where "
             "the row measures no single solve).", "",
             "| item | test | status | invariant | bound | measured | s | elements | shots |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append("| " + " | ".join([r["item"].replace("test_", ""), r["test"].split("[", 1)[-1].rstrip("]"),
                                         status.get(r["test"], "?"), r["invariant"].replace("|", "\\|"),
                                         fmt(r["tolerance"]),
                                         fmt(r["measured"]), fmt(r.get("seconds")), fmt(r.get("elements")),
                                         fmt(r.get("shots"))]) + " |")
    with open(OUT, "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"written {OUT}")
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
