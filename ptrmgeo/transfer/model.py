"""CycleGAN networks and losses for one-channel height maps (spec ptrm.md §9).

Generator (Zhu et al. 2017, ResNet variant): c7s1-ngf, two stride-2 downsampling convs,
``n_blocks`` residual blocks, two *resize-convolution* upsampling stages (nearest or
bilinear upsample by 2, then a 3×3 convolution — no transposed convolutions, which left
checkerboard artefacts in the paper), c7s1-1 and tanh.  Instance norm throughout.
Input and output: ``(N, 1, H, W)`` heights normalized to [-1, 1]; H and W divisible by 4.

Discriminator: 70×70 PatchGAN (C64-C128-C256-C512, 4×4 convs, LeakyReLU 0.2, instance
norm except on the first layer) giving one realness score per overlapping 70×70 patch.

Losses: least-squares adversarial loss (LSGAN), L1 cycle-consistency (λ = 10) and an
optional L1 identity loss (weight ``lambda_id``; 0 = off).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812

from ptrmgeo.errors import ParameterError

UPSAMPLE_MODES = ("nearest", "bilinear")


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the four networks of a CycleGAN."""

    channels: int = 1  #: channels of the height maps (1)
    ngf: int = 64  #: generator width (filters of the first layer)
    ndf: int = 64  #: discriminator width (filters of the first layer)
    n_blocks: int = 9  #: residual blocks per generator
    d_layers: int = 3  #: stride-2 layers of the PatchGAN (3 -> 70×70 receptive field)
    upsample: str = "nearest"  #: resize-convolution mode: "nearest" or "bilinear"

    def __post_init__(self) -> None:
        if self.upsample not in UPSAMPLE_MODES:
            raise ParameterError(f"upsample must be one of {UPSAMPLE_MODES}, not {self.upsample!r}")
        for name in ("channels", "ngf", "ndf", "d_layers"):
            if getattr(self, name) < 1:
                raise ParameterError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.n_blocks < 0:
            raise ParameterError(f"n_blocks must be >= 0, got {self.n_blocks}")

    def to_dict(self) -> dict:
        return asdict(self)


