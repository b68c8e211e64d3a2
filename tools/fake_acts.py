"""``pshal fake acts``: a fake ACTS colour-tracking server on 127.0.0.1, until Ctrl-C.

    pshal fake acts                       # port 5001, ACTS 1.2
    pshal fake acts --port 0 --version 1.0
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from pshal.drivers.acts.fake import FakeActsServer


def add_parser(fakes: Any) -> None:
    p = fakes.add_parser("acts", help="a fake ACTS colour tracker (TCP server)",
                         description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--port", type=int, default=5001,
                   help="TCP port on 127.0.0.1 (default 5001, ACTS's; 0 = any free port)")
    p.add_argument("--version", default="1.2", choices=("1.0", "1.2", "2.0"),
                   help="ACTS wire format (default 1.2)")
    p.add_argument("--width", type=int, default=160, help="image width, pixels")
    p.add_argument("--height", type=int, default=120, help="image height, pixels")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    with FakeActsServer(version=args.version, port=args.port, width=args.width,
                        height=args.height) as fake:
        print(f"fake ACTS {args.version} at 127.0.0.1:{fake.port}; acts driver options: "
              f"{{host: 127.0.0.1, port: {fake.port}, version: \"{args.version}\"}}. "
              "Ctrl-C stops.", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    print(f"fake ACTS stopped after {fake.frames_sent} packets", flush=True)
    return 0
