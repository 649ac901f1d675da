"""The report is a page people open: generate it with the CLI, then open it in a real headless
browser (Debian's Chromium) and fail on a missing image, a dangling link or an empty table."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT

BROWSER = shutil.which("chromium-headless-shell") or shutil.which("chromium")
needs_browser = pytest.mark.skipif(
    BROWSER is None, reason="needs chromium-headless-shell (make deps installs it)"
)

# Loads the report in an iframe (file:// pages may read each other with --allow-file-access-from-files)
# and writes what the browser saw into its own DOM, which --dump-dom prints.
CHECKER = """<!DOCTYPE html><html><body><pre id="result">pending</pre>
<iframe id="f" src="REPORT" style="width:1200px;height:800px"></iframe>
<script>
document.getElementById("f").addEventListener("load", function () {
  var out = {images: 0, broken: [], anchors: 0, dangling: [], tables: 0, empty_tables: [], links: []};
  try {
    var d = this.contentDocument;
    d.querySelectorAll("img").forEach(function (im) {
      out.images++;
      if (!(im.complete && im.naturalWidth > 0)) out.broken.push(im.getAttribute("src"));
    });
    d.querySelectorAll("a[href]").forEach(function (a) {
      var h = a.getAttribute("href");
      if (h.charAt(0) === "#") { out.anchors++; if (!d.getElementById(h.slice(1))) out.dangling.push(h); }
      else out.links.push(h);
    });
    d.querySelectorAll("table").forEach(function (t, i) {
      out.tables++;
      var filled = Array.prototype.filter.call(t.querySelectorAll("td"),
                                               function (c) { return c.textContent.trim() !== ""; });
      if (!filled.length) out.empty_tables.push(i);
    });
    out.title = d.title;
  } catch (e) { out.error = String(e); }
  document.getElementById("result").textContent = "RESULT " + JSON.stringify(out) + " END";
});
</script></body></html>
"""


def open_in_browser(page: Path, tmp: Path) -> dict:
    """What a headless Chromium sees of ``page``: images loaded, anchors resolved, tables filled."""
    checker = tmp / "checker.html"
    checker.write_text(CHECKER.replace("REPORT", page.resolve().as_uri()))
    proc = subprocess.run(
        [
            BROWSER,
            "--no-sandbox",
            "--disable-gpu",
            "--allow-file-access-from-files",
            "--virtual-time-budget=10000",
            "--dump-dom",
            checker.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    m = re.search(r"RESULT (\{.*?\}) END", proc.stdout)
    assert m, proc.stdout[-2000:] + proc.stderr[-2000:]
    seen = json.loads(m.group(1))
    assert "error" not in seen, seen
    return seen


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "report"
    proc = subprocess.run(
        [sys.executable, "-m", "validate", "run", "--scenario", "roll", "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    return out


def test_cli_writes_metrics_and_report(report):
    metrics = json.loads((report / "metrics.json").read_text())
    m = metrics["scenarios"]["roll"]
    for key in ("max_abs_error_deg", "rms_error_deg", "sim_time_s", "wall_time_s"):
        assert key in m
    assert "roll_auto" in metrics["scenarios"]  # beside the paper's gains, the auto-gains row
    html = (report / "index.html").read_text()
    assert "Paper vs this simulation" in html and 'src="roll.png"' in html
    assert (report / "roll.png").stat().st_size > 10_000


@needs_browser
def test_report_opens_in_a_browser_with_every_image_link_and_table(report, tmp_path):
    seen = open_in_browser(report / "index.html", tmp_path)
    assert seen["title"] and seen["images"] >= 2 and seen["tables"] >= 1, seen
    assert seen["broken"] == [] and seen["dangling"] == [] and seen["empty_tables"] == [], seen
    for link in seen["links"]:  # links to other report pages or files
        assert (report / link.split("#")[0]).exists(), link


@needs_browser
def test_browser_check_catches_a_broken_report(report, tmp_path):
    """The check can fail: a deleted figure, a dangling anchor and an emptied table are each reported."""
    broken = tmp_path / "broken"
    shutil.copytree(report, broken)
    (broken / "roll.png").unlink()
    html = (broken / "index.html").read_text()
    html = html.replace(
        "</body>", '<a href="#nowhere">x</a><table><tr><th>h</th></tr><tr><td> </td></tr></table></body>'
    )
    (broken / "index.html").write_text(html)
    seen = open_in_browser(broken / "index.html", tmp_path)
    assert "roll.png" in seen["broken"] and "#nowhere" in seen["dangling"] and seen["empty_tables"], seen


def test_the_first_screen_says_what_was_run_and_whether_it_met_its_goal(report):
    """The report's cards: the roll run decides Tracking (its auto row, against the paper's bound); what
    the report did not run is "not run", never a pass; the page shows one card per capability."""
    from validate.experiments.scenarios import PAPER_TRACKING_BOUND_DEG
    from validate.report.glance import MET, MISSED, NOT_RUN, verdicts

    metrics = json.loads((report / "metrics.json").read_text())
    cards = {v.capability: v for v in verdicts(metrics, None, {}, PAPER_TRACKING_BOUND_DEG)}
    roll = metrics["scenarios"]["roll_auto"]
    expected = (
        MET if roll["faults"] == 0 and max(roll["max_abs_error_deg"]) <= PAPER_TRACKING_BOUND_DEG else MISSED
    )
    assert (
        cards["Tracking"].status == expected
        and f"{max(roll['max_abs_error_deg']):.3f}°" in cards["Tracking"].headline
    )
    assert {k for k, v in cards.items() if v.status == NOT_RUN} == set(cards) - {"Tracking"}
    page = (report / "index.html").read_text()
    assert page.index('id="glance"') < page.index("Paper vs this simulation")
    assert page.count('<div class="card') == len(cards)


def test_a_missed_fault_or_a_failed_identification_is_not_a_pass():
    from validate.report.glance import MET, MISSED, verdicts

    case = {"expected_bit": "slack", "detected": True, "within_deadline": True}
    for cases, status in (
        ({"a": case, "b": case}, MET),
        ({"a": case, "b": {**case, "within_deadline": False}}, MISSED),
        ({"a": case, "step": {"expected_bit": "", "detected": False}}, MET),
    ):
        cards = {v.capability: v for v in verdicts({}, {"cases": cases}, {}, 1.8)}
        assert cards["Fault detection"].status == status, cases
    bad = {"identification": {"error": "--log: expected at least 100 rows", "log": "excite"}}
    assert {v.capability: v for v in verdicts(bad, None, {}, 1.8)}["Identification"].status == MISSED
    far = {
        "identification": {"stiffness_rel_error": 0.2, "radius_rel_error": 0.0, "first_moment_rel_error": 0.0}
    }
    assert {v.capability: v for v in verdicts(far, None, {}, 1.8)}["Identification"].status == MISSED


def test_fault_names_cover_every_bit_of_the_fault_word():
    """The report, the summary table and the terminal name each fault bit from derive/constants.py FAULTS,
    the adaptation's bit 6 included (a page that names bits 0-5 only prints it as "none")."""
    from derive.constants import FAULTS
    from validate.commands import fault_names
    from validate.report import page

    assert len(FAULTS) == 7
    for i, (name, _) in enumerate(FAULTS):
        assert page._fault_names(1 << i) == name and fault_names(1 << i) == name
    assert page._fault_names(0) == "none" and page._fault_names((1 << 6) | (1 << 3)) == "slack, adapt"
    assert page._fault_names(1 << 9) == "bit 9"


