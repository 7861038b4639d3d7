"""``python -m chair_imagination``: the command line."""

from .cli import app

app(prog_name="chair-imagination")
