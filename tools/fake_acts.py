"""A fake ACTS colour-tracking server on 127.0.0.1, until Ctrl-C. Each request gets one
packet of synthetic blobs in the chosen ACTS wire format.

    pshal fake acts                       # port 5001, ACTS 1.2
    pshal fake acts --port 0 --acts-version 1.0
"""

from __future__ import annotations

import argparse
from typing import Any

from pshal.tools.argtypes import Number, tcp_port
from pshal.tools.cmd_fake import announce_and_wait, listen, print_result

#: The ACTS wire formats the fake and the acts driver speak.
ACTS_VERSIONS = ("1.0", "1.2", "2.0")

#: An image side, pixels: what the acts driver accepts.
image_size = Number(int, low=1, high=4096, what="a size in pixels")


def add_parser(fakes: Any) -> None:
    parser = fakes.add_parser(
        "acts", help="a fake ACTS colour tracker (TCP server)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--port", type=tcp_port, default=5001,
                        help="TCP port on 127.0.0.1 (default 5001, ACTS's; 0 = any free port)")
    parser.add_argument("--acts-version", default="1.2", choices=ACTS_VERSIONS,
                        help="ACTS wire format (default 1.2)")
    parser.add_argument("--width", type=image_size, default=160,
                        help="image width, pixels (default 160)")
    parser.add_argument("--height", type=image_size, default=120,
                        help="image height, pixels (default 120)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pshal.drivers.acts.fake import FakeActsServer

    fake = FakeActsServer(version=args.acts_version, port=args.port, width=args.width,
                          height=args.height)
    listen(fake.start, "--port", args.port)
    try:
        announce_and_wait(f"fake ACTS {args.acts_version} at 127.0.0.1:{fake.port}; acts driver "
                          f"options: {{host: 127.0.0.1, port: {fake.port}, "
                          f"version: \"{args.acts_version}\"}}. Ctrl-C stops.")
    finally:
        fake.stop()
    print_result(f"fake ACTS stopped after {fake.frames_sent} packets")
    return 0