def test_scenario_table_cells_are_the_numbers_of_metrics_json(report):
    """Each scenario row of the report's table against metrics.json, parsed from the HTML: the max and rms
    errors per axis (2 decimals), the faults by name, holds, simulated seconds, each in its own column."""
    from derive.constants import fault_names

    metrics = json.loads((report / "metrics.json").read_text())["scenarios"]
    html = (report / "index.html").read_text()
    table = html.split('<h2 id="scenarios">', 1)[1].split("</table>", 1)[0]
    rows = {}
    for match in re.finditer(r"<tr><td><a href=\"#([^\"]+)\">(.*?)</tr>", table, re.S):
        cells = [
            re.sub(r"<[^>]+>", " ", c).strip()
            for c in re.findall(r"<td[^>]*>(.*?)</td>", "<td>" + match.group(2), re.S)
        ]
        rows[match.group(1)] = cells
    assert set(rows) == set(metrics) and len(rows) >= 2

    def nums(text):
        return [float(v) for v in re.findall(r"-?\d+\.\d+", text)]

    for key, m in metrics.items():
        cells = rows[key]
        assert nums(cells[3]) == pytest.approx([round(v, 2) for v in m["max_abs_error_deg"]], abs=0.0051), (
            key,
            cells,
        )
        assert nums(cells[4]) == pytest.approx([round(v, 2) for v in m["rms_error_deg"]], abs=0.0051), (
            key,
            cells,
        )
        assert cells[5] == fault_names(m["faults"]) and cells[6] == ("yes" if m["holds"] else "no")
        assert float(cells[7]) == pytest.approx(m["sim_time_s"], abs=0.051)
