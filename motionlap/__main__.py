"""``python -m motionlap``: the command line (the same as the ``motionlap`` script)."""
from motionlap.toolkit.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
