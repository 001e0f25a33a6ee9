"""The served axis' memory over an hour in real time (``bench_serve.soak``).

Run by hand: ``python benchmarks/bench_soak.py [--soak S]``. ``smismo serve --realtime``
in a process of its own, a client over OPC UA at a 10 ms cycle for ``--soak`` seconds
(3 600 by default), and the server's resident memory every 10 s: its growth from the end
of the first minute (the warm-up) to the end.
"""

from __future__ import annotations

import argparse

from bench_serve import soak


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--soak", type=float, default=3600.0, help="soak time [s]")
    soak(parser.parse_args().soak)


if __name__ == "__main__":
    main()
