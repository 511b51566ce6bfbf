"""``python -m cpod``: the cpod command."""

from cpod.cli import main

if __name__ == "__main__":
    main()
