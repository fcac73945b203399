"""The HTML replay's frame follows the robot, whichever way it travels (a reversal included).

The page's own script is run under Node.js with a stand-in for the browser's document and
canvas (the test is skipped where Node.js is not installed).
"""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from robomotion_actors.output.render import load_replay, render_html
from robomotion_actors.runs.builders import cube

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
const api = new Function(code + "\nreturn {goTo, robotCentre, gx0, gx1, D};")();
const frames = process.argv.slice(3).map(Number).map(s => {
  api.goTo(s); return [s, api.robotCentre()[0], Number(els.dist.textContent)];
});
console.log(JSON.stringify({ground: [api.gx0, api.gx1], frames}));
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
    (_, start, d0), (_, turn, d1), (_, end, d2) = seen["frames"]
    assert d0 == 0 and d1 > 1 and d2 < 0  # forward, then back past the start
    assert turn > start > end  # the frame went with it, both ways
    x_min, x_max = seen["ground"]
    assert x_min < end - 2 and x_max >= turn + 2
