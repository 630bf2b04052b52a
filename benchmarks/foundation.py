"""The foundation's figures in one command: synthetic clips per second, then depth decode frames
per second for PNG against the packed form (and the floor of reading the depth once).

    python -m benchmarks.foundation            # or: make bench-foundation
"""

from __future__ import annotations

import sys

from benchmarks import bench_decode, bench_synth


def main() -> int:
    print("== synthetic world: clips and frames per second", flush=True)
    code = bench_synth.main(["--desktil", "20", "--workers", "1", "2"])
    print("\n== depth decode: PNG against packed", flush=True)
    return code or bench_decode.main(["--frames", "60", "--repeats", "3"])


if __name__ == "__main__":
    sys.exit(main())
