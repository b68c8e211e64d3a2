"""A fake SICK LMS200 laser on a new pseudo-terminal or a TCP port, until Ctrl-C. It answers
the LMS200's telegrams (baud change, variant, streaming) and streams synthetic scans.

    pshal fake sicklms200                 # prints the pty path to use as the driver's port
    pshal fake sicklms200 --tcp 4001      # port: socket://127.0.0.1:4001, with baud: 9600
                                          # (a raw bridge keeps one baud)
"""

from __future__ import annotations

import argparse
from typing import Any

from pshal.hal.errors import PshalError
from pshal.tools.argtypes import positive_float, tcp_port
from pshal.tools.cmd_fake import announce_and_wait, listen, one_of, open_pty, print_result

# The LMS200's rates and variants (its protocol's BAUD_MODES and VARIANTS, kept here so that
# the parser does not load numpy; a test keeps them equal).
BAUD_RATES: tuple[int, ...] = (9600, 19200, 38400, 500000)
FIELDS_OF_VIEW: tuple[int, ...] = (100, 180)
RESOLUTIONS: tuple[float, ...] = (0.25, 0.5, 1.0)
#: (field of view °, resolution °) of the LMS200's variants.
VARIANTS: tuple[tuple[int, float], ...] = ((180, 0.5), (180, 1.0), (100, 0.25), (100, 0.5),
                                           (100, 1.0))


def add_parser(fakes: Any) -> None:
    parser = fakes.add_parser(
        "sicklms200", help="a fake SICK LMS200 laser on a pty or TCP port",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tcp", type=tcp_port, metavar="PORT", default=None,
                        help="listen on 127.0.0.1:PORT (0 = any free port) instead of a pty")
    parser.add_argument("--rate", type=positive_float, default=5.0, metavar="HZ",
                        help="scans per second while streaming (default 5, the LMS200 at "
                             "38400 baud)")
    parser.add_argument("--baud", type=one_of(int, BAUD_RATES, "a baud rate"), default=9600,
                        choices=BAUD_RATES, help="speed at power-on (default 9600)")
    parser.add_argument("--fov", type=one_of(int, FIELDS_OF_VIEW, "a field of view"),
                        default=180, choices=FIELDS_OF_VIEW,
                        help="scan width, degrees (default 180)")
    parser.add_argument("--resolution", type=one_of(float, RESOLUTIONS, "a resolution"),
                        default=0.5, choices=RESOLUTIONS,
                        help="angular resolution, degrees (default 0.5; 0.25 only with "
                             "--fov 100)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if (args.fov, args.resolution) not in VARIANTS:
        raise PshalError(
            f"--fov {args.fov} --resolution {args.resolution:g}: the LMS200 has no such "
            "variant; it has " + ", ".join(f"{fov}°/{res:g}°" for fov, res in VARIANTS))
    from pshal.drivers.sicklms200.fake import FakeSickLms200

    fake = FakeSickLms200(
        transport="pty" if args.tcp is None else "tcp",
        port=args.tcp or 0,
        rate_hz=args.rate,
        baud=args.baud,
        fov_deg=args.fov,
        resolution_deg=args.resolution,
    )
    if args.tcp is not None:
        listen(fake.start, "--tcp", args.tcp)
    else:
        open_pty(fake.start)
    where = fake.path if args.tcp is None else fake.url
    try:
        announce_and_wait(f"fake SICK LMS200 at {where} ({args.baud} baud at power-on); "
                          "use it as the sicklms200 driver's port. Ctrl-C stops.")
    finally:
        fake.stop()
    print_result(f"fake SICK LMS200 stopped after {fake.scans_sent} scans")
    return 0
