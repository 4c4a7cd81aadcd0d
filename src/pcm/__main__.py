"""``python -m pcm ...``: the ``pcm`` command (see :mod:`pcm.launch`)."""

from .launch import main

if __name__ == "__main__":
    main()
