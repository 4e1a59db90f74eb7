"""One progress bar per long command on stderr, none when stderr is not a terminal or with --quiet
(avc/cli/progress.py and the commands that use it)."""
from __future__ import annotations

import io
import fcntl
import os
import pty
import struct
import subprocess
import sys
import termios
import threading

import pytest

from avc.cli.progress import Progress, bar_enabled

BAR_MARKS = ("\r", "it/s", "run/s", "step/s", "case/s", "|#", "\u2588", "%|")


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_one_bar_updated_in_place_on_a_tty():
    s = FakeTTY()
    with Progress("avc probe", total=500, unit="run", stream=s, min_interval_s=0.0) as bar:
        for i in range(500):
            bar(1, label=f"case {i}")
    out = s.getvalue()
    assert "\n" not in out                       # never a new line: the bar is redrawn in place
    draws = [d for d in out.split("\r") if d.strip()]
    assert len(draws) >= 2                       # first draw and the 500/500 one at least
    assert all(d.startswith("avc probe:") for d in draws), draws[:3]   # one bar, not several
    assert any("500/500" in d for d in draws)


def test_callback_forms_and_total_later():
    s = FakeTTY()
    with Progress("p", stream=s, min_interval_s=0.0) as bar:
        bar(0, total=10)                         # the study announces its total
        bar("a label only")                      # compare's tick(label) style
        bar()
        bar(8)
    assert any("10/10" in d for d in s.getvalue().split("\r"))


@pytest.mark.parametrize("quiet,stream", [(True, FakeTTY()), (False, io.StringIO())])
def test_no_bar_with_quiet_or_without_a_terminal(quiet, stream):
    assert not bar_enabled(quiet, stream)
    with Progress("p", total=3, quiet=quiet, stream=stream) as bar:
        assert not bar.active
        bar(3, label="x")
    assert stream.getvalue() == ""


def _env():
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _spec(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text('[sweep]\nname = "tiny"\n[grid]\nconcept = ["c3", "c4"]\nmesh_hz = [300.0]\n')
    return p


def _commands(tmp_path):
    spec = _spec(tmp_path)
    return {
        "compare": ["compare", "--mesh-hz", "300", "--duration-s", "0.2", "--out", str(tmp_path / "cmp")],
        "noise": ["noise", "--concept", "c4", "--snrs-db", "20", "--seeds", "1", "--duration-s", "0.2"],
        "bench": ["bench", "--quick", "--only", "bench_absorber"],
        "absorber simulate": ["absorber", "simulate", "--case", "fig5", "--t-end", "0.05"],
        "absorber rotor": ["absorber", "rotor", "--mesh-hz", "300"],
        "sweep": ["sweep", str(spec), "--workers", "1", "--out", str(tmp_path / "sw")],
    }


# every command of _commands, one after the other in one process (its stderr the pipe), each framed by markers
_DRIVER = """import json, sys
from avc.cli import main
for name, args in json.loads(sys.argv[1]).items():
    sys.stderr.write(f"\\n<<start {name}>>\\n"); sys.stderr.flush()
    rc = main(args)
    sys.stderr.write(f"\\n<<end {name} {rc}>>\\n"); sys.stderr.flush()
"""


def test_no_bar_when_stderr_is_a_pipe(tmp_path):
    """Every long command with stderr a real pipe: no bar. They run in one process, one after the other
    (avc.cli.main, as ``avc`` runs it; a process each would add an interpreter start and avc's imports,
    about 1 s, six times). (--quiet is checked where it has something to silence, on a terminal:
    test_bar_on_a_terminal_and_quiet_silences_it.)"""
    import json

    cmds = _commands(tmp_path)
    p = subprocess.run([sys.executable, "-c", _DRIVER, json.dumps(cmds)], capture_output=True, text=True,
                       timeout=600, env=_env())
    assert p.returncode == 0, p.stderr[-2000:]
    for name in cmds:
        start, end = p.stderr.index(f"<<start {name}>>"), p.stderr.index(f"<<end {name} ")
        rc = int(p.stderr[end:].split(">>")[0].split()[-1])
        assert rc in (0, 1), (name, p.stderr[start:end][-2000:])
        bad = [m for m in BAR_MARKS if m in p.stderr[start:end]]
        assert not bad, (name, bad, p.stderr[start:end][-500:])


def _run_on_pty(args):
    """Run ``avc ARGS`` with stderr a pseudo-terminal; returns everything written to it."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))   # a 120-column terminal
    chunks = []

    def reader():
        while True:
            try:
                b = os.read(master, 4096)
            except OSError:                      # EIO: the slave side closed
                return
            if not b:
                return
            chunks.append(b)

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    try:
        p = subprocess.run([sys.executable, "-m", "avc", *args], stdout=subprocess.PIPE, stderr=slave,
                           timeout=600, env=_env())
    finally:
        os.close(slave)
    t.join(timeout=10)
    os.close(master)
    assert p.returncode == 0
    return b"".join(chunks).decode("utf-8", "replace")


@pytest.mark.parametrize("args", [["absorber", "rotor", "--mesh-hz", "300,500"],
                                  ["noise", "--concept", "c4", "--snrs-db", "10,30", "--seeds", "1",
                                   "--duration-s", "0.2"]])
def test_bar_on_a_terminal_and_quiet_silences_it(args):
    out = _run_on_pty(args)
    assert "\r" in out and "%|" in out           # a bar is drawn on a terminal ...
    assert all("%|" not in ln for ln in out.split("\n")[:-1]), out   # ... in place: no bar line ends a line
    draws = [d for d in out.replace("\n", "\r").split("\r") if "%|" in d]
    assert len({d.split(":")[0] for d in draws}) == 1, draws        # one bar, not one per run
    quiet = _run_on_pty(args + ["--quiet"])
    assert not any(m in quiet for m in BAR_MARKS), quiet
