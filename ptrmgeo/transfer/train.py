"""CycleGAN training loop with per-epoch checkpoints and exact resumption.

Adam (lr 2e-4, β = (0.5, 0.999)) for the two generators together and the two
discriminators together; optional linear learning-rate decay to 0 after epoch
``decay_from``; a 50-image history pool of fakes for the discriminators (Zhu et al.).
An epoch is ``steps_per_epoch`` iterations (default: the larger domain's number of
non-overlapping ``size²`` tiles divided by the batch size).  After each epoch the models,
optimizers, epoch, configuration, RNG states, pools and history are written to
``OUT/ckpt_epochNNNN.pt`` (atomically); ``resume=True`` continues from the latest one and
gives the same parameters as an uninterrupted run (same device).
"""

from __future__ import annotations

import json
import logging
import os
import random
import re
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ptrmgeo.errors import InputError, ParameterError, in_file
from ptrmgeo.transfer.data import PTRM_CELL_M, TileSource, build_source
from ptrmgeo.transfer.model import (
    CycleGAN,
    LossWeights,
    ModelConfig,
    discriminator_loss,
    generator_losses,
)

log = logging.getLogger(__name__)

CKPT_FORMAT = "ptrmgeo-cyclegan"
CKPT_VERSION = 1
_CKPT_RE = re.compile(r"ckpt_epoch(\d+)\.pt$")


@dataclass
class TrainConfig:
    """Training settings (stored in every checkpoint)."""

    epochs: int = 20  #: total epochs (the paper: 20)
    size: int = 256  #: tile size, cells (multiple of 4; the paper: 512)
    batch: int = 1  #: tiles per domain per iteration
    lr: float = 2e-4  #: Adam learning rate
    beta1: float = 0.5
    beta2: float = 0.999
    decay_from: int | None = None  #: epochs at full lr before linear decay to 0 (None: no decay)
    lambda_cycle: float = 10.0
    lambda_id: float = 0.0
    pool_size: int = 50  #: history of fakes shown to the discriminators (0 = off)
    steps_per_epoch: int | None = None  #: iterations per epoch (None: from the tile count)
    augment: bool = True  #: random rotations/flips of the tiles
    seed: int = 0
    cell_m: float | None = PTRM_CELL_M  #: resample DEMs to this cell size, m (None: native)
    model: ModelConfig = field(default_factory=ModelConfig)

    def __post_init__(self) -> None:
        if isinstance(self.model, dict):
            self.model = ModelConfig(**self.model)
        if self.epochs < 1:
            raise ParameterError(f"epochs must be >= 1, got {self.epochs}")
        if self.size < 8 or self.size % 4:
            raise ParameterError(f"size must be a multiple of 4 and >= 8, got {self.size}")
        if self.batch < 1:
            raise ParameterError(f"batch must be >= 1, got {self.batch}")
        if self.lr <= 0:
            raise ParameterError(f"lr must be > 0, got {self.lr}")
        if self.decay_from is not None and not 0 <= self.decay_from < self.epochs:
            raise ParameterError(f"decay_from must be in [0, epochs), got {self.decay_from}")
        if self.steps_per_epoch is not None and self.steps_per_epoch < 1:
            raise ParameterError(f"steps_per_epoch must be >= 1, got {self.steps_per_epoch}")
        if self.pool_size < 0 or self.lambda_id < 0 or self.lambda_cycle < 0:
            raise ParameterError("pool_size, lambda_id and lambda_cycle must be >= 0")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})

    def lr_factor(self, epoch: int) -> float:
        """Learning-rate multiplier during 0-based ``epoch`` (linear decay after decay_from)."""
        if self.decay_from is None or epoch < self.decay_from:
            return 1.0
        return 1.0 - (epoch - self.decay_from + 1) / (self.epochs - self.decay_from + 1)


