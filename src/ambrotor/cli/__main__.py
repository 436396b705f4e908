"""``python -m ambrotor.cli``: the same as the ``ambrotor`` script."""

from . import run

if __name__ == "__main__":
    run()
