"""pshal: Player/Stage-compatible robots in Python.

Installed, every part of pshal sits under this one import root: ``pshal.hal`` (the interfaces,
``Robot``, the runners, recording), ``pshal.sim_backend`` (the simulator), ``pshal.drivers``
(P2OS, SICK LMS200, ACTS, replay), ``pshal.controllers`` (the paper's controllers) and
``pshal.tools`` (the ``pshal`` command). In the repository the five folders stay at the top;
``pshal/`` holds links to them, so a checkout imports exactly as an installed copy does.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("pshal")
except PackageNotFoundError:  # a checkout used without installing it
    __version__ = "0+unknown"
