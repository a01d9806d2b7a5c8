"""``python -m twin.sim.recording FILE.rrd [...]``: what each recording holds (entities, frames, views)."""

import sys

from .listing import format_listing, read_listing

if __name__ == "__main__":  # pragma: no cover - a command
    if len(sys.argv) < 2:
        print("usage: python -m twin.sim.recording FILE.rrd [FILE.rrd ...]", file=sys.stderr)
        sys.exit(2)
    for i, name in enumerate(sys.argv[1:]):
        print(("\n" if i else "") + format_listing(read_listing(name)))
