"""MISRA C:2012 (issue 30 item 3): cppcheck's MISRA addon on the C the templates write, counted by rule
against the deviation table of the bundle README; a count above its row, or a rule without one, fails."""

from __future__ import annotations

import re
import shutil
import subprocess
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BUNDLE = ROOT / "generated" / "c"
TEMPLATE_WRITTEN = ("tsa_controller.c", "tsa_controller.h", "tsa_config.h", "tsa_types.h")
_FINDING = re.compile(r"^(?:.*/)?([\w.]+):\d+:\d+: \w+: .*\[misra-c2012-(\d+\.\d+)\]$", re.M)
_ROW = re.compile(r"^\| (\d+\.\d+) \| (\d+) \| .+ \|$", re.M)


def findings(cppcheck_output: str) -> Counter:
    """Findings per MISRA rule in the template-written files of cppcheck's output."""
    return Counter(rule for name, rule in _FINDING.findall(cppcheck_output) if name in TEMPLATE_WRITTEN)


def deviation_table(readme: str) -> dict[str, int]:
    """The README's MISRA section: rule -> the findings it allows."""
    section = readme.split("## MISRA C:2012", 1)[1].split("\n## ", 1)[0]
    return {rule: int(n) for rule, n in _ROW.findall(section)}


def test_parsers_on_a_sample():
    out = (
        "tsa_controller.c:20:61: style: misra violation (use --rule-texts=<file> to get proper output) "
        "[misra-c2012-12.1]\ntriad_model.h:3:1: style: misra violation "
        "[misra-c2012-2.5]\na/tsa_config.h:9:9: style: misra violation [misra-c2012-2.5]\n"
    )
    assert findings(out) == Counter({"12.1": 1, "2.5": 1})
    assert deviation_table(
        "## MISRA C:2012\n| rule | findings | why |\n|---|---|---|\n| 15.6 | 3 | x |\n\n## Next\n| 1.1 | 9 "
        "| y |\n"
    ) == {"15.6": 3}


@pytest.mark.skipif(shutil.which("cppcheck") is None, reason="needs cppcheck (make deps)")
def test_misra_findings_within_the_deviation_table(tmp_path):
    # On a copy: cppcheck writes its .dump and .ctu-info beside the sources, which a check-generated test
    # running at the same time would see in generated/c.
    bundle = tmp_path / "c"
    shutil.copytree(BUNDLE, bundle)
    proc = subprocess.run(
        ["cppcheck", "--addon=misra", "-q", "--std=c99", "tsa_controller.c"],
        cwd=bundle,
        capture_output=True,
        text=True,
        timeout=600,
    )
    out = proc.stdout + proc.stderr
    # the addon ran: it reports on CasADi's header, which is not counted
    assert "[misra-c2012-" in out, out[-2000:]
    found = findings(out)
    table = deviation_table((BUNDLE / "README.md").read_text())
    over = {rule: (n, table.get(rule, 0)) for rule, n in found.items() if n > table.get(rule, 0)}
    assert not over, (
        f"MISRA findings above the bundle README's deviation table (rule: found, allowed): {over}"
    )
