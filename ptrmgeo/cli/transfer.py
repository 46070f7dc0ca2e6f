"""``ptrmgeo transfer train|apply``: CycleGAN feature transfer (optional extra, needs torch)."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    """Add ``transfer train`` and ``transfer apply``."""
    from ptrmgeo.cli._group import command_group

    sub = command_group(
        subparsers, "transfer", dest="transfer_command", metavar="ACTION",
        help="CycleGAN feature transfer between real and synthetic terrain (needs torch)",
        description="Unpaired CycleGAN translation between real (R) and synthetic (S) DEMs "
                    "(PTRM paper §9). Needs PyTorch: pip install 'ptrmgeo[transfer]'.",
    )

    t = sub.add_parser("train", help="train a CycleGAN on two DEM catalogs",
                       description="Train G_R: S->R and G_S: R->S on random tiles of the DEMs "
                                   "of two CSV catalogs (columns id,path,group,category,score). "
                                   "A checkpoint is written after every epoch.")
    t.add_argument("real_catalog", metavar="REAL_CATALOG", help="CSV catalog of real DEMs")
    t.add_argument("synth_catalog", metavar="SYNTH_CATALOG", help="CSV catalog of synthetic DEMs")
    t.add_argument("--out", required=True, metavar="DIR", help="checkpoint directory")
    t.add_argument("--epochs", type=int, default=20, help="total epochs (default 20)")
    t.add_argument("--size", type=int, default=256,
                   help="tile size in cells, multiple of 4 (default 256)")
    t.add_argument("--batch", type=int, default=1, help="tiles per domain per step (default 1)")
    t.add_argument("--device", default="auto", help="cpu, cuda or auto (default auto)")
    t.add_argument("--resume", action="store_true",
                   help="continue from the latest checkpoint in --out")
    t.add_argument("--res-blocks", type=int, default=9,
                   help="residual blocks per generator (default 9)")
    t.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    t.add_argument("--steps-per-epoch", type=int, default=None,
                   help="iterations per epoch (default: tiles in the larger domain / batch)")
    t.add_argument("--lr", type=float, default=2e-4, help="Adam learning rate (default 2e-4)")
    t.add_argument("--decay-from", type=int, default=None, metavar="EPOCH",
                   help="decay the learning rate linearly to 0 after this many epochs")
    t.add_argument("--lambda-cycle", type=float, default=10.0,
                   help="cycle-consistency weight (default 10)")
    t.add_argument("--lambda-id", type=float, default=0.0,
                   help="identity-loss weight (default 0 = off)")
    t.add_argument("--pool-size", type=int, default=50,
                   help="history of fakes for the discriminators (default 50, 0 = off)")
    t.add_argument("--ngf", type=int, default=64, help="generator width (default 64)")
    t.add_argument("--ndf", type=int, default=64, help="discriminator width (default 64)")
    t.add_argument("--upsample", choices=("nearest", "bilinear"), default="nearest",
                   help="resize-convolution upsampling (default nearest)")
    t.add_argument("--cell-size", type=float, default=200.0, metavar="M",
                   help="resample DEMs to this cell size in metres (default 200; 0 = native)")
    t.add_argument("--no-augment", action="store_true", help="no random rotations/flips")
    t.add_argument("--threads", type=int, default=None,
                   help="CPU threads for torch (default: torch's choice)")
    t.set_defaults(func=_train)

    a = sub.add_parser("apply", help="translate a DEM with a trained CycleGAN",
                       description="Translate a whole DEM (tiled, feathered) and write a "
                                   "GeoTIFF on the input's grid and CRS, heights in the "
                                   "input's range.")
    a.add_argument("ckpt", metavar="CKPT", help="checkpoint file or checkpoint directory")
    a.add_argument("dem", metavar="DEM", help="input DEM")
    a.add_argument("out", metavar="OUT.tif", help="output GeoTIFF")
    a.add_argument("--direction", required=True, choices=("r2s", "s2r"),
                   help="r2s: synthetic features on real terrain; s2r: real features on "
                        "synthetic terrain")
    a.add_argument("--report", metavar="REPORT.md", default=None,
                   help="write a before/after report (heights, form histograms, PTRM)")
    a.add_argument("--model", default="paper-eq1",
                   help="PTRM model for the report (preset or JSON; default paper-eq1)")
    a.add_argument("--device", default="auto", help="cpu, cuda or auto (default auto)")
    a.add_argument("--tile", type=int, default=None,
                   help="tile size in cells (default: max(training size, 256))")
    a.add_argument("--overlap", type=int, default=None,
                   help="tile overlap in cells (default: a quarter of the tile)")
    a.add_argument("--resample", action="store_true",
                   help="first resample the DEM to the model's training cell size (200 m); "
                        "the output is then on that grid instead of the input's")
    a.add_argument("--threads", type=int, default=None,
                   help="CPU threads for torch (default: torch's choice)")
    a.set_defaults(func=_apply)


def _torch(args: argparse.Namespace) -> None:
    """Import torch (clear error if absent) and apply --threads."""
    from ptrmgeo.errors import ParameterError
    from ptrmgeo.transfer import require_torch

    torch = require_torch()
    if args.threads is not None:
        if args.threads < 1:
            raise ParameterError(f"--threads must be >= 1, got {args.threads}")
        torch.set_num_threads(args.threads)


def _train(args: argparse.Namespace) -> int:
    _torch(args)
    from ptrmgeo.transfer.model import ModelConfig
    from ptrmgeo.transfer.train import TrainConfig, device_name, train

    cfg = TrainConfig(
        epochs=args.epochs, size=args.size, batch=args.batch, lr=args.lr,
        decay_from=args.decay_from, lambda_cycle=args.lambda_cycle, lambda_id=args.lambda_id,
        pool_size=args.pool_size, steps_per_epoch=args.steps_per_epoch,
        augment=not args.no_augment, seed=args.seed,
        cell_m=args.cell_size if args.cell_size > 0 else None,
        model=ModelConfig(ngf=args.ngf, ndf=args.ndf, n_blocks=args.res_blocks,
                          upsample=args.upsample),
    )
    trainer = train(args.real_catalog, args.synth_catalog, args.out, cfg, device=args.device,
                    resume=args.resume)
    last = trainer.history[-1] if trainer.history else None
    print(f"trained {trainer.epoch} epochs on {device_name(trainer.device)}; "
          f"checkpoints in {args.out}")
    if last:
        cyc = last["losses"]["cyc_R"] + last["losses"]["cyc_S"]
        print(f"last epoch: {last['seconds']:.2f} s ({last['seconds_per_iter']:.4f} s/iter), "
              f"cycle loss {cyc:.4f}")
    return 0


def _describe(ckpt: dict) -> str:
    """One line about the trained networks of a checkpoint."""
    cfg, data = ckpt["train_config"], ckpt.get("data", {})
    m = cfg["model"]
    return (f"{m['n_blocks']} residual blocks, ngf {m['ngf']}, ndf {m['ndf']}, "
            f"{m['upsample']} resize-convolution; {cfg['size']}² tiles at "
            f"{cfg['cell_m'] or 'native'} m, {len(data.get('real', []))} real / "
            f"{len(data.get('synthetic', []))} synthetic DEMs")


def _apply(args: argparse.Namespace) -> int:
    _torch(args)
    from ptrmgeo.transfer.apply import DIRECTIONS, translate_file

    dem, out, ckpt = translate_file(args.ckpt, args.dem, args.out, args.direction,
                                    device=args.device, tile=args.tile, overlap=args.overlap,
                                    resample=args.resample)
    print(f"wrote {args.out} ({out.shape[0]}×{out.shape[1]} cells, {DIRECTIONS[args.direction]}, "
          f"checkpoint epoch {ckpt['epoch']})")
    if args.report:
        from ptrmgeo.reports.transfer import write_report

        meta = {"input": str(args.dem), "output": str(args.out),
                "direction": f"{args.direction}: {DIRECTIONS[args.direction]}",
                "checkpoint": f"{ckpt['path']} (epoch {ckpt['epoch']})",
                "network": _describe(ckpt),
                "grid": "resampled to the training cell size" if args.resample
                else "the input's"}
        result = write_report(args.report, dem, out, meta=meta, model=args.model)
        b, a = result["before"], result["after"]
        if b.ptrm is not None and a.ptrm is not None:
            print(f"PTRM ({args.model}): {b.ptrm:.3f} -> {a.ptrm:.3f}")
        else:
            print(f"report without PTRM: {result['missing']}")
        print(f"wrote {args.report}")
    return 0