class ResidualBlock(nn.Module):
    """Two 3×3 reflect-padded convs with instance norm; output = input + F(input)."""

    def __init__(self, ch: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.ReflectionPad2d(1),
            nn.Conv2d(ch, ch, 3),
            nn.InstanceNorm2d(ch),
            nn.ReLU(inplace=True),
            nn.ReflectionPad2d(1),
            nn.Conv2d(ch, ch, 3),
            nn.InstanceNorm2d(ch),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


class ResizeConv(nn.Module):
    """Upsample by 2 (nearest or bilinear), then a 3×3 reflect-padded conv, IN, ReLU."""

    def __init__(self, c_in: int, c_out: int, mode: str) -> None:
        super().__init__()
        self.mode = mode
        self.conv = nn.Sequential(
            nn.ReflectionPad2d(1),
            nn.Conv2d(c_in, c_out, 3),
            nn.InstanceNorm2d(c_out),
            nn.ReLU(inplace=True),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.mode == "bilinear":
            x = F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=False)
        else:
            x = F.interpolate(x, scale_factor=2, mode="nearest")
        return self.conv(x)


class Generator(nn.Module):
    """ResNet generator with resize-convolution upsampling; (N,C,H,W) -> (N,C,H,W), tanh."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        c, g = cfg.channels, cfg.ngf
        layers: list[nn.Module] = [
            nn.ReflectionPad2d(3),
            nn.Conv2d(c, g, 7),
            nn.InstanceNorm2d(g),
            nn.ReLU(inplace=True),
        ]
        for mult in (1, 2):  # d128, d256
            layers += [
                nn.Conv2d(g * mult, g * mult * 2, 3, stride=2, padding=1),
                nn.InstanceNorm2d(g * mult * 2),
                nn.ReLU(inplace=True),
            ]
        layers += [ResidualBlock(g * 4) for _ in range(cfg.n_blocks)]
        layers += [ResizeConv(g * 4, g * 2, cfg.upsample), ResizeConv(g * 2, g, cfg.upsample)]
        layers += [nn.ReflectionPad2d(3), nn.Conv2d(g, c, 7), nn.Tanh()]
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] % 4 or x.shape[-2] % 4:
            raise ValueError(f"generator input height and width must be divisible by 4, got "
                             f"{tuple(x.shape[-2:])}")
        return self.net(x)


class PatchDiscriminator(nn.Module):
    """PatchGAN: (N,C,H,W) -> (N,1,h,w) realness scores; 70×70 patches with 3 stride-2 layers.

    For H = W = 256 the output is 30×30; for 32 it is 2×2 (H ≥ 2**(d_layers+1) + 6 needed).
    """

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        d = cfg.ndf
        layers: list[nn.Module] = [
            nn.Conv2d(cfg.channels, d, 4, stride=2, padding=1),
            nn.LeakyReLU(0.2, inplace=True),
        ]
        mult = 1
        for i in range(1, cfg.d_layers + 1):
            prev, mult = mult, min(2**i, 8)
            stride = 2 if i < cfg.d_layers else 1
            layers += [
                nn.Conv2d(d * prev, d * mult, 4, stride=stride, padding=1),
                nn.InstanceNorm2d(d * mult),
                nn.LeakyReLU(0.2, inplace=True),
            ]
        layers += [nn.Conv2d(d * mult, 1, 4, stride=1, padding=1)]
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def receptive_field(d_layers: int = 3) -> int:
    """Receptive field in cells of a PatchDiscriminator with ``d_layers`` (3 -> 70)."""
    strides = [2] * d_layers + [1, 1]  # first conv + (d_layers - 1) stride-2 + two stride-1
    rf = 1
    for s in reversed(strides):
        rf = (rf - 1) * s + 4
    return rf


def init_weights(module: nn.Module, gain: float = 0.02) -> None:
    """CycleGAN initialisation: conv weights ~ N(0, gain), biases 0."""
    for m in module.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.normal_(m.weight, 0.0, gain)
            if m.bias is not None:
                nn.init.zeros_(m.bias)


class CycleGAN(nn.Module):
    """The four networks: ``G_R: S -> R``, ``G_S: R -> S``, ``D_R`` on R, ``D_S`` on S."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.G_R = Generator(cfg)
        self.G_S = Generator(cfg)
        self.D_R = PatchDiscriminator(cfg)
        self.D_S = PatchDiscriminator(cfg)
        init_weights(self)

    def generator(self, direction: str) -> Generator:
        """The generator for ``"s2r"`` (synthetic -> real, G_R) or ``"r2s"`` (G_S)."""
        if direction == "s2r":
            return self.G_R
        if direction == "r2s":
            return self.G_S

        raise ParameterError(f"direction must be 'r2s' or 's2r', not {direction!r}")


# ---------------------------------------------------------------- losses


def lsgan_loss(pred: torch.Tensor, target_is_real: bool) -> torch.Tensor:
    """Least-squares GAN loss: mean (pred - 1)² for real targets, mean pred² for fake."""
    target = torch.ones_like(pred) if target_is_real else torch.zeros_like(pred)
    return F.mse_loss(pred, target)


def cycle_loss(reconstructed: torch.Tensor, original: torch.Tensor, lam: float = 10.0
               ) -> torch.Tensor:
    """Cycle-consistency loss λ · |F(G(x)) - x|₁ (mean absolute error)."""
    return lam * F.l1_loss(reconstructed, original)


def identity_loss(same: torch.Tensor, original: torch.Tensor, lam_id: float) -> torch.Tensor:
    """Identity loss λ_id · |G(y) - y|₁ for y already in G's target domain."""
    return lam_id * F.l1_loss(same, original)


@dataclass(frozen=True)
class LossWeights:
    """Weights of the CycleGAN objective."""

    lambda_cycle: float = 10.0  #: weight of each cycle-consistency term
    lambda_id: float = 0.0  #: weight of each identity term (0 = off; Zhu et al. used 5)


def generator_losses(model: CycleGAN, real_r: torch.Tensor, real_s: torch.Tensor,
                     w: LossWeights) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Generator objective on one batch; returns (total, parts incl. the fakes as tensors).

    parts: ``adv_R``, ``adv_S``, ``cyc_R``, ``cyc_S``, ``id_R``, ``id_S`` (losses) and
    ``fake_R``, ``fake_S`` (generated batches, for the discriminator step).
    """
    fake_r = model.G_R(real_s)
    fake_s = model.G_S(real_r)
    adv_r = lsgan_loss(model.D_R(fake_r), True)
    adv_s = lsgan_loss(model.D_S(fake_s), True)
    cyc_r = cycle_loss(model.G_R(fake_s), real_r, w.lambda_cycle)  # r -> s -> r
    cyc_s = cycle_loss(model.G_S(fake_r), real_s, w.lambda_cycle)  # s -> r -> s
    total = adv_r + adv_s + cyc_r + cyc_s
    parts = {"adv_R": adv_r, "adv_S": adv_s, "cyc_R": cyc_r, "cyc_S": cyc_s}
    if w.lambda_id > 0:
        id_r = identity_loss(model.G_R(real_r), real_r, w.lambda_id)
        id_s = identity_loss(model.G_S(real_s), real_s, w.lambda_id)
        total = total + id_r + id_s
        parts |= {"id_R": id_r, "id_S": id_s}
    parts |= {"fake_R": fake_r, "fake_S": fake_s}
    return total, parts


def discriminator_loss(disc: nn.Module, real: torch.Tensor, fake: torch.Tensor) -> torch.Tensor:
    """LSGAN discriminator loss ½ (loss(real, 1) + loss(fake, 0)); ``fake`` is detached."""
    return 0.5 * (lsgan_loss(disc(real), True) + lsgan_loss(disc(fake.detach()), False))


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
