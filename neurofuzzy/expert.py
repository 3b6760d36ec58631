"""``python -m neurofuzzy.expert``: the same command as ``python -m neurofuzzy.world.expert`` (record the scripted
expert's drives of a scenario file; see :func:`neurofuzzy.world.expert.main`)."""

from neurofuzzy.world.expert import main

__all__ = ["main"]

if __name__ == "__main__":
    raise SystemExit(main())
