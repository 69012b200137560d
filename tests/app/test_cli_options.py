"""The command line as users expect it: every option of every sub-command checked before
anything runs. NaN, infinities, negative, huge, empty and garbage values each end the command
with exit code 2 and one line on stderr naming the option, with no traceback, within a deadline
(a value that slipped through would start a flight, a render or a server and miss it).
Plus ``--version`` and ``tetherkite scenarios``."""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path

import pytest

from tetherkite.app import cli
from tetherkite.app.scenario import packaged_scenarios
from tetherkite.common import cli_options

NAN, INF, NEG, HUGE, EMPTY, JUNK = "nan", "inf", "-1", "1e999", "", "garbage"
NUMBERS = (NAN, INF, "-inf", HUGE, EMPTY, JUNK)
# a folder that cannot be made: one of its ancestors is a file (this one)
UNMAKEABLE = str(Path(__file__).resolve() / "sub")
PROXY = ["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9"]


def _cases() -> list[tuple[str, list[str], str]]:
    """(sub-command, argv after it, the option its one line must name)."""
    out: list[tuple[str, list[str], str]] = []

    def add(cmd: str, base: list[str], option: str, values) -> None:
        for v in values:
            out.append((cmd, [*base, f"{option}={v}"], option))

    sizes = ("nanxnan", "infx480", "-640x480", "100000x100000", "10x10", "641x480", EMPTY, JUNK)
    counts = (NAN, INF, NEG, "0", "100000", EMPTY, JUNK, "2.5")
    fps = (*NUMBERS, NEG, "0", "1e9")
    for cmd, base, fps_flag in (("run", ["smoke"], "--video-fps"), ("video", ["/tmp"], "--fps")):
        add(cmd, base, "--video-size", sizes)
        add(cmd, base, fps_flag, fps)
        add(cmd, base, "--workers", counts)
        add(cmd, base, "--out", (EMPTY,))
    add("run", ["smoke"], "--transport", (EMPTY, JUNK))
    add("check", ["smoke"], "--jobs", counts)
    add("check", ["smoke"], "--out", (EMPTY,))
    add("sweep", ["smoke-sweep"], "--workers", counts)
    add("sweep", ["smoke-sweep"], "--out", (EMPTY,))
    add("sweep", ["smoke-sweep"], "--scheduler", (EMPTY, JUNK, "tcp://h:99999", "tcp://h:nan"))
    add("sim", ["smoke"], "--duration", (*NUMBERS, NEG, "0", "1e9"))
    for flag in ("--drone-ports", "--rover-ports"):
        add("sim", ["smoke"], flag, ("nan,0", "-1,0", "0,0", "70000,0", "1,70000", EMPTY, JUNK))
    add("sim", ["smoke"], "--bind", (EMPTY, "not a host", "a/b"))
    add("sim", ["smoke"], "--truth-out", (EMPTY, f"{UNMAKEABLE}/truth.npz", "/tmp"))
    add("sim", ["smoke"], "--signing-key", (EMPTY, JUNK, "g" * 64, "0" * 65))
    for flag in ("--drone", "--rover"):
        add("mission", [], flag, (EMPTY, JUNK, "udpin:127.0.0.1:99999", "udpin:h:nan", "tcp:h:1"))
    add("mission", [], "--log-dir", (EMPTY,))
    add("mission", [], "--signing-key", (EMPTY, JUNK))
    add("mission", [], "--list-modules", (EMPTY, f"{UNMAKEABLE}/modules.txt"))
    for flag, other in (("--force", "--rate=0"), ("--rate", "--force=0")):
        add("explain", [other], flag, NUMBERS)
    add("explain", ["--force=0", "--rate=0"], "--axis", (EMPTY, "roll"))
    add("explain", ["--force=0", "--rate=0"], "--config", (EMPTY,))
    for flag in ("--loss", "--dup", "--reorder"):
        add("proxy", PROXY, flag, (*NUMBERS, NEG, "101", "1,2,3", "5,nan"))
    for flag in ("--delay", "--jitter"):
        add("proxy", PROXY, flag, (*NUMBERS, NEG, "1e9"))
    add("proxy", PROXY, "--reorder-hold", (*NUMBERS, NEG, "1e9"))
    add("proxy", PROXY, "--seed", (NAN, NEG, str(2**40), EMPTY, JUNK, "1.5"))
    add("proxy", PROXY, "--duration", (*NUMBERS, NEG, "0"))
    add("proxy", PROXY, "--stats-interval", (*NUMBERS, NEG, "1e9"))
    for flag in ("--listen", "--forward"):
        others = PROXY[2:] if flag == "--listen" else PROXY[:2]
        add("proxy", others, flag, (EMPTY, JUNK, "127.0.0.1:70000", "127.0.0.1:-1", ":1"))
    out.append(("report", [""], "run_dir"))
    out.append(("video", [""], "run_dir"))
    out.append(("scenarios", ["--json=yes"], "--json"))
    return out


