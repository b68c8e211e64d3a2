"""pshal: Player/Stage-compatible robots in Python.

Installed, every part of pshal sits under this one import root: ``pshal.hal`` (the interfaces,
``Robot``, the runners, recording), ``pshal.sim_backend`` (the simulator), ``pshal.drivers``
(P2OS, SICK LMS200, ACTS, replay), ``pshal.controllers`` (the paper's controllers) and
``pshal.tools`` (the ``pshal`` command). In the repository the five folders stay at the top;
``pshal/`` holds links to them, so a checkout imports exactly as an installed copy does.
"""



def __getattr__(name: str) -> str:
    # Looked up when asked for: importlib.metadata costs ~30 ms that ``pshal --help`` and
    # every subprocess would otherwise pay.
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("pshal")
        except PackageNotFoundError:  # a checkout used without installing it
            return "0+unknown"
    raise AttributeError(f"module 'pshal' has no attribute {name!r}")
