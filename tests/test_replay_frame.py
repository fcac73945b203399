"""The HTML replay's frame follows the robot, whichever way it travels (a reversal, a turn).

The page's own script is run under Node.js with a stand-in for the browser's document and
canvas (the test is skipped where Node.js is not installed).
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.output.render import html_data, load_replay, render_html
from robomotion_actors.runs.builders import cube

ROOT = Path(__file__).resolve().parent.parent

NODE = shutil.which("node")

HARNESS = r"""
const fs = require("fs");
const html = fs.readFileSync(process.argv[2], "utf8");
const data = html.match(/<script id="data" type="application\/json">([\s\S]*?)<\/script>/)[1];
const code = html.match(/<script>\n"use strict";([\s\S]*?)<\/script>/)[1];
const ctx2d = new Proxy({}, {get: (t, k) => (k in t ? t[k] : () => {}),
                             set: (t, k, v) => { t[k] = v; return true; }});
const el = () => ({textContent: "", value: 0, checked: true, style: {}, append() {},
                   clientWidth: 800, clientHeight: 600, width: 0, height: 0,
                   getContext: () => ctx2d, setPointerCapture() {}});
const els = {};
global.document = {createElement: el, getElementById: id => id === "data"
  ? {textContent: data.replace(/<\\\//g, "</")} : (els[id] ||= el())};
global.window = {devicePixelRatio: 1};
const api = new Function(code + "\nreturn {goTo, robotCentre, gx0, gx1, gy0, gy1, D};")();
const frames = process.argv.slice(3).map(Number).map(s => {
  api.goTo(s); const c = api.robotCentre(); return [s, c[0], Number(els.dist.textContent), c[1]];
});
console.log(JSON.stringify({ground: [api.gx0, api.gx1], groundY: [api.gy0, api.gy1], frames}));
"""


@pytest.mark.skipif(NODE is None, reason="Node.js is not installed")
def test_the_replay_frame_follows_a_reversed_robot_back(simulate, tmp_path):
    """A cube of side 4 reversed at step 25: the view's centre moves with the robot (forward,
    then back past its start), and the ground covers all of its way."""
    trace = tmp_path / "reversed.jsonl"
    simulate(
        cube(4), seed=1, goal=3, max_steps=110, control=[("reverse", 25, None)],
        trace_path=str(trace),
    )  # fmt: skip
    page = tmp_path / "replay.html"
    render_html(load_replay(trace), page)
    script = tmp_path / "harness.js"
    script.write_text(HARNESS)
    run = subprocess.run(
        [NODE, str(script), str(page), "0", "25", "110"], capture_output=True, text=True, timeout=60
    )
    assert run.returncode == 0, run.stderr
    seen = json.loads(run.stdout)
    (_, start, d0, _), (_, turn, d1, _), (_, end, d2, _) = seen["frames"]
    assert d0 == 0 and d1 > 1 and d2 < 0  # forward, then back past the start
    assert turn > start > end  # the frame went with it, both ways
    x_min, x_max = seen["ground"]
    assert x_min < end - 2 and x_max >= turn + 2


def frames_of(page: Path, tmp_path: Path, *steps: int) -> dict:
    script = tmp_path / "harness.js"
    script.write_text(HARNESS)
    run = subprocess.run(
        [NODE, str(script), str(page), *map(str, steps)], capture_output=True, text=True,
        timeout=60,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@pytest.fixture(scope="module")
def lroute(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """configs/lroute.toml's trace (8 units along +x, a left turn, 8 along +y) and the page
    and picture robomotion trace render draws of it."""
    tmp = tmp_path_factory.mktemp("lroute")
    trace, page, picture = tmp / "l.jsonl", tmp / "l.html", tmp / "l.png"
    runner = CliRunner()
    result = runner.invoke(app, ["run", str(ROOT / "configs" / "lroute.toml"), "--json",
                                 "--trace", str(trace)])  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    result = runner.invoke(app, ["trace", "render", str(trace), "--out", str(picture),
                                 "--html", str(page)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert picture.stat().st_size > 10_000
    return page, summary


def test_the_replay_of_a_route_measures_the_distance_along_its_legs(lroute) -> None:
    """The page's distance is the route's (legs done plus progress on the current one), not
    the mean x gained: it ends at the goal, 16, where the mean x gained is about 11."""
    page, summary = lroute
    blob = page.read_text().split('<script id="data" type="application/json">')[1]
    data = json.loads(blob.split("</script>")[0].replace("<\\/", "</"))
    assert data["goal"] == 16 and data["dist"][-1] == summary["distance"] == 16.0
    # the route drawn on the ground: leg 1 along +x from the start's centre, leg 2 along +y
    # from where leg 1 was done
    (sx, sy), (ex, ey), (tx, ty), (gx, gy) = data["path"]
    assert (ex - sx, ey - sy) == (8, 0) and (gx - tx, gy - ty) == (0, 8)
    assert abs(tx - ex) < 1 and abs(ty - ey) < 1


@pytest.mark.skipif(NODE is None, reason="Node.js is not installed")
def test_the_replay_frame_follows_a_robot_round_its_turn(lroute, tmp_path) -> None:
    """Along +x to the turn, then along +y: the view's centre goes with the robot, the ground
    covers the whole route, and the distance shown is the route's."""
    page, summary = lroute
    done = [leg["done_at"] for leg in summary["route"]]
    seen = frames_of(page, tmp_path, 0, done[0], summary["steps"])
    (_, x0, d0, y0), (_, x1, d1, y1), (_, x2, d2, y2) = seen["frames"]
    assert d0 == 0 and d1 == 8 and d2 == 16
    assert x1 > x0 + 5 and abs(y1 - y0) < 3  # the first leg: along +x
    assert y2 > y1 + 5  # the second: along +y
    (gx0, gx1), (gy0, gy1) = seen["ground"], seen["groundY"]
    assert gx0 < x0 and gx1 > x1 and gy0 < y0 and gy1 > y2


def test_a_picture_of_a_run_without_a_route_measures_as_spec_7_does(tmp_path) -> None:
    """Without a route the replay's distance is the mean x gained (a reversed run goes
    negative), and nothing of a route is drawn."""
    trace = tmp_path / "c.jsonl"
    result = CliRunner().invoke(
        app, ["run", str(ROOT / "configs" / "cube4.toml"), "--json", "--trace", str(trace)]
    )
    assert result.exit_code == 0, result.output
    replay = load_replay(trace)
    data = html_data(replay)
    assert data["path"] == [] and data["dist"] is None
    cells, _ = replay.at(replay.last)
    assert replay.distance(cells) == json.loads(result.output)["distance"]
