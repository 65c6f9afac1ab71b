"""``rotortune params`` as a library call: a parameter file's or log's firmware parameters.

The summary is what ``rotortune params --json`` prints; `rotortune.report.firmware_summary`
draws it with each parameter's documented range.
"""
from __future__ import annotations

from pathlib import Path

from rotortune.firmware import read_params, spec


def params_summary(file: str | Path, every: bool = False) -> dict:
    """The firmware parameters in a .params/.param file or a .ulg/.bin log.

    Parameters
    ----------
    file : str or Path
    every : bool
        Every parameter, not only those rotortune knows.

    Returns
    -------
    dict
        ``file``, ``firmware``, ``count`` (all parameters), ``params`` (name -> value: those
        known to rotortune, or every one) and ``outside_range`` (known ones outside their
        documented range).

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = os.path.join(tmp, "tuned.params")
    ...     with open(path, "w") as f:
    ...         _ = f.write("MC_ROLLRATE_P,0.15\\nMC_PITCHRATE_P,9.0\\nFOO_BAR,1\\n")
    ...     d = params_summary(path)
    >>> d["firmware"], d["count"], d["params"], d["outside_range"]
    ('px4', 3, {'MC_ROLLRATE_P': 0.15, 'MC_PITCHRATE_P': 9.0}, ['MC_PITCHRATE_P'])
    """

    firmware, params = read_params(file)
    known = {k: v for k, v in params.items() if spec(firmware, k) is not None}
    outside = [k for k, v in known.items()
               if (s := spec(firmware, k)) is not None and not s.in_range(v)]
    return {"file": str(file), "firmware": firmware, "count": len(params),
            "params": params if every else known, "outside_range": outside}


__all__ = ["params_summary"]
