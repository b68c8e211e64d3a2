"""``pshal fake sicklms200``: a fake SICK LMS200 on a new pty or a TCP port, until Ctrl-C.

    pshal fake sicklms200                 # prints the pty path to use as the driver's port
    pshal fake sicklms200 --tcp 4001      # port: socket://127.0.0.1:4001
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from pshal.drivers.sicklms200.fake import FakeSickLms200


def add_parser(fakes: Any) -> None:
    p = fakes.add_parser("sicklms200", help="a fake SICK LMS200 laser on a pty or TCP port",
                         description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tcp", type=int, metavar="PORT", default=None,
                   help="listen on 127.0.0.1:PORT (0 = any free port) instead of a pty")
    p.add_argument("--rate", type=float, default=5.0, metavar="HZ",
                   help="scans per second while streaming (default 5, the LMS200 at 38400 baud)")
    p.add_argument("--baud", type=int, default=9600, choices=(9600, 19200, 38400, 500000),
                   help="speed at power-on (default 9600)")
    p.add_argument("--fov", type=int, default=180, choices=(100, 180), help="scan width, °")
    p.add_argument("--resolution", type=float, default=0.5, choices=(0.25, 0.5, 1.0),
                   help="angular resolution, °")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    fake = FakeSickLms200(
        transport="pty" if args.tcp is None else "tcp",
        port=args.tcp or 0,
        rate_hz=args.rate,
        baud=args.baud,
        fov_deg=args.fov,
        resolution_deg=args.resolution,
    )
    with fake:
        where = fake.path if args.tcp is None else fake.url
        print(f"fake SICK LMS200 at {where} ({args.baud} baud at power-on); "
              f"use it as the sicklms200 driver's port. Ctrl-C stops.", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    print(f"fake SICK LMS200 stopped after {fake.scans_sent} scans", flush=True)
    return 0
