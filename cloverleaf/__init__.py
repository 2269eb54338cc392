"""The application: the `cloverleaf` command, the one-process run, the launcher of agent
processes, process entry points and test certificates."""

from cloverleaf.cli import main
from cloverleaf.closed_loop import run_closed_loop
from cloverleaf.launch import LaunchConfig, launch

__all__ = ["LaunchConfig", "launch", "main", "run_closed_loop"]
