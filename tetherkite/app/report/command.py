"""`tetherkite report RUN_DIR`: the run report, ``report.html``, a static page of one run folder.

The page opens from the file system (no server, no network): CSS, script and data are inline,
the plots (``plots/*.png``), the poster and the video (``video.mp4``) are referenced relatively,
so the run folder is the unit to copy. It shows the scenario's name and description, the pass/fail
table of ``summary.json`` (value, limit, note), every plot, the video, and the explanation
timeline: the fuzzy controller's 5x5 rule activations (Table 1 layout: rows input 2, columns
input 1, as ``tetherkite.mission.explain``) and its sentence at the instant the video shows.

The timeline is ``explain.jsonl`` decimated to the video's frame rate (the record at or before
each frame's time, as the video's HUD picks it), activations as whole percent, sentences stored
once: the smoke run's 900 kB of explanations become about 30 kB. A run without video gets a
slider over the same timeline. ``tetherkite check`` writes ``index.html`` over its runs
(`write_index`).
"""

from __future__ import annotations

import html
import json
import math
import os
import sys
import tomllib
from pathlib import Path
from typing import Any

from tetherkite.app.run.criteria import format_value
from tetherkite.common import cli_options

#: What makes a folder a run folder the report can be built from.
REQUIRED = ("summary.json", "scenario.toml")
DEFAULT_FPS = 25.0  # the timeline's rate when there is no video to take it from
AXES = ("pitch", "yaw")


class NotARun(ValueError):
    pass


def _video_fps(path: Path) -> float | None:
    """The frame rate of ``video.mp4`` (PyAV reads the header only), None without a video."""
    if not path.is_file():
        return None
    import av

    with av.open(str(path)) as box:
        rate = box.streams.video[0].average_rate
    return float(rate) if rate else None


def _sim_span(run_dir: Path, ex_t: list[float]) -> tuple[float, float]:
    """(t0, duration) of the recording: the video's frame 0 is truth.npz's first sample."""
    truth = run_dir / "truth.npz"
    if truth.is_file():
        import numpy as np

        with np.load(truth) as z:
            t = z["t"]
            if len(t):
                return float(t[0]), float(t[-1] - t[0])
    return (ex_t[0], ex_t[-1] - ex_t[0]) if ex_t else (0.0, 0.0)


def timeline(run_dir: Path, fps: float) -> dict[str, Any]:
    """The explanations at each video frame, compact: per axis the 25 activations in whole
    percent (row-major, rows input 2), the output term's index and an index into ``sentences``."""
    from tetherkite.mission.control_config import TERMS
    from tetherkite.mission.fuzzy import TABLE_1

    ex_t: list[float] = []
    records: list[dict[str, Any]] = []
    path = run_dir / "explain.jsonl"
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.strip():
                rec = json.loads(line)
                ex_t.append(float(rec.get("t", math.nan)))
                records.append(rec)
    t0, duration = _sim_span(run_dir, ex_t)
    n = int(math.floor(duration * fps + 1e-9)) + 1  # as tetherkite.app.video.command.frame_count
    sentences: list[str] = []
    index: dict[str, int] = {}
    axes: dict[str, dict[str, list]] = {a: {"a": [], "o": [], "s": []} for a in AXES}
    j = -1
    for k in range(n):
        t = t0 + k / fps
        while j + 1 < len(ex_t) and ex_t[j + 1] <= t + 1e-9:
            j += 1
        rec = records[j] if j >= 0 else {}
        for a in AXES:
            d = rec.get(a) or {}
            grid = d.get("activation")
            flat = [round(100 * v) for row in grid for v in row] if grid else None
            sentence = d.get("sentence", "")
            if sentence not in index:
                index[sentence] = len(sentences)
                sentences.append(sentence)
            term = d.get("output_term")
            axes[a]["a"].append(flat)
            axes[a]["o"].append(TERMS.index(term) if term in TERMS else -1)
            axes[a]["s"].append(index[sentence])
    present = [a for a in AXES if any(x is not None for x in axes[a]["a"])]
    return {
        "t0": round(t0, 3),
        "fps": fps,
        "n": n,
        "duration": round(duration, 3),
        "terms": list(TERMS),
        "table": [[TABLE_1[t2][t1] for t1 in TERMS] for t2 in TERMS],
        "sentences": sentences,
        "axes": present,
        "frames": {a: axes[a] for a in present},
    }


