"""robomotion trace render: the picture of a trace at one step, the HTML replay, bad traces."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
from matplotlib import image
from typer.testing import CliRunner

from cli.app import app
from robomotion_actors.output.render import html_data, load_replay
from robomotion_actors.output.trace import TraceError

ROOT = Path(__file__).resolve().parent.parent
CUBE4 = str(ROOT / "configs" / "cube4.toml")
runner = CliRunner()


def invoke(*args: str) -> Any:
    return runner.invoke(app, list(args))


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The trace of the cube of side 4 (serial model, seed 1), written by robomotion run."""
    path = tmp_path_factory.mktemp("render") / "cube4.jsonl"
    result = invoke("run", CUBE4, "--json", "--trace", str(path))
    assert result.exit_code == 0, result.output
    return path


def last_step(path: Path) -> int:
    return json.loads(path.read_text().splitlines()[-1])["t"]


def write_trace(path: Path, *records: dict[str, Any]) -> Path:
    header = {"type": "header", "format": "robomotion-trace", "version": 1, "seed": 1}
    lines = [json.dumps(r) for r in (header | {"scenario": {}}, *records)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_render_draws_the_last_step_as_a_png_picture(trace: Path, tmp_path: Path) -> None:
    """With no --step, the picture is of the last step; it is a PNG matplotlib reads back."""
    out = tmp_path / "last.png"
    result = invoke("trace", "render", str(trace), "--out", str(out))
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    height, width, channels = image.imread(out).shape
    assert height > 400 and width > 400 and channels in (3, 4)


def test_without_out_the_picture_is_named_after_the_trace_and_step(trace: Path) -> None:
    """--step 5 and no --out: cube4-step5.png beside the trace."""
    result = invoke("trace", "render", str(trace), "--step", "5")
    assert result.exit_code == 0, result.output
    assert image.imread(trace.with_name("cube4-step5.png")).ndim == 3


def test_the_html_replay_embeds_every_step_and_fetches_nothing(trace: Path, tmp_path: Path) -> None:
    """--html writes one page that names the step count, holds the moves and has no URL."""
    page = tmp_path / "replay.html"
    result = invoke("trace", "render", str(trace), "--out", str(tmp_path / "p.png"),
                    "--html", str(page))  # fmt: skip
    assert result.exit_code == 0, result.output
    text = page.read_text()
    steps = last_step(trace)
    assert f"of {steps} steps" in text
    assert f'max="{steps}"' in text
    assert not re.search(r"https?://|<script[^>]+src=|<link", text)
    data = json.loads(re.search(r'type="application/json">(.*?)</script>', text, re.S)[1])
    assert (data["n"], data["last"], data["goal"]) == (64, steps, 3)


def test_the_embedded_moves_replay_to_the_same_cells(trace: Path) -> None:
    """Decoding the page's integers from the start cells gives the cells of the last step."""
    replay = load_replay(trace)
    data = html_data(replay)
    cells = [data["init"][4 * i : 4 * i + 3] for i in range(data["n"])]
    for _, moves, _ in data["events"]:
        for code in moves:
            mid, d = divmod(code, 27)
            for axis, delta in enumerate((d // 9 - 1, d // 3 % 3 - 1, d % 3 - 1)):
                cells[mid][axis] += delta
    assert [tuple(c) for c in cells] == replay.at(replay.last)[0]


@pytest.mark.skipif(shutil.which("node") is None, reason="needs node to run the page's script")
def test_the_page_script_steps_forwards_and_backwards(trace: Path, tmp_path: Path) -> None:
    """Run under node with a stub document: going to the end and back to 0 restores the start."""
    page = tmp_path / "replay.html"
    assert invoke("trace", "render", str(trace), "--out", str(tmp_path / "p.png"),
                  "--html", str(page)).exit_code == 0  # fmt: skip
    script = NODE_HARNESS.replace("PAGE", json.dumps(str(page)))
    done = subprocess.run(["node", "-e", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout)
    replay = load_replay(trace)
    flat = [v for cell in replay.at(replay.last)[0] for v in cell]
    assert seen["end"] == flat
    assert seen["start"] == [v for cell in replay.cells for v in cell]
    assert seen["faces"] > 64


NODE_HARNESS = """
const fs = require("fs");
const page = fs.readFileSync(PAGE, "utf8");
const code = page.match(/<script>\\n([\\s\\S]*?)<\\/script>/)[1];
const data = page.match(/type="application\\/json">([\\s\\S]*?)<\\/script>/)[1];
let faces = 0;
const ctx = new Proxy({}, {get: (o, k) => k === "fill" ? () => faces++ : (o[k] ?? (() => {}))});
const nodes = {};
const node = id => nodes[id] ??= {textContent: id === "data" ? data : "", checked: true,
  style: {}, clientWidth: 800, clientHeight: 600, getContext: () => ctx, append() {}};
global.document = {getElementById: node, createElement: () => ({style: {}, append() {}})};
global.window = {};
const page_ = new Function(code + "; return {goTo, pos, D};")();
page_.goTo(page_.D.last);
const end = Array.from(page_.pos);
page_.goTo(0);
console.log(JSON.stringify({end, start: Array.from(page_.pos), faces}));
"""


def test_a_push_and_a_pull_move_the_partner_too(tmp_path: Path) -> None:
    """The simple replay: a push carries the module ahead, a pull the one behind; roles change."""
    path = write_trace(
        tmp_path / "t.jsonl",
        {"type": "init", "modules": [[0, 1, 0, 0, "free"], [1, 2, 0, 0, "lmain"],
                                      [2, 0, 0, 0, "lchild1"]]},
        {"type": "step", "t": 1, "moves": [[0, [1, 0, 0], [2, 0, 0], "push", 1]]},
        {"type": "step", "t": 3, "moves": [[1, [3, 0, 0], [4, 0, 0], "pull", 0]]},
        {"type": "roles", "t": 3, "changes": [[2, "lmain"]]},
        {"type": "end", "t": 4, "metrics": {}},
    )  # fmt: skip
    replay = load_replay(path)
    assert replay.last == 4
    free, lmain = replay.role_names.index("free"), replay.role_names.index("lmain")
    assert replay.at(1)[0] == [(2, 0, 0), (3, 0, 0), (0, 0, 0)]
    assert replay.at(2) == replay.at(1)
    cells, roles = replay.at(3)
    assert cells == [(3, 0, 0), (4, 0, 0), (0, 0, 0)]
    assert roles == [free, lmain, lmain]
    assert replay.distance(cells) == pytest.approx(4 / 3)


@pytest.mark.parametrize(
    ("records", "message"),
    [
        ([], "no init record"),
        ([{"type": "step", "t": 1, "moves": []}], "the second record must be the init record"),
        ([{"type": "init", "modules": [[0, 0, 0, 0, "free"]]},
          {"type": "step", "t": 1, "moves": [[0, [5, 0, 0], [6, 0, 0], "slide"]]},
          {"type": "end", "t": 1, "metrics": {}}],
         "module 0 is at [0, 0, 0], not at [5, 0, 0]"),
        ([{"type": "init", "modules": [[0, 0, 0, 0, "free"]]},
          {"type": "step", "t": 1, "moves": [[0, [0, 0, 0], [2, 0, 0], "slide"]]},
          {"type": "end", "t": 1, "metrics": {}}],
         "is not one move"),
        ([{"type": "init", "modules": [[0, 0, 0, 0, "free"], [1, 1, 0, 0, "free"]]},
          {"type": "step", "t": 1, "moves": [[0, [0, 0, 0], [1, 0, 0], "push"]]}],
         "needs the partner's module id"),
    ],
)  # fmt: skip
def test_a_trace_that_contradicts_itself_is_refused(
    tmp_path: Path, records: list[dict[str, Any]], message: str
) -> None:
    """load_replay raises TraceError naming the line and what is wrong."""
    with pytest.raises(TraceError) as caught:
        load_replay(write_trace(tmp_path / "bad.jsonl", *records))
    assert message in str(caught.value)


@pytest.mark.parametrize(
    "text",
    ['{"type": "header"\n', '{"type": "end", "t": 3}\n', "", "[1, 2]\n"],
    ids=["malformed JSON", "no header", "empty", "not an object"],
)
def test_rendering_a_bad_trace_exits_2_with_one_line(tmp_path: Path, text: str) -> None:
    """A file that is not a trace: exit 2, one line on stderr, no picture."""
    path = tmp_path / "bad.jsonl"
    path.write_text(text)
    out = tmp_path / "bad.png"
    result = invoke("trace", "render", str(path), "--out", str(out))
    assert result.exit_code == 2
    assert result.stderr.startswith("robomotion: not a valid trace: ")
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--step", "100000"], "--step: the trace ends at step"),
        (["--step", "-1"], "--step: must be a step number >= 0"),
        (["--elev", "120"], "--elev: must be between -90 and 90"),
    ],
)
def test_a_bad_option_exits_2(trace: Path, args: list[str], message: str) -> None:
    """A step outside the trace, or an elevation past the vertical: exit 2 and say why."""
    result = invoke("trace", "render", str(trace), *args)
    assert result.exit_code == 2
    assert message in result.stderr


def test_a_missing_trace_exits_2(tmp_path: Path) -> None:
    """No such file: exit 2 with the path in the message."""
    result = invoke("trace", "render", str(tmp_path / "none.jsonl"))
    assert result.exit_code == 2
    assert "none.jsonl: no such trace file" in result.stderr
