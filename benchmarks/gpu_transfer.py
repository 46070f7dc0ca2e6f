"""Short CycleGAN training benchmark (feature transfer) for a GPU machine, CPU with --quick.

Real domain: the bundled SRTM-class DEMs of ``catalogs/dems`` (native cells <= 100 m, read
through a CSV catalog and resampled to 200 m exactly as ``ptrmgeo transfer train`` does).
Synthetic domain: spectral fBm DEMs (power-law spectrum, seeded) at 200 m made here, so the
script needs nothing but the package and torch.  Runs the paper's networks (9 residual
blocks, 64 filters, 70×70 PatchGAN) at 256² and 512² tiles for a few short epochs, then
translates one whole 1201² SRTM tile.  Stops starting new work after ``--budget-s``
seconds (default 330) so that the whole script, data preparation included, stays well
under 8 minutes.

Writes ``$OUT/gpu_transfer.json`` if ``$OUT`` is set, else
``benchmarks/results/gpu_transfer.json``: device name, versions, per run the settings,
seconds per epoch and per iteration (first epoch includes cuDNN autotuning; ``steady_*``
excludes it), peak GPU memory, and the translation time.

    python benchmarks/gpu_transfer.py            # GPU (or CPU, slowly) full settings
    python benchmarks/gpu_transfer.py --quick    # tiny settings, seconds on a CPU
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEMS = REPO / "catalogs" / "dems"
#: bundled DEMs with native cells of 100 m or less (coarser ones would be upsampled)
REAL_DEMS = (
    "N42E001.hgt", "N49E011.hgt.zip", "srtm3_N27E088_kangchenjunga.tif",
    "srtm30m_bigtujunga_utm11.tif", "srtm3_jacksboro_fault_tennessee.tif",
    "hydrosheds3_dfw_texas.tif", "srtmgl3_boulder_creek_colorado.tif",
)

log = logging.getLogger("gpu_transfer")


def spectral_fbm(n: int, beta: float, seed: int, relief_m: float) -> np.ndarray:
    """n × n fBm height field with power spectrum ∝ f^-beta, scaled to ``relief_m`` metres."""
    rng = np.random.default_rng(seed)
    fy = np.fft.fftfreq(n)[:, None]
    fx = np.fft.rfftfreq(n)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    amp = f ** (-beta / 2.0)
    amp[0, 0] = 0.0
    phase = rng.uniform(0, 2 * np.pi, amp.shape)
    z = np.fft.irfft2(amp * np.exp(1j * phase), s=(n, n))
    z = (z - z.min()) / (z.max() - z.min())
    return (z * relief_m + 200.0).astype(np.float32)


def build_domains(size: int, n_synth: int, synth_n: int, quick: bool, cell_m: float | None):
    """(real TileSource, synthetic TileSource, seconds) for tiles of ``size``²."""
    from ptrmgeo.transfer.data import TileSource, build_source

    t0 = time.perf_counter()
    names = REAL_DEMS[4:6] if quick else REAL_DEMS
    with tempfile.TemporaryDirectory() as tmp:
        cat = Path(tmp) / "real.csv"
        rows = ["id,path,group,category,score"]
        rows += [f"{Path(n).stem},{DEMS / n},real,R," for n in names if (DEMS / n).exists()]
        cat.write_text("\n".join(rows) + "\n")
        real = build_source(cat, "real", size, cell_m)
    synth = TileSource("synthetic", size, cell_m=cell_m)
    for i in range(n_synth):
        beta = 2.0 + 0.8 * (i % 4) / 3  # fBm with Hurst exponents from 0.5 to 0.9
        synth.add(spectral_fbm(synth_n, beta, seed=i, relief_m=600.0 + 300.0 * (i % 3)),
                  f"fbm{i}")
    return real, synth, time.perf_counter() - t0


def run_one(name: str, size: int, batch: int, epochs: int, steps: int, model_kw: dict,
            cell_m: float | None, device: str, deadline: float, quick: bool) -> dict:
    """Train ``epochs`` × ``steps`` iterations; returns timings (stops at ``deadline``)."""
    import torch

    from ptrmgeo.transfer.model import ModelConfig, count_parameters
    from ptrmgeo.transfer.train import TrainConfig, Trainer, device_name

    real, synth, prep_s = build_domains(size, n_synth=4 if quick else 8,
                                        synth_n=max(2 * size, 64 if quick else 512), quick=quick,
                                        cell_m=cell_m)
    cfg = TrainConfig(epochs=epochs, size=size, batch=batch, steps_per_epoch=steps,
                      model=ModelConfig(**model_kw), seed=0, cell_m=cell_m)
    trainer = Trainer(real, synth, cfg, device=device)
    dev = trainer.device
    if dev.type == "cuda":
        torch.cuda.reset_peak_memory_stats(dev)
    out: dict = {
        "name": name, "device": device_name(dev), "size": size, "batch": batch,
        "steps_per_epoch": steps, "cell_m": cell_m, "model": cfg.model.to_dict(),
        "generator_parameters": count_parameters(trainer.model.G_R),
        "discriminator_parameters": count_parameters(trainer.model.D_R),
        "real_dems": len(real.arrays), "synthetic_dems": len(synth.arrays),
        "data_prep_s": round(prep_s, 3), "epochs": [], "stopped_early": False,
    }
    with tempfile.TemporaryDirectory() as ck:
        for _ in range(epochs):
            if time.perf_counter() > deadline:
                out["stopped_early"] = True
                break
            stats = trainer.run_epoch()
            t0 = time.perf_counter()
            trainer.save(ck)
            out["epochs"].append({
                "epoch": stats.epoch, "seconds": round(stats.seconds, 4),
                "seconds_per_iter": round(stats.seconds_per_iter, 5),
                "checkpoint_s": round(time.perf_counter() - t0, 3),
                "cycle_loss": round(stats.losses["cyc_R"] + stats.losses["cyc_S"], 4),
            })
            log.info("%s epoch %d: %.2f s, %.4f s/iter", name, stats.epoch, stats.seconds,
                     stats.seconds_per_iter)
        if out["epochs"]:
            out["resume_ok"] = resume_check(trainer, real, synth, cfg, ck)
    steady = out["epochs"][1:] or out["epochs"]
    if steady:
        out["steady_seconds_per_iter"] = round(
            float(np.mean([e["seconds_per_iter"] for e in steady])), 5)
        out["steady_seconds_per_epoch"] = round(float(np.mean([e["seconds"] for e in steady])), 4)
        out["iterations_per_second"] = round(1.0 / out["steady_seconds_per_iter"], 2)
    if dev.type == "cuda":
        out["peak_gpu_memory_gib"] = round(torch.cuda.max_memory_allocated(dev) / 2**30, 3)
    if time.perf_counter() < deadline:
        out["apply"] = time_apply(trainer, size, quick)
    return out


def resume_check(trainer, real, synth, cfg, ck: str) -> bool:
    """A fresh trainer loaded from the latest checkpoint equals the live one (on the device)."""
    import torch

    from ptrmgeo.transfer.train import Trainer, latest_checkpoint, load_checkpoint

    fresh = Trainer(real, synth, cfg, device=trainer.device)
    fresh.load_state(load_checkpoint(latest_checkpoint(ck), map_location=trainer.device))
    a, b = trainer.model.state_dict(), fresh.model.state_dict()
    return fresh.epoch == trainer.epoch and all(torch.equal(a[k], b[k]) for k in a)


def time_apply(trainer, size: int, quick: bool) -> dict:
    """Seconds to translate one whole DEM (feathered tiles) with the trained G_R."""
    from ptrmgeo.transfer.apply import translate
    from ptrmgeo.transfer.data import load_dem

    dem = load_dem(DEMS / ("srtm3_jacksboro_fault_tennessee.tif" if quick else "N49E011.hgt.zip"))
    t0 = time.perf_counter()
    out = translate(dem, trainer.model.eval(), "s2r", tile=max(size, 256 if not quick else 64),
                    device=trainer.device, batch=4)
    dt = time.perf_counter() - t0
    return {"dem": Path(dem.attrs["source"]).name, "shape": list(out.shape),
            "seconds": round(dt, 3), "finite": bool(np.isfinite(out.values).any())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="tiny settings that run in seconds on CPU")
    p.add_argument("--device", default="auto", help="cpu, cuda or auto (default auto)")
    p.add_argument("--budget-s", type=float, default=330.0,
                   help="start no new epoch after this many seconds (default 330)")
    p.add_argument("--out", default=None, help="output JSON (default: see module doc)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    for noisy in ("rasterio", "ptrmgeo.ptrm.prepare", "ptrmgeo.io.dem"):
        logging.getLogger(noisy).setLevel(logging.WARNING)
    t_start = time.perf_counter()
    deadline = t_start + args.budget_s

    import torch

    if args.quick:
        torch.set_num_threads(1)  # tiny tensors: threads only add overhead
        tiny = {"ngf": 8, "ndf": 8, "n_blocks": 2}
        plans = [("quick-32", 32, 2, 2, 5, tiny, 200.0)]
    else:
        full = {"ngf": 64, "ndf": 64, "n_blocks": 9}
        # no bundled DEM has a 512² crop at 200 m: the 512² timing run uses native cells
        plans = [("paper-nets-256", 256, 1, 3, 100, full, 200.0),
                 ("paper-nets-256-batch4", 256, 4, 2, 40, full, 200.0),
                 ("paper-nets-512-native-cells", 512, 1, 2, 40, full, None)]
    result = {
        "benchmark": "gpu_transfer", "quick": args.quick,
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "python": platform.python_version(), "torch": str(torch.__version__),
        "cuda": torch.version.cuda, "cudnn": torch.backends.cudnn.version()
        if torch.cuda.is_available() else None,
        "cuda_available": torch.cuda.is_available(), "host_cpus": os.cpu_count(),
        "gpu_memory_gib": round(torch.cuda.get_device_properties(0).total_memory / 2**30, 1)
        if torch.cuda.is_available() else None,
        "budget_s": args.budget_s, "runs": [],
    }
    if not args.quick and args.device != "cuda" and not torch.cuda.is_available():
        log.warning("no CUDA GPU visible: full-size networks on the CPU, 1 iteration per "
                    "epoch only (use --quick for the CPU smoke test)")
        plans = [(n + "-cpu", s, b, e, 1, m, c) for n, s, b, e, _, m, c in plans]
    for name, size, batch, epochs, steps, model_kw, cell_m in plans:
        if time.perf_counter() > deadline:
            result["runs"].append({"name": name, "skipped": "time budget spent"})
            continue
        try:
            result["runs"].append(run_one(name, size, batch, epochs, steps, model_kw, cell_m,
                                          args.device, deadline, args.quick))
        except Exception as exc:  # record and go on: a benchmark should report what it got
            log.exception("%s failed", name)
            result["runs"].append({"name": name, "error": f"{type(exc).__name__}: {exc}"})
    result["device"] = next((r["device"] for r in result["runs"] if "device" in r), None)
    result["total_s"] = round(time.perf_counter() - t_start, 2)
    if args.out:
        path = Path(args.out)
    elif os.environ.get("OUT"):
        path = Path(os.environ["OUT"]) / "gpu_transfer.json"
    else:
        path = REPO / "benchmarks" / "results" / "gpu_transfer.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {path} ({result['total_s']} s on {result['device']})")
    ok = all("error" not in r for r in result["runs"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