def _grid_html(axis: str, terms: list[str], table: list[list[str]]) -> str:
    head = "".join(f"<th>{t}</th>" for t in terms)
    rows = []
    for i, t2 in enumerate(terms):
        cells = "".join(
            f'<td id="{axis}-{i}-{j}" data-strength="0"><b>0.00</b><i>{table[i][j]}</i></td>'
            for j in range(len(terms))
        )
        rows.append(f"<tr><th>{t2}</th>{cells}</tr>")
    return (
        f'<section class="axis"><h3>{axis}</h3>'
        f'<table class="grid" id="{axis}-grid"><caption>rows input 2, columns input 1; '
        f"cell: strength, output term</caption><tr><th></th>{head}</tr>{''.join(rows)}</table>"
        f'<p>output <span id="{axis}-output">-</span></p>'
        f'<p class="sentence" id="{axis}-sentence"></p></section>'
    )


CSS = """body{font:15px/1.4 system-ui,sans-serif;margin:1.5em auto;max-width:1100px;padding:0 1em;
color:#222}h1{margin-bottom:.2em}.desc{color:#555;margin-top:0}.pass{color:#16794a;font-weight:600}
.fail{color:#b3261e;font-weight:600}table{border-collapse:collapse}#criteria td,#criteria th{
border-bottom:1px solid #ddd;padding:.3em .8em;text-align:left;vertical-align:top}
#criteria td.num{font-variant-numeric:tabular-nums;white-space:nowrap}.player{display:flex;
flex-wrap:wrap;gap:1.5em;align-items:flex-start}video{width:640px;max-width:100%;background:#000}
.axes{display:flex;flex-wrap:wrap;gap:1.5em}.grid td,.grid th{width:3.6em;height:2.4em;
text-align:center;border:1px solid #ccc;font-size:12px}.grid td b{display:block;font-weight:500}
.grid td i{color:#555}.grid caption{font-size:12px;color:#666;caption-side:bottom}
.sentence{max-width:26em;font-style:italic}#scrub{width:100%}.plots{display:grid;
grid-template-columns:repeat(auto-fill,minmax(480px,1fr));gap:1em}.plots img{width:100%;
border:1px solid #eee}figcaption{font-size:12px;color:#666}"""

JS = """(function(){
const D=JSON.parse(document.getElementById('timeline-data').textContent);
const video=document.getElementById('video'),scrub=document.getElementById('scrub');
const now=document.getElementById('now'),box=document.getElementById('timeline');
function frameAt(tau){const k=Math.floor(tau*D.fps+1e-6);return Math.max(0,Math.min(D.n-1,k));}
function show(k){
  box.dataset.frame=k;now.textContent=(k/D.fps).toFixed(2);
  for(const a of D.axes){
    const f=D.frames[a],g=f.a[k];
    for(let c=0;c<25;c++){
      const td=document.getElementById(a+'-'+Math.floor(c/5)+'-'+(c%5)),v=g?g[c]/100:0;
      td.dataset.strength=v.toFixed(2);td.firstChild.textContent=v.toFixed(2);
      td.style.background='rgba(230,120,20,'+(0.08+0.85*v).toFixed(3)+')';
    }
    document.getElementById(a+'-output').textContent=f.o[k]>=0?D.terms[f.o[k]]:'-';
    document.getElementById(a+'-sentence').textContent=D.sentences[f.s[k]]||'';
  }
}
function follow(){show(frameAt(video.currentTime));scrub.value=video.currentTime;}
if(video){
  for(const e of ['timeupdate','seeked','seeking','loadeddata'])video.addEventListener(e,follow);
  const tick=()=>{follow();if(!video.paused&&!video.ended)requestAnimationFrame(tick);};
  video.addEventListener('play',()=>requestAnimationFrame(tick));
  scrub.addEventListener('input',()=>{video.currentTime=parseFloat(scrub.value);});
}else{
  scrub.addEventListener('input',()=>show(frameAt(parseFloat(scrub.value))));
}
window.tetherkiteReport={show:show,frameAt:frameAt,data:D};
show(0);
})();"""


