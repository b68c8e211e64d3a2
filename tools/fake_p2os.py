"""A fake Pioneer 2 (P2OS) on a new pseudo-terminal or a TCP port, until Ctrl-C. It answers
the P2OS handshake, streams status packets (SIPs) and obeys the motion commands as a Pioneer 2
would, with the robot's own watchdog.

    pshal fake p2os                       # prints the pty path to use as the driver's port
    pshal fake p2os --baud 38400          # only answers a driver that sets the pty to 38400
    pshal fake p2os --tcp 8101            # port: socket://127.0.0.1:8101 (baud ignored)
    pshal fake p2os --battery 11.6 --sonar 1.5   # what its power and sonar devices read
"""

from __future__ import annotations

import argparse
from typing import Any

from pshal.drivers.p2os.params import ROBOT_PARAMS
from pshal.tools.argtypes import Number, positive_float, tcp_port
from pshal.tools.cmd_fake import announce_and_wait, listen, one_of, open_pty, print_result

#: The rates the p2os driver tries (its ``BAUD_RATES``, kept here so that the parser does not
#: load the driver; a test keeps the two equal).
BAUD_RATES: tuple[int, ...] = (9600, 19200, 38400, 57600, 115200)

ROBOT_CLASS = "Pioneer"

#: A SIP carries the battery in tenths of a volt in one byte.
battery_volts = Number(float, low=0.0, high=25.5, what="a voltage (V)")
#: A SIP carries a sonar range in 16 bits of 0.268 mm.
sonar_range = Number(float, low=0.0, high=17.5, what="a range (m)")


def robot_name(text: str) -> str:
    """A name the SYNC2 reply can carry: Latin-1 text without NUL, short enough for one
    packet whatever the subclass."""
    from pshal.drivers.p2os import protocol as p

    longest = max(ROBOT_PARAMS, key=len)
    try:
        p.encode_packet(p.encode_sync2_reply(p.RobotId(text, ROBOT_CLASS, longest)))
        if not text:
            raise ValueError("empty")
    except (ValueError, p.ProtocolError):
        limit = p.MAX_DATA - 4 - len(ROBOT_CLASS) - len(longest)
        raise argparse.ArgumentTypeError(
            f"must be 1 to {limit} Latin-1 characters without NUL, got {text!r}") from None
    return text


def add_parser(fakes: Any) -> None:
    parser = fakes.add_parser(
        "p2os", help="a fake Pioneer 2 robot (P2OS) on a pty or TCP port",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tcp", type=tcp_port, metavar="PORT", default=None,
                        help="listen on 127.0.0.1:PORT (0 = any free port) instead of a pty")
    parser.add_argument("--baud", type=one_of(int, BAUD_RATES, "a baud rate"), default=None,
                        choices=BAUD_RATES,
                        help="on a pty, answer only at this rate (default: any rate)")
    parser.add_argument("--subclass", default="p2dx", choices=sorted(ROBOT_PARAMS),
                        help="robot subclass reported in the SYNC2 reply (default p2dx)")
    parser.add_argument("--name", type=robot_name, default="FakeBot",
                        help="robot name in the SYNC2 reply (default FakeBot)")
    parser.add_argument("--sip-period", type=positive_float, default=0.1, metavar="S",
                        help="seconds between SIPs (default 0.1, P2OS's cycle)")
    parser.add_argument("--watchdog", type=positive_float, default=2.0, metavar="S",
                        help="the robot stops after this long without a packet (default 2)")
    parser.add_argument("--battery", type=battery_volts, default=12.1, metavar="V",
                        help="battery voltage in every SIP (default 12.1)")
    parser.add_argument("--sonar", type=sonar_range, default=5.0, metavar="M",
                        help="what every sonar reads once the driver turns them on, m "
                             "(default 5)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pshal.drivers.p2os.fake import FakeP2osRobot

    fake = FakeP2osRobot(name=args.name, robot_class=ROBOT_CLASS, subclass=args.subclass,
                         baud=args.baud, sip_period_s=args.sip_period,
                         watchdog_s=args.watchdog)
    fake.set_battery(args.battery)
    fake.set_sonar_ranges([args.sonar] * len(fake.params.sonar_poses))
    if args.tcp is None:
        where = open_pty(fake.pty)
        rate = f"{args.baud} baud" if args.baud else "any baud"
    else:
        port = listen(lambda: fake.serve_tcp(args.tcp), "--tcp", args.tcp)
        where = f"socket://127.0.0.1:{port}"
        rate = "baud ignored"
    with fake:
        announce_and_wait(f"fake P2OS robot {args.name!r} ({args.subclass}) at {where} ({rate}); "
                          "use it as the p2os driver's port. Ctrl-C stops.")
    print_result(f"fake P2OS robot stopped after {fake.sips_sent} SIPs")
    return 0
