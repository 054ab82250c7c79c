"""The HTML report of a bench: self-contained, its tables and figures there, every failed or collided run listed
with a command that really replays it."""

from __future__ import annotations

import base64
import io
import json
import re
import shlex
from pathlib import Path
from types import SimpleNamespace

import pytest
from PIL import Image

from immunav.framework import LaserSpec, SimConfig, WorldConfig
from immunav.framework.batch import ResultStore, sim_config_to_dict
from immunav.framework.cli import main
from immunav.framework.viz.report import render_report, replay_argv, training_histories


@pytest.fixture(scope="module")
def bench_db(tmp_path_factory):
    """A small bench of runs of 2 cycles: the learning idiotypic arbiter and the random one (which fails)."""
    db = tmp_path_factory.mktemp("bench") / "b.sqlite"
    argv = ["bench", "--arbiters", "idiotypic:learn=true,random", "--seeds", "3", "--cycles", "2"]
    argv += ["--time-limit", "20", "--motion", "kinematic", "--workers", "1", "--db", str(db), "--json"]
    assert main(argv) == 0
    with ResultStore(db, readonly=True) as store:
        rows = store.rows()
    return db, rows


def _images(page: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)]


def test_the_report_is_one_self_contained_page(bench_db) -> None:
    db, rows = bench_db
    page = render_report(rows, db=str(db))
    assert page.startswith("<!DOCTYPE html>") and "<script" not in page
    assert not re.search(r'(src|href)="(?!data:|#)', page)  # nothing to fetch: every src/href is inline
    imgs = _images(page)
    assert len(imgs) == page.count("<img") == 5  # times, success, collisions, each seed's run, learning curves
    for data in imgs:
        with Image.open(io.BytesIO(data)) as im:
            assert im.format == "PNG" and im.width > 300
    summary = page[page.index('<table class="summary">') : page.index("</table>")]
    assert summary.count("<tr>") == 1 + 2 and "idiotypic-v1:learn=True" in summary and "random-v0" in summary
    assert 'id="learning"' in page and 'id="tests"' in page and "p (Holm)" in page


def test_every_failed_or_collided_run_is_listed_with_a_command_that_replays_it(bench_db, capsys) -> None:
    db, rows = bench_db
    page = render_report(rows, db=str(db))
    bad = [r for r in rows if r.metrics["collisions"] or r.metrics["passes"] < r.metrics["cycles"]]
    assert bad, "the random arbiter fails cycles of 20 s"
    listed = re.findall(r'<code class="cmd">([^<]+)</code>', page)
    assert len(listed) == len(bad)
    capsys.readouterr()
    for row in bad[:2]:  # run two of them again, exactly as the page says
        cmd = shlex.split(listed[[r.id for r in sorted(bad, key=lambda r: (r.arbiter, r.seed))].index(row.id)])
        assert cmd[:2] == ["immunav", "run"]
        assert main([*cmd[1:], "--json"]) == 0
        again = json.loads(capsys.readouterr().out)
        assert {k: again[k] for k in row.metrics} == row.metrics


def test_settings_run_has_no_option_for_fall_back_to_bench_replay() -> None:
    def row(sim: SimConfig) -> SimpleNamespace:
        plugins = {"arbiter": "random-v0", "arbiter_options": {}, "scenario": "one-door-v0", "scenario_options": {}}
        return SimpleNamespace(seed=4, config={**plugins, "sim": sim_config_to_dict(sim)})

    assert replay_argv(row(SimConfig(door_tol=0.5))) is None  # no option of immunav run sets the door band
    kin = SimConfig(world=WorldConfig(motion="kinematic", laser=LaserSpec(beams=91)), cycles=3)
    assert replay_argv(row(kin)) == [
        *("run", "--scenario", "one-door-v0", "--arbiter", "random-v0", "--seed", "4"),
        *("--cycles", "3", "--laser-beams", "91", "--motion", "kinematic"),
    ]


def test_a_training_history_is_plotted(bench_db, tmp_path) -> None:
    db, rows = bench_db
    mapping = tmp_path / "trained.json"
    hist = [{"generation": g, "best": 0.01 * (g + 1), "mean": 0.005 * (g + 1), "sigma": 1.0} for g in range(4)]
    mapping.write_text(json.dumps({"provenance": {"history": hist}}))
    assert training_histories(rows, [mapping]) == {str(mapping): hist}
    page = render_report(rows, db=str(db), histories=[mapping])
    assert 'id="training"' in page and len(_images(page)) == 6


def test_immunav_report_writes_the_page_and_refuses_what_it_cannot_use(bench_db, tmp_path, capsys) -> None:
    db, _rows = bench_db
    out = tmp_path / "r.html"
    assert main(["report", str(db), "-o", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"] == 6 and out.read_text().endswith("</html>\n")
    for argv, message in (
        ([str(tmp_path / "none.sqlite")], "does not exist"),
        ([str(db), "-o", str(tmp_path / "r.txt")], "must end in .html"),
        ([str(db), "-o", str(tmp_path / "no" / "r.html")], "does not exist"),
        ([str(db), "--history", str(tmp_path / "h.json")], "does not exist"),
    ):
        assert main(["report", *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1


def test_the_report_is_not_written_through_a_symlink_planted_beside_it(bench_db, tmp_path) -> None:
    db, _rows = bench_db
    victim, out = tmp_path / "victim.txt", tmp_path / "r.html"
    victim.write_text("untouched")
    (tmp_path / "r.html.tmp").symlink_to(victim)  # where a fixed temporary name would be
    assert main(["report", str(db), "-o", str(out)]) == 0
    assert victim.read_text() == "untouched" and out.read_text().endswith("</html>\n") and not out.is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html", "r.html.tmp", "victim.txt"]  # no temporary left


_CHROMIUM, _DRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")


@pytest.mark.skipif(
    not (_CHROMIUM.exists() and _DRIVER.exists()),
    reason="no Chromium installed: apt-get install chromium chromium-driver (CI installs them)",
)
def test_the_report_renders_in_headless_chromium(bench_db, tmp_path) -> None:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    db, rows = bench_db
    page = tmp_path / "report.html"
    assert main(["report", str(db), "-o", str(page)]) == 0
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(_CHROMIUM)
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1200,900"):
        opts.add_argument(arg)
    opts.add_argument("--host-resolver-rules=MAP * ~NOTFOUND")  # no network: the page must not need it
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(str(_DRIVER)), options=opts)
    try:
        driver.get(page.as_uri())
        assert driver.title == "immunav report: b.sqlite"
        images = driver.execute_script(
            "return [...document.images].map(i => [i.alt, i.complete, i.naturalWidth, i.naturalHeight])"
        )
        assert len(images) == 5 and all(ok and w > 300 and h > 200 for _alt, ok, w, h in images), images
        assert driver.execute_script("return document.querySelectorAll('table.summary tbody tr').length") == 2
        trouble = driver.execute_script("return document.querySelectorAll('table.trouble tbody tr').length")
        assert trouble == sum(r.metrics["collisions"] > 0 or r.metrics["passes"] < r.metrics["cycles"] for r in rows)
        fetched = driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
        assert all(name.startswith("data:") for name in fetched), fetched
        errors = [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert errors == []
        shot = tmp_path / "report.png"
        assert driver.save_screenshot(str(shot))
    finally:
        driver.quit()
    with Image.open(shot) as im:
        assert im.width >= 1000 and im.height >= 600
        assert len(im.convert("RGB").getcolors(maxcolors=1 << 20) or []) > 100  # the page, not a blank window