def _run_main(argv: list[str]) -> int:
    try:
        return cli.main(argv)
    except SystemExit as stop:  # argparse ends a bad command line this way
        return int(stop.code or 0)


@pytest.mark.timeout(20)
@pytest.mark.parametrize(
    "cmd, rest, option", _cases(), ids=lambda v: " ".join(v) if isinstance(v, list) else v
)
def test_a_bad_option_value_exits_2_with_one_line_naming_it(cmd, rest, option, capsys):
    code = _run_main([cmd, *rest])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, captured.err
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    assert lines[0].startswith(f"tetherkite {cmd}: {option}:"), lines[0]


def test_an_unknown_command_exits_2_with_one_line_listing_the_commands(capsys):
    assert _run_main(["fly"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "'fly'" in line and all(name in line for name in cli.COMMANDS)


def test_good_values_pass_the_checks_unchanged():
    # the positive control of the refusals above: ordinary values, at and inside the bounds
    from tetherkite.app.run import command as run

    args = run.parser().parse_args(
        ["smoke", "--video-size", "3840x2160", "--video-fps", "120", "--workers", "64"]
    )
    assert (args.video_size, args.video_fps, args.workers) == ((3840, 2160), 120.0, 64)
    args = run.parser().parse_args(["--video-size", "64x48", "--video-fps", "1", "--workers", "1"])
    assert (args.video_size, args.video_fps, args.workers) == ((64, 48), 1.0, 1)
    assert cli_options.number(above=0.0)("1e-9") == 1e-9
    assert cli_options.number()("-1e300") == -1e300
    assert cli_options.port_pair("14540,0") == (14540, 0)
    assert cli_options.address("9") == ("127.0.0.1", 9)
    assert cli_options.host("::1") == "::1" and cli_options.host("localhost") == "localhost"


def _tetherkite(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "tetherkite", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "argv, option",
    [
        (["run", "smoke", "--video-size", "10x10"], "--video-size"),  # it used to fly, then fail
        (["run", "smoke", "--video-size", "100000x100000"], "--video-size"),  # it used to hang
        (["explain", "--axis", "pitch", "--force", "nan", "--rate", "0.3"], "--force"),
    ],
)
def test_as_a_process_a_bad_value_exits_2_at_once_with_one_line(argv, option):
    proc = _tetherkite(*argv)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"tetherkite {argv[0]}: {option}:") and "expected" in line
    assert proc.stdout == ""


@pytest.mark.timeout(60)
def test_version_is_the_installed_distributions():
    want = f"tetherkite {importlib.metadata.version('tetherkite')}"
    for flag in ("--version", "-V"):
        proc = _tetherkite(flag)
        assert proc.returncode == 0 and proc.stdout.strip() == want, proc.stderr


@pytest.mark.timeout(60)
def test_scenarios_lists_every_packaged_one_with_its_description():
    proc = _tetherkite("scenarios", "--json")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    assert [r["name"] for r in rows] == packaged_scenarios()
    for r in rows:
        assert r["description"] and r["duration"] > 0
        assert {"seed", "path", "start_airborne", "file"} <= set(r)
    assert not next(r for r in rows if r["name"] == "ground-start")["start_airborne"]
    text = _tetherkite("scenarios", timeout=30.0)
    assert text.returncode == 0
    for r in rows:
        assert r["name"] in text.stdout


@pytest.mark.timeout(20)
@pytest.mark.parametrize(
    "text, says",
    [("x = \n", "--config: "), ("[controller]\nT_eq = -1\n", "controller.T_eq: must be > 0")],
)
def test_explain_config_that_is_bad_exits_2_with_one_line(tmp_path, capsys, text, says):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert _run_main(["explain", "--force=0", "--rate=0", "--config", str(bad)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("tetherkite explain: --config: ") and says in line
