"""The top-level command line: dispatch, usage errors, closed pipes."""

from __future__ import annotations

import subprocess
import sys

import pytest

from fracctl import cli


def test_every_registered_command_has_help(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert name in out


def test_no_command_is_a_usage_error(capsys):
    assert cli.main([]) == 2


def test_unknown_option_is_one_line_and_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["stability", "--no-such-option", "s+1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unrecognized arguments" in err[0]


@pytest.mark.slow
def test_closed_pipe_is_not_a_traceback():
    # `fracctl stability ... --json | head -c 1`: the reader closes the pipe early
    proc = subprocess.run(
        f"{sys.executable} -m fracctl stability '70s^1.8+1400s+2000' --json | head -c 1",
        shell=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.stdout == "{"
    assert "Traceback" not in proc.stderr


def test_a_command_loads_only_what_it_needs():
    """``fracctl simulate`` registers its own options only: the tuner (imported for
    ``tune --budget``'s default) stays unloaded, and every command still parses."""
    code = ("import sys\nfrom fracctl import cli\n"
            "try:\n    cli.main(['simulate', '--help'])\nexcept SystemExit:\n    pass\n"
            "print('fracctl.tuning' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[-1] == "False"
    for name in cli.COMMANDS:
        parser = cli.build_parser(name)
        sub = parser._subparsers._group_actions[0].choices[name]
        assert any(a.option_strings for a in sub._actions if a.dest != "help"), name
