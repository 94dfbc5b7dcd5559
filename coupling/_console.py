"""Console set-up shared by the scripts: the log on stderr, Dask's own chatter only when asked.

The scripts print their results (a summary, the files written) on stdout and log on stderr, so
``python scripts/predict_site.py > summary.txt`` keeps the summary and shows the progress.
Dask distributed logs about 30 INFO lines per local cluster (scheduler, nannies, workers
starting and closing) through the ``distributed`` logger; they say nothing about the physics, so
they show only with ``--verbose``. Worker processes inherit the environment, so the level is
also set through Dask's configuration variable ``DASK_LOGGING__DISTRIBUTED``.
"""

from __future__ import annotations

import logging
import os
import sys

__all__ = ["configure_logging"]

#: Loggers of third-party libraries that are silenced unless verbose.
CHATTY_LOGGERS = ("distributed", "bokeh", "tornado")


def configure_logging(level: int = logging.INFO, *, dask_info: bool = False,
                      fmt: str = "%(message)s") -> None:
    """Log to stderr at `level`; Dask distributed's INFO lines only if `dask_info`.

    Parameters
    ----------
    level : int, default: logging.INFO
        Level of the root logger (metrovib's own logs), e.g. ``logging.WARNING`` for a quiet run.
    dask_info : bool, default: False
        Also show the INFO logs of Dask distributed (cluster start and shutdown): a script's
        ``--verbose``.
    fmt : str, default: "%(message)s"
        Format of the log records.
    """
    logging.basicConfig(level=level, format=fmt, stream=sys.stderr, force=True)
    chatty = min(level, logging.INFO) if dask_info else max(level, logging.WARNING)
    os.environ["DASK_LOGGING__DISTRIBUTED"] = logging.getLevelName(chatty).lower()
    for name in CHATTY_LOGGERS:
        logging.getLogger(name).setLevel(chatty)
