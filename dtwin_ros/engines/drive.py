"""Compatibility shim: the run types live in dtwin_ros.models.run (every layer sees them)."""

from dtwin_ros.models.run import CH, CHANNELS, DriveInputs, RunResult

__all__ = ['CH', 'CHANNELS', 'DriveInputs', 'RunResult']
