from avc.cli import run

run()
