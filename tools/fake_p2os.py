"""``pshal fake p2os``: a fake Pioneer 2 (P2OS) on a new pty or a TCP port, until Ctrl-C.

    pshal fake p2os                       # prints the pty path to use as the driver's port
    pshal fake p2os --baud 38400          # only answers a driver that sets the pty to 38400
    pshal fake p2os --tcp 8101            # port: socket://127.0.0.1:8101 (baud ignored)
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from pshal.drivers.p2os.driver import BAUD_RATES
from pshal.drivers.p2os.fake import FakeP2osRobot
from pshal.drivers.p2os.params import ROBOT_PARAMS


def add_parser(fakes: Any) -> None:
    p = fakes.add_parser("p2os", help="a fake Pioneer 2 robot (P2OS) on a pty or TCP port",
                         description=__doc__,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tcp", type=int, metavar="PORT", default=None,
                   help="listen on 127.0.0.1:PORT (0 = any free port) instead of a pty")
    p.add_argument("--baud", type=int, default=None, choices=BAUD_RATES,
                   help="on a pty, answer only at this rate (default: any rate)")
    p.add_argument("--subclass", default="p2dx", choices=sorted(ROBOT_PARAMS),
                   help="robot subclass reported in the SYNC2 reply (default p2dx)")
    p.add_argument("--name", default="FakeBot", help="robot name in the SYNC2 reply")
    p.add_argument("--sip-period", type=float, default=0.1, metavar="S",
                   help="seconds between SIPs (default 0.1, P2OS's cycle)")
    p.add_argument("--watchdog", type=float, default=2.0, metavar="S",
                   help="the robot stops after this long without a packet (default 2)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    fake = FakeP2osRobot(name=args.name, subclass=args.subclass, baud=args.baud,
                         sip_period_s=args.sip_period, watchdog_s=args.watchdog)
    if args.tcp is None:
        where = fake.pty()
        rate = f"{args.baud} baud" if args.baud else "any baud"
    else:
        where = f"socket://127.0.0.1:{fake.serve_tcp(args.tcp)}"
        rate = "baud ignored"
    with fake:
        print(f"fake P2OS robot {args.name!r} ({args.subclass}) at {where} ({rate}); use it "
              f"as the p2os driver's port. Ctrl-C stops.", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    print(f"fake P2OS robot stopped after {fake.sips_sent} SIPs", flush=True)
    return 0
