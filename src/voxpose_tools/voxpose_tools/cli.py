"""python -m voxpose_tools.cli COMMAND: the Python side of ./ros2_ws/voxpose."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    print(f"voxpose {argv[0] if argv else ''}: not implemented yet", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
