"""``python -m usblkit``: the same as the ``usblkit`` command."""

from usblkit._entry import main

if __name__ == "__main__":
    main()