def build(run_dir: Path) -> str:
    """The page of ``run_dir`` as HTML text; raises NotARun naming the first missing file."""
    for name in REQUIRED:
        if not (run_dir / name).is_file():
            raise NotARun(f"{run_dir}: {name}: expected a run folder holding it, got none")
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    meta = tomllib.loads((run_dir / "scenario.toml").read_text(encoding="utf-8"))
    name = str(meta.get("name", summary.get("scenario", run_dir.name)))
    description = str(meta.get("description", ""))
    has_video = (run_dir / "video.mp4").is_file()
    fps = (_video_fps(run_dir / "video.mp4") if has_video else None) or DEFAULT_FPS
    data = timeline(run_dir, fps)
    esc = html.escape
    passed = bool(summary.get("passed"))
    rows = []
    for c in summary.get("criteria", []):
        ok = bool(c.get("passed"))
        rows.append(
            f'<tr data-criterion="{esc(str(c["name"]))}"><td>{esc(str(c["name"]))}</td>'
            f'<td class="num">{esc(format_value(c.get("value")))}</td>'
            f'<td class="num">{esc(format_value(c.get("limit")))}</td>'
            f'<td class="{"pass" if ok else "fail"}">{"pass" if ok else "FAIL"}</td>'
            f"<td>{esc(str(c.get('note', '')))}</td></tr>"
        )
    problems = "".join(f"<li>{esc(str(p))}</li>" for p in summary.get("problems", []))
    times = [f"simulation {summary['wall_s']:.1f} s"] if "wall_s" in summary else []
    if "video_s" in summary:
        times.append(f"video {summary['video_s']:.1f} s")
    plots = "".join(
        f'<figure><img src="plots/{esc(p.name)}" alt="{esc(p.stem)}" loading="eager">'
        f"<figcaption>{esc(p.stem)}</figcaption></figure>"
        for p in sorted((run_dir / "plots").glob("*.png"))
    )
    poster = ' poster="poster.png"' if (run_dir / "poster.png").is_file() else ""
    player = (
        f'<video id="video" src="video.mp4"{poster} controls muted playsinline preload="auto">'
        "</video>"
        if has_video
        else '<p id="no-video">No video in this run (<code>--no-video</code>); the slider '
        "moves through the explanations.</p>"
    )
    grids = "".join(_grid_html(a, data["terms"], data["table"]) for a in data["axes"])
    if not grids:
        grids = "<p>No fuzzy explanations in this run (explain.jsonl has none).</p>"
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(name)}: tetherkite run report</title>
<meta name="viewport" content="width=device-width,initial-scale=1"><style>{CSS}</style></head>
<body>
<h1>{esc(name)}</h1><p class="desc" id="description">{esc(description)}</p>
<p id="verdict" class="{"pass" if passed else "fail"}">{"PASSED" if passed else "FAILED"}
{f"({esc(', '.join(times))} of wall time)" if times else ""}</p>
<h2>Criteria</h2>
<table id="criteria"><thead><tr><th>criterion</th><th>value</th><th>limit</th><th>result</th>
<th>note</th></tr></thead><tbody>{"".join(rows)}</tbody></table>
{f'<ul id="problems">{problems}</ul>' if problems else ""}
<h2>Mission</h2>
<div class="player"><div>{player}</div>
<div id="timeline" data-frame="0"><p>t = <span id="now">0.00</span> s</p>
<input type="range" id="scrub" min="0" max="{data["duration"]}" step="{1 / fps:.6g}" value="0">
<div class="axes">{grids}</div></div></div>
<h2>Plots</h2><div class="plots">{plots or "<p>No plots in this run.</p>"}</div>
<script type="application/json" id="timeline-data">{payload}</script>
<script>{JS}</script>
</body></html>
"""


def write_report(run_dir: Path) -> Path:
    """Write ``run_dir/report.html``; returns its path."""
    page = build(run_dir)
    out = run_dir / "report.html"
    out.write_text(page, encoding="utf-8")
    return out


def write_index(root: Path, runs: list[dict[str, Any]]) -> Path:
    """``root/index.html``: one row per run (``name``, ``passed``, ``run_dir``, ``failed``),
    linking each run's report relatively when it exists."""
    esc = html.escape
    rows = []
    for r in runs:
        report = Path(r["run_dir"]) / "report.html"
        name = esc(str(r["name"]))
        link = (
            f'<a href="{esc(Path(os.path.relpath(report, root)).as_posix())}">{name}</a>'
            if report.is_file()
            else f"{name} (no report)"
        )
        ok = bool(r["passed"])
        rows.append(
            f'<tr data-run="{name}"><td>{link}</td>'
            f'<td class="{"pass" if ok else "fail"}">{"pass" if ok else "FAIL"}</td>'
            f"<td>{esc(', '.join(map(str, r.get('failed', []))) or '-')}</td></tr>"
        )
    out = root / "index.html"
    out.write_text(
        f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>tetherkite check</title>
<style>{CSS}</style></head><body><h1>tetherkite check</h1>
<p>{sum(bool(r["passed"]) for r in runs)} of {len(runs)} passed</p>
<table id="criteria"><thead><tr><th>scenario</th><th>result</th><th>failed criteria</th></tr>
</thead><tbody>{"".join(rows)}</tbody></table></body></html>
""",
        encoding="utf-8",
    )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = cli_options.parser("tetherkite report", __doc__.splitlines()[0])
    ap.add_argument(
        "run_dir", type=cli_options.path, help="a run folder (summary.json, scenario.toml, ...)"
    )
    args = ap.parse_args(argv)
    try:
        out = write_report(args.run_dir)
    except NotARun as err:
        print(err, file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
