"""Build quad.fmu (--gateway: mavlink_gateway.fmu, --native: quad_native.fmu): `python build_fmu.py [-o PATH]`."""

import sys

from quadfmu.cli import main

if __name__ == "__main__":
    sys.exit(main(["build", *sys.argv[1:]]))
