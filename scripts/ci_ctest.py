#!/usr/bin/env python3
"""Runs `ctest --preset PRESET` and says how many tests skipped and why (CI, .ci/run).

    scripts/ci_ctest.py PRESET [ctest args ...]

The tests' JUnit report (ctest --output-junit) holds each skipped test's output, whose
GTEST_SKIP line gives the reason. Exit status: ctest's when it failed; otherwise 1 when a test
skipped for want of ../shared/data although ../shared/data is present (such a skip hides a
broken test), else 0.
"""
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def output(case):
    return "".join(e.text or "" for e in case.iter("system-out"))


def skip_reason(out):
    # GoogleTest prints "FILE:LINE: Skipped" and then the GTEST_SKIP message.
    lines = out.splitlines()
    for i, line in enumerate(lines):
        if line.rstrip().endswith(": Skipped") and i + 1 < len(lines) and lines[i + 1].strip():
            return lines[i + 1].strip()
    # A CTest SKIP_RETURN_CODE test (not GoogleTest) says "SKIPPED: why".
    for line in lines:
        if line.strip().startswith("SKIPPED:"):
            return line.strip()[len("SKIPPED:"):].strip()
    return "(no reason printed)"


def main(argv):
    if not argv:
        sys.exit(__doc__)
    preset, extra = argv[0], argv[1:]
    with tempfile.TemporaryDirectory() as tmp:
        junit = os.path.join(tmp, "junit.xml")
        rc = subprocess.call(["ctest", "--preset", preset, "--output-junit", junit] + extra, cwd=here)
        if not os.path.exists(junit):
            return rc or 1
        cases = list(ET.parse(junit).getroot().iter("testcase"))
    # CTest 3.25 reports a SKIP_REGEX skip as status "run": the GoogleTest marker tells.
    skipped = [(c.get("name"), skip_reason(output(c))) for c in cases
               if "[  SKIPPED ]" in output(c) or c.find("skipped") is not None]
    print(f"ci_ctest: {len(cases)} tests, {len(skipped)} skipped")
    for name, why in skipped:
        print(f"  skipped {name}: {why}")
    if rc != 0:
        return rc
    data = os.path.join(here, "..", "shared", "data")
    hidden = [n for n, why in skipped if "shared/data" in why]
    if os.path.isdir(data) and hidden:
        print(f"ci_ctest: {len(hidden)} test(s) skipped for ../shared/data although it is present: failing")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