def select_device(device: str = "auto") -> torch.device:
    """``"auto"`` -> cuda if available else cpu; ``"cuda"`` fails clearly without a GPU."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ParameterError("--device cuda: no CUDA GPU is visible to PyTorch "
                                 f"(torch {torch.__version__}); use --device cpu or auto")
        return torch.device(device)
    if device == "cpu":
        return torch.device("cpu")
    raise ParameterError(f"device must be cpu, cuda or auto, not {device!r}")


def device_name(device: torch.device) -> str:
    """Human-readable name of a device (GPU model or 'cpu')."""
    if device.type == "cuda":
        return torch.cuda.get_device_name(device)
    return "cpu"


class ImagePool:
    """History buffer of generated images (Shrivastava et al.; CycleGAN uses 50)."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.images: list[torch.Tensor] = []

    def query(self, batch: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
        """Return a batch where each image is, with p = ½ once full, an older one swapped in."""
        if self.size == 0:
            return batch
        out = []
        for img in batch.detach():
            img = img.unsqueeze(0)
            if len(self.images) < self.size:
                self.images.append(img.clone())
                out.append(img)
            elif rng.random() < 0.5:
                j = int(rng.integers(self.size))
                out.append(self.images[j].clone())
                self.images[j] = img.clone()
            else:
                out.append(img)
        return torch.cat(out, 0)


@dataclass
class EpochStats:
    """What one epoch did (also in ``history.json``)."""

    epoch: int  #: 1-based epoch number
    steps: int
    seconds: float
    seconds_per_iter: float
    lr: float
    losses: dict[str, float]


def _set_requires_grad(nets: list[torch.nn.Module], flag: bool) -> None:
    for net in nets:
        for p in net.parameters():
            p.requires_grad_(flag)


def checkpoint_path(out_dir: Path, epoch: int) -> Path:
    return Path(out_dir) / f"ckpt_epoch{epoch:04d}.pt"


def latest_checkpoint(out_dir: str | Path) -> Path | None:
    """The checkpoint with the highest epoch in ``out_dir`` (None if there is none)."""
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        return None
    found = [(int(m.group(1)), p) for p in out_dir.iterdir() if (m := _CKPT_RE.search(p.name))]
    return max(found)[1] if found else None


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu"
                    ) -> dict[str, Any]:
    """Load a checkpoint file, or the latest one of a directory; checks its format."""
    path = Path(path)
    if path.is_dir():
        latest = latest_checkpoint(path)
        if latest is None:
            raise in_file(path, "no ckpt_epochNNNN.pt checkpoint in this directory")
        path = latest
    if not path.is_file():
        raise in_file(path, "checkpoint not found")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises many types for damaged files
        raise in_file(path, f"not a readable PyTorch checkpoint ({exc})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != CKPT_FORMAT:
        raise in_file(path, "not a ptrmgeo CycleGAN checkpoint")
    if ckpt.get("version", 0) > CKPT_VERSION:
        raise in_file(path, f"checkpoint version {ckpt['version']} is newer than this ptrmgeo")
    ckpt["path"] = str(path)
    return ckpt


def model_from_checkpoint(ckpt: dict[str, Any], device: str | torch.device = "cpu") -> CycleGAN:
    """Rebuild the CycleGAN of a loaded checkpoint, in eval mode."""
    model = CycleGAN(ModelConfig(**ckpt["train_config"]["model"]))
    model.load_state_dict(ckpt["model"])
    return model.to(device).eval()


def _save(obj: dict[str, Any], path: Path) -> None:
    tmp = path.with_suffix(".pt.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


class Trainer:
    """Holds the model, optimizers, pools and RNGs of one training run."""

    def __init__(self, real: TileSource, synth: TileSource, cfg: TrainConfig,
                 device: str | torch.device = "auto") -> None:
        if real.size != cfg.size or synth.size != cfg.size:
            raise ParameterError(f"tile sources have size {real.size}/{synth.size}, "
                                 f"config says {cfg.size}")
        self.real, self.synth, self.cfg = real, synth, cfg
        self.device = select_device(device) if isinstance(device, str) else device
        if self.device.type == "cuda":
            torch.backends.cudnn.benchmark = True
        random.seed(cfg.seed)
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.model = CycleGAN(cfg.model).to(self.device)
        m = self.model
        betas = (cfg.beta1, cfg.beta2)
        self.opt_g = torch.optim.Adam([*m.G_R.parameters(), *m.G_S.parameters()],
                                      lr=cfg.lr, betas=betas)
        self.opt_d = torch.optim.Adam([*m.D_R.parameters(), *m.D_S.parameters()],
                                      lr=cfg.lr, betas=betas)
        self.pool_r, self.pool_s = ImagePool(cfg.pool_size), ImagePool(cfg.pool_size)
        self.weights = LossWeights(cfg.lambda_cycle, cfg.lambda_id)
        self.epoch = 0  # completed epochs
        self.history: list[dict[str, Any]] = []

    @property
    def steps_per_epoch(self) -> int:
        if self.cfg.steps_per_epoch is not None:
            return self.cfg.steps_per_epoch
        return max(1, max(self.real.n_tiles(), self.synth.n_tiles()) // self.cfg.batch)

    def next_batch(self) -> tuple[torch.Tensor, torch.Tensor]:
        """One batch of real and one of synthetic tiles, on the device."""
        b, aug = self.cfg.batch, self.cfg.augment
        r = torch.from_numpy(self.real.batch(self.rng, b, aug))
        s = torch.from_numpy(self.synth.batch(self.rng, b, aug))
        return r.to(self.device, non_blocking=True), s.to(self.device, non_blocking=True)

    def step(self, real_r: torch.Tensor, real_s: torch.Tensor) -> dict[str, float]:
        """One generator update and one discriminator update; returns the losses."""
        m = self.model
        m.train()
        discs = [m.D_R, m.D_S]
        _set_requires_grad(discs, False)
        self.opt_g.zero_grad(set_to_none=True)
        loss_g, parts = generator_losses(m, real_r, real_s, self.weights)
        loss_g.backward()
        self.opt_g.step()
        _set_requires_grad(discs, True)
        self.opt_d.zero_grad(set_to_none=True)
        fake_r = self.pool_r.query(parts.pop("fake_R"), self.rng)
        fake_s = self.pool_s.query(parts.pop("fake_S"), self.rng)
        loss_d_r = discriminator_loss(m.D_R, real_r, fake_r)
        loss_d_s = discriminator_loss(m.D_S, real_s, fake_s)
        (loss_d_r + loss_d_s).backward()
        self.opt_d.step()
        out = {k: float(v.detach()) for k, v in parts.items()}
        out |= {"G": float(loss_g.detach()), "D_R": float(loss_d_r.detach()),
                "D_S": float(loss_d_s.detach())}
        return out

    def run_epoch(self) -> EpochStats:
        """Train one epoch (``steps_per_epoch`` iterations) at this epoch's learning rate."""
        lr = self.cfg.lr * self.cfg.lr_factor(self.epoch)
        for opt in (self.opt_g, self.opt_d):
            for group in opt.param_groups:
                group["lr"] = lr
        n = self.steps_per_epoch
        sums: dict[str, float] = {}
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        t0 = time.perf_counter()
        for _ in range(n):
            for k, v in self.step(*self.next_batch()).items():
                sums[k] = sums.get(k, 0.0) + v
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        dt = time.perf_counter() - t0
        self.epoch += 1
        stats = EpochStats(self.epoch, n, dt, dt / n, lr, {k: v / n for k, v in sums.items()})
        self.history.append(asdict(stats))
        log.info("epoch %d/%d: %d iterations in %.2f s (%.4f s/iter, lr %.2e), cycle %.4f, "
                 "G %.4f, D %.4f", self.epoch, self.cfg.epochs, n, dt, dt / n, lr,
                 stats.losses["cyc_R"] + stats.losses["cyc_S"], stats.losses["G"],
                 stats.losses["D_R"] + stats.losses["D_S"])
        return stats

    # ------------------------------------------------------------ checkpoints

    def state(self) -> dict[str, Any]:
        """Everything needed to resume exactly (tensors moved to the CPU)."""
        rng: dict[str, Any] = {
            "numpy": self.rng.bit_generator.state,
            "torch": torch.get_rng_state(),
            "python": list(random.getstate()[1]),
            "python_version": random.getstate()[0],
            "python_gauss": random.getstate()[2],
        }
        if torch.cuda.is_available():
            rng["cuda"] = torch.cuda.get_rng_state_all()
        return {
            "format": CKPT_FORMAT,
            "version": CKPT_VERSION,
            "epoch": self.epoch,
            "train_config": self.cfg.to_dict(),
            "model": self.model.state_dict(),
            "opt_g": self.opt_g.state_dict(),
            "opt_d": self.opt_d.state_dict(),
            "pools": {"R": [t.cpu() for t in self.pool_r.images],
                      "S": [t.cpu() for t in self.pool_s.images]},
            "rng": rng,
            "history": self.history,
            "data": {"real": list(self.real.ids), "synthetic": list(self.synth.ids),
                     "cell_m": self.real.cell_m, "normalization": "per-tile min/max to [-1, 1]"},
            "torch_version": str(torch.__version__),
            "device": str(self.device),
        }

    def save(self, out_dir: str | Path) -> Path:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        path = checkpoint_path(out_dir, self.epoch)
        _save(self.state(), path)
        (out_dir / "history.json").write_text(json.dumps(self.history, indent=1))
        log.info("checkpoint %s", path)
        return path

    def load_state(self, ckpt: dict[str, Any]) -> None:
        """Restore from a loaded checkpoint (same model configuration required)."""
        saved = ModelConfig(**ckpt["train_config"]["model"])
        if saved != self.cfg.model:
            raise ParameterError(f"{ckpt.get('path', 'checkpoint')}: model configuration "
                                 f"{saved} differs from the requested {self.cfg.model}")
        self.model.load_state_dict(ckpt["model"])
        self.opt_g.load_state_dict(ckpt["opt_g"])
        self.opt_d.load_state_dict(ckpt["opt_d"])
        self.pool_r.images = [t.to(self.device) for t in ckpt["pools"]["R"]]
        self.pool_s.images = [t.to(self.device) for t in ckpt["pools"]["S"]]
        rng = ckpt["rng"]
        self.rng.bit_generator.state = rng["numpy"]
        torch.set_rng_state(rng["torch"].cpu())  # map_location may have moved it to a GPU
        random.setstate((rng["python_version"], tuple(rng["python"]), rng["python_gauss"]))
        if "cuda" in rng and torch.cuda.is_available():
            torch.cuda.set_rng_state_all([s.cpu() for s in rng["cuda"]])
        self.epoch = int(ckpt["epoch"])
        self.history = list(ckpt["history"])


def train_sources(real: TileSource, synth: TileSource, out_dir: str | Path, cfg: TrainConfig,
                  device: str | torch.device = "auto", resume: bool = False,
                  on_epoch: Callable[[EpochStats], None] | None = None) -> Trainer:
    """Train on prepared tile sources, checkpointing into ``out_dir`` after every epoch.

    With ``resume``, the latest checkpoint in ``out_dir`` is loaded first (its model
    configuration must match ``cfg``; ``cfg.epochs`` may be larger than before).
    Returns the trainer (model, history) after the last epoch.
    """
    trainer = Trainer(real, synth, cfg, device)
    if resume:
        latest = latest_checkpoint(out_dir)
        if latest is None:
            log.info("--resume: no checkpoint in %s, starting from epoch 0", out_dir)
        else:
            trainer.load_state(load_checkpoint(latest, map_location=trainer.device))
            log.info("resumed from %s (epoch %d)", latest, trainer.epoch)
    elif latest_checkpoint(out_dir) is not None:
        raise InputError(f"{out_dir}: already holds checkpoints; pass --resume to continue "
                         "or choose another --out")
    log.info("training on %s: %d steps/epoch, batch %d, %d² tiles", device_name(trainer.device),
             trainer.steps_per_epoch, cfg.batch, cfg.size)
    while trainer.epoch < cfg.epochs:
        stats = trainer.run_epoch()
        trainer.save(out_dir)
        if on_epoch is not None:
            on_epoch(stats)
    return trainer


def train(real_catalog: str | Path, synth_catalog: str | Path, out_dir: str | Path,
          cfg: TrainConfig | None = None, device: str = "auto", resume: bool = False) -> Trainer:
    """Train a CycleGAN between the DEMs of a real and a synthetic catalog (CSV)."""
    cfg = cfg or TrainConfig()
    if resume:  # the saved configuration wins for the model; keep the user's epoch count
        latest = latest_checkpoint(out_dir)
        if latest is not None:
            saved = TrainConfig.from_dict(load_checkpoint(latest)["train_config"])
            if saved.to_dict() | {"epochs": cfg.epochs} != cfg.to_dict():
                log.warning("--resume: using the settings stored in %s (epochs = %d)",
                            latest, cfg.epochs)
            saved.epochs = cfg.epochs
            cfg = TrainConfig.from_dict(saved.to_dict())
    real = build_source(real_catalog, "real", cfg.size, cfg.cell_m)
    synth = build_source(synth_catalog, "synthetic", cfg.size, cfg.cell_m)
    return train_sources(real, synth, out_dir, cfg, device=device, resume=resume)
