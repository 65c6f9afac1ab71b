"""``rotortune check`` as a library call: a Monte Carlo certificate of gains, written to a
folder with its manifest.

The folder gets ``check.json`` (the certificate), ``samples.csv`` (every sample),
``histograms.png`` and ``worst-NNNNN.json`` (each worst sample, for ``rotortune sim
--sample``), moved in together when the whole check is done: an interrupted check leaves
nothing half-written (and the previous complete folder untouched).
"""
from __future__ import annotations

import json
from pathlib import Path

from rotortune.airframe.effectiveness import require_flyable
from rotortune.airframe.vehicle import load_vehicle
from rotortune.campaign.certificate import certificate
from rotortune.campaign.check import Campaign, fly
from rotortune.campaign.figure import histograms
from rotortune.campaign.plants import PlantSamples
from rotortune.core.errors import InputError
from rotortune.core.files import check_folder_target, staged_folder, write_text_atomic
from rotortune.core.runs import Run, vehicle_inputs
from rotortune.pipeline.progress import Progress, quiet


def sample_file_name(index: int) -> str:
    """The file a worst sample is written to, in the check's folder.

    >>> sample_file_name(42)
    'worst-00042.json'
    """
    return f"worst-{index:05d}.json"


def check_to_folder(vehicle: str | Path, gains=None, *, samples: int = 1000,
                    scenario: str | Path = "full-manoeuvre", seed: int = 0,
                    scheduler: str | None = None, workers: int | None = None,
                    out: str | Path = "runs/check", margins: bool = True,
                    duration_s: float | None = None, progress: Progress | None = None,
                    executor=None) -> dict:
    """Check gains on `samples` random plants (`rotortune.campaign`); write the folder.

    Parameters
    ----------
    vehicle : str or Path
        A vehicle file or a bundled name.
    gains : path, optional
        Gains file, parameter file or log; default the vehicle file's.
    samples, scenario, seed, margins, duration_s
        As `rotortune.campaign.check.Campaign.of` and `fly`.
    scheduler : str, optional
        A Dask scheduler's address (``tcp://HOST:PORT``); default: a local cluster.
    workers : int, optional
        Local worker processes [default: one per core]; 0 runs every sample in this
        process, without Dask.
    out : str or Path
        The folder to write.
    progress : callable, optional
        ``progress(done, total, message)`` as samples finish.
    executor : concurrent.futures.Executor, optional
        Run the chunks here instead (tests, a pool of your own).

    Returns
    -------
    dict
        The certificate (`rotortune.campaign.certificate.certificate`), each worst sample
        with the ``sample_file`` it was written to.
    """

    if samples < 1:
        raise InputError("expected at least 1 sample", parameter="samples")
    if workers is not None and workers < 0:
        raise InputError("expected 0 (no Dask) or more workers", parameter="workers")
    out = Path(out)
    check_folder_target(out)
    v = load_vehicle(vehicle)
    require_flyable(v)
    c = Campaign.of(v, gains, scenario, seed=seed, duration_s=duration_s, margins=margins)
    inputs = vehicle_inputs(v) + [p for p in (Path(scenario), gains)
                                  if isinstance(p, (str, Path)) and Path(p).is_file()]
    run = Run(out, "check", {"vehicle": vehicle, "gains": gains, "samples": samples,
                             "scenario": scenario, "seed": seed, "scheduler": scheduler,
                             "workers": workers, "margins": margins,
                             "duration_s": duration_s}, inputs)
    progress = progress or quiet
    if executor is not None:
        r = fly(c, samples, executor=executor, workers=workers, progress=progress)
    elif workers == 0 and scheduler is None:
        r = fly(c, samples, progress=progress)
    else:
        from rotortune.campaign.cluster import dask_executor, default_workers  # deferred: Dask

        with dask_executor(scheduler, workers) as ex:
            r = fly(c, samples, executor=ex, workers=workers or default_workers(),
                    progress=progress)
    cert = certificate(c, r)
    replay = {"vehicle": str(vehicle), "gains": None if gains is None else str(gains),
              "scenario": str(scenario), "duration_s": duration_s}
    for w in cert["worst"]:
        w["sample_file"] = sample_file_name(w["index"])
    names = ["check.json", "samples.csv", "histograms.png"]
    with run:
        with staged_folder(out) as part:
            for w in cert["worst"]:
                doc = {**replay, "vehicle_name": v.name, "seed": seed, "index": w["index"],
                       "status": w["status"], "plant": w["plant"]}
                write_text_atomic(part / w["sample_file"],
                                  json.dumps(doc, indent=1, allow_nan=False) + "\n")
            r.to_csv(part / "samples.csv", [u.name for u in v.units])
            histograms(r, part / "histograms.png",
                       f"{v.name}: {len(r)} samples of {cert['scenario']}, "
                       f"{cert['stable']} stable (lower 95 % bound "
                       f"{100 * cert['stable_fraction_lower_95']:.2f} %)")
            write_text_atomic(part / "check.json",
                              json.dumps(cert, indent=1, allow_nan=False) + "\n")
        run.step("check", outputs=[out / n for n in names]
                 + [out / w["sample_file"] for w in cert["worst"]])
    run.finish({k: cert[k] for k in ("samples", "stable", "stable_fraction",
                                     "stable_fraction_lower_95", "status_counts")})
    return cert


def load_sample(path: str | Path) -> dict:
    """A worst-sample file (`check_to_folder` writes them), checked: the plant and what it
    was drawn for (vehicle, gains, scenario)."""

    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise InputError(f"not JSON: {exc}", file=path) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("plant"), dict):
        raise InputError("not a sample file of rotortune check (no 'plant')", file=path)
    try:
        PlantSamples.from_dicts([doc["plant"]])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"the plant is incomplete or malformed: {exc}", file=path,
                         field="plant") from None
    return doc


__all__ = ["check_to_folder", "load_sample", "sample_file_name"]
