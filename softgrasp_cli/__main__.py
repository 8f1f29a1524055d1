"""``python -m softgrasp_cli`` is ``softgrasp``."""

from .cli.main import cli

cli(prog_name="softgrasp")
