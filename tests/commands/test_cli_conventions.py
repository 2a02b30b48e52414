"""The command-line conventions every `falco` sub-command keeps (issue 13), walked from
the argparse tree itself so that a new sub-command is held to them too: a description
on its --help page, a help string on every option, one line on stderr and exit 2 for
a bad value; usage on stderr for no command; 130 after Ctrl-C and 128 + N after signal
N for the commands that run until stopped."""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from falco_fsw import cli

ROOT = Path(__file__).resolve().parents[2]


def _walk(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """(argv prefix, parser) for the top parser and every sub-command, depth first."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, path + (name,))


COMMANDS = list(_walk(cli.build_parser()))
IDS = [" ".join(p) or "falco" for p, _ in COMMANDS]


def test_the_walk_sees_the_nested_commands():
    names = {" ".join(p) for p, _ in COMMANDS}
    assert {"design", "sim", "fly", "bench imu", "bench valve", "log export", "log info"} <= names


@pytest.mark.parametrize("path,parser", COMMANDS, ids=IDS)
def test_help_page_has_a_description_and_every_option_a_help_string(path, parser, capsys):
    assert parser.description and parser.description.strip(), f"{IDS[COMMANDS.index((path, parser))]}"
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        assert action.help and action.help.strip(), f"{' '.join(path)}: {action.option_strings or action.dest}"
    with pytest.raises(SystemExit) as exc:
        cli.main([*path, "--help"])
    assert exc.value.code == 0
    page = capsys.readouterr().out
    assert parser.description.split()[0] in page


def _bad_value_cases():
    for path, parser in COMMANDS:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction) or action.nargs == 0:
                continue
            if action.type is None and action.choices is None:
                continue                         # free text (a path, a URL): any string is a value
            opt = action.option_strings[-1] if action.option_strings else None
            yield pytest.param(path, opt, id=f"{' '.join(path)} {opt or action.dest}")


@pytest.mark.parametrize("path,opt", list(_bad_value_cases()))
def test_a_bad_value_exits_2_with_one_line_on_stderr(path, opt, capsys):
    argv = [*path, *([opt] if opt else []), "not-a-value"]
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.splitlines()
    assert len(lines) == 1 and "not-a-value" in lines[0], cap.err


@pytest.mark.parametrize("argv", [["sim", "--seed", "-1"], ["fly", "--sim", "--seed", "-1"],
                                  ["sim", "--seed", "1e3"], ["design", "--C1", "nan"]])
def test_out_of_range_numbers_are_one_line_not_a_traceback(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_no_command_prints_usage_on_stderr_and_exits_2(capsys):
    assert cli.main([]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err.startswith("usage: falco") and "COMMAND" in cap.err


# ------------------------------------------------------------------ signals
def _start(argv: list[str], tmp_path: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "falco_fsw.cli", *argv], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _stop_after_output(proc: subprocess.Popen, sig: int, marker: str) -> tuple[int, str, str]:
    """Wait for the command to be running (a line containing marker), then signal it."""
    seen = []
    for line in proc.stdout:
        seen.append(line)
        if marker in line:
            break
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, "".join(seen) + out, err


@pytest.mark.parametrize("sig,rc", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_bench_imu_until_stopped_exits_128_plus_the_signal(sig, rc, tmp_path):
    proc = _start(["bench", "imu", "--sim"], tmp_path)
    code, out, err = _stop_after_output(proc, sig, " s  ")
    assert code == rc, err
    assert "reads," in out                      # the summary still printed: a clean stop
    assert "Traceback" not in err


def test_fly_sim_interrupted_exits_130(tmp_path):
    proc = _start(["fly", "--sim", "--pace", "start", "--log-dir", str(tmp_path / "logs")], tmp_path)
    code, out, err = _stop_after_output(proc, signal.SIGINT, "falco fly:")
    assert code == 130, err
    assert "modes:" in out and "Traceback" not in err


def test_fly_with_a_log_directory_it_cannot_create_names_log_dir(tmp_path, capsys):
    text = (ROOT / "config" / "falco4.yaml").read_text().replace("/var/lib/falco/flights", "/dev/null/flights")
    cfg = tmp_path / "v.yaml"
    cfg.write_text(text)
    assert cli.main(["fly", "--sim", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "/dev/null/flights" in err and "--log-dir" in err
    assert len(err.splitlines()) == 1
