"""CycleGAN feature transfer: networks, tiles, training, resumption, DEM translation, CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip(
    "torch", reason="feature transfer needs PyTorch: pip install 'ptrmgeo[transfer]'"
)

from ptrmgeo.errors import InputError, ParameterError  # noqa: E402
from ptrmgeo.transfer.apply import translate, translate_array  # noqa: E402
from ptrmgeo.transfer.data import (  # noqa: E402
    TileSource,
    build_source,
    denormalize,
    dihedral,
    load_dem,
    normalize,
    read_catalog,
)
from ptrmgeo.transfer.model import (  # noqa: E402
    CycleGAN,
    Generator,
    ModelConfig,
    PatchDiscriminator,
    cycle_loss,
    receptive_field,
)
from ptrmgeo.transfer.train import (  # noqa: E402
    TrainConfig,
    Trainer,
    latest_checkpoint,
    load_checkpoint,
    model_from_checkpoint,
    train_sources,
)

TINY = ModelConfig(ngf=4, ndf=4, n_blocks=1)
REAL_DEM = "srtm3_jacksboro_fault_tennessee.tif"


@pytest.fixture(autouse=True)
def _one_thread():
    """Tiny models: one thread is faster than two on a shared machine, and deterministic."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _write_synthetic(path: Path, n: int = 96, seed: int = 1, hole: bool = False) -> Path:
    """A smooth fBm-like DEM (sum of blurred noise octaves) at 200 m in UTM 33N."""
    import rasterio
    from rasterio.transform import from_origin
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    z = np.zeros((n, n))
    for octave in range(4):
        sigma = 8.0 / 2**octave
        z += gaussian_filter(rng.standard_normal((n, n)), sigma, mode="wrap") * sigma**1.5 * 40
    z = (z - z.min() + 100.0).astype(np.float32)
    if hole:
        z[10:20, 30:45] = -9999.0
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                       crs="EPSG:32633", transform=from_origin(500_000, 5_000_000, 200, 200),
                       nodata=-9999.0) as dst:
        dst.write(z, 1)
    return path


def _catalog(path: Path, dems: list[Path], group: str) -> Path:
    lines = ["id,path,group,category,score"]
    for i, d in enumerate(dems):
        rel = Path(d).resolve()
        lines.append(f"{group}{i},{rel},{group},X,")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def sources(dems, tmp_path_factory) -> tuple[TileSource, TileSource]:
    tmp = tmp_path_factory.mktemp("transfer_src")
    real_cat = _catalog(tmp / "real.csv", [dems / REAL_DEM], "real")
    synth_cat = _catalog(tmp / "synth.csv", [_write_synthetic(tmp / "s.tif")], "synthetic")
    return build_source(real_cat, "real", 32), build_source(synth_cat, "synthetic", 32)


@pytest.fixture(scope="module")
def trained_ckpt(sources, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("transfer_ckpt")
    cfg = TrainConfig(epochs=1, size=32, batch=2, steps_per_epoch=3, model=TINY)
    train_sources(*sources, out, cfg, device="cpu")
    return out


# ---------------------------------------------------------------- networks


@pytest.mark.parametrize("shape", [(32, 32), (32, 48), (44, 36)])
@pytest.mark.parametrize("upsample", ["nearest", "bilinear"])
def test_generator_keeps_shape(shape, upsample):
    g = Generator(ModelConfig(ngf=4, n_blocks=2, upsample=upsample))
    x = torch.rand(2, 1, *shape) * 2 - 1
    with torch.no_grad():
        y = g(x)
    assert y.shape == x.shape
    assert float(y.abs().max()) <= 1.0  # tanh


def test_generator_rejects_sizes_not_divisible_by_4():
    with pytest.raises(ValueError, match="divisible by 4"):
        Generator(TINY)(torch.zeros(1, 1, 30, 32))


def test_default_architecture_has_no_transposed_convolutions():
    for cfg in (ModelConfig(), ModelConfig(ngf=4, ndf=4, upsample="bilinear")):
        model = CycleGAN(cfg)
        kinds = {type(m).__name__ for m in model.modules()}
        assert not any("Transpose" in k for k in kinds)
        assert "InstanceNorm2d" in kinds
        res = [m for m in model.G_R.modules() if type(m).__name__ == "ResidualBlock"]
        assert len(res) == 9
        assert sum(type(m).__name__ == "ResizeConv" for m in model.G_R.modules()) == 2


def test_patch_discriminator_output_and_70x70_receptive_field():
    d = PatchDiscriminator(ModelConfig(ndf=4))
    assert d(torch.zeros(1, 1, 256, 256)).shape == (1, 1, 30, 30)
    assert d(torch.zeros(3, 1, 32, 32)).shape == (3, 1, 2, 2)
    assert receptive_field(3) == 70
    # the input cells that influence one interior output cell span exactly 70 × 70
    # (instance norm mixes in whole-image statistics, so take it out for this measurement)
    for i, layer in enumerate(d.net):
        if isinstance(layer, torch.nn.InstanceNorm2d):
            d.net[i] = torch.nn.Identity()
    x = torch.randn(1, 1, 160, 160, requires_grad=True)
    out = d(x)
    out[0, 0, out.shape[2] // 2, out.shape[3] // 2].backward()
    rows = np.flatnonzero(x.grad[0, 0].abs().sum(1).numpy() > 0)
    cols = np.flatnonzero(x.grad[0, 0].abs().sum(0).numpy() > 0)
    assert rows[-1] - rows[0] + 1 == 70
    assert cols[-1] - cols[0] + 1 == 70


def test_model_config_validates():
    with pytest.raises(ParameterError, match="upsample"):
        ModelConfig(upsample="transposed")
    with pytest.raises(ParameterError):
        ModelConfig(n_blocks=-1)


# ---------------------------------------------------------------- tiles


def test_normalize_roundtrip_and_range(rng):
    tile = rng.uniform(120.0, 2400.0, (16, 16)).astype(np.float32)
    norm, lo, hi = normalize(tile)
    assert norm.min() == pytest.approx(-1.0) and norm.max() == pytest.approx(1.0)
    np.testing.assert_allclose(denormalize(norm, lo, hi), tile, rtol=1e-5)


def test_dihedral_gives_the_8_symmetries(rng):
    tile = rng.standard_normal((8, 8))
    variants = {dihedral(tile, k).tobytes() for k in range(8)}
    assert len(variants) == 8
    assert all(sorted(dihedral(tile, k).ravel()) == sorted(tile.ravel()) for k in range(8))


def test_crops_skip_nodata(rng):
    a = rng.uniform(0, 100, (40, 40)).astype(np.float32)
    a[:, 20] = np.nan  # only crops left or right of column 20 are valid
    src = TileSource("real", 16)
    assert src.add(a, "a")
    assert not src.add(np.full((40, 40), np.nan, np.float32), "empty")
    assert not src.add(a[:10, :10], "small")
    for _ in range(50):
        tile, lo, hi = src.sample(rng)
        assert tile.shape == (16, 16) and np.isfinite(tile).all()
        assert -1.0 <= tile.min() and tile.max() <= 1.0
    # columns 0..19 give 5 column offsets, 21..39 give 4; 25 row offsets
    assert src.n_positions == (5 + 4) * 25


def test_sources_from_catalogs_are_resampled_to_200m(sources):
    real, synth = sources
    # Jacksboro: 403 × 344 cells of ~74 × 93 m -> about 150 × 160 cells of 200 m
    (arr,) = real.arrays
    assert 140 <= arr.shape[1] <= 165 and 150 <= arr.shape[0] <= 170
    assert synth.arrays[0].shape == (96, 96)  # already at 200 m
    b = real.batch(np.random.default_rng(0), 3)
    assert b.shape == (3, 1, 32, 32) and b.dtype == np.float32


def test_catalog_errors_name_the_file(tmp_path, dems):
    with pytest.raises(InputError, match="nope.csv"):
        read_catalog(tmp_path / "nope.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("id,file\na,b.tif\n")
    with pytest.raises(InputError, match="bad.csv.*'path'"):
        read_catalog(bad)
    missing = tmp_path / "missing.csv"
    missing.write_text("id,path\na,not_there.tif\n")
    with pytest.raises(InputError, match="not_there.tif"):
        read_catalog(missing)
    rel = tmp_path / "sub" / "rel.csv"
    rel.parent.mkdir()
    _write_synthetic(tmp_path / "s.tif")
    rel.write_text("id,path,group,category,score\ns,../s.tif,synthetic,SP,0.4\n")
    (item,) = read_catalog(rel)
    assert item.path == (tmp_path / "s.tif").resolve() and item.score == 0.4
    assert item.sea_level is None
    rel.write_text("id,path,score\ns,../s.tif,high\n")
    with pytest.raises(InputError, match="line 2: score 'high'"):
        read_catalog(rel)


def test_sea_level_column_masks_sea_out_of_the_tiles(tmp_path):
    dem = _write_synthetic(tmp_path / "s.tif", n=64)
    z = load_dem(dem).values
    sea = float(np.quantile(z, 0.3))
    cat = tmp_path / "c.csv"
    cat.write_text(f"id,path,sea_level\ns,s.tif,{sea}\n")
    src = build_source(cat, "real", 16)
    (arr,) = src.arrays
    assert np.isnan(arr).mean() == pytest.approx(0.3, abs=0.01)
    assert np.nanmin(arr) > sea


def test_tile_size_too_large_is_a_clear_error(tmp_path):
    cat = _catalog(tmp_path / "c.csv", [_write_synthetic(tmp_path / "s.tif", n=40)], "s")
    with pytest.raises(InputError, match="smaller --size"):
        build_source(cat, "synthetic", 64)


# ---------------------------------------------------------------- training


def _eval_cycle(model: CycleGAN, r: torch.Tensor, s: torch.Tensor) -> float:
    model.eval()
    with torch.no_grad():
        loss = cycle_loss(model.G_R(model.G_S(r)), r) + cycle_loss(model.G_S(model.G_R(s)), s)
    return float(loss)


def test_training_lowers_the_cycle_loss(sources):
    cfg = TrainConfig(epochs=1, size=32, batch=4, lr=2e-3, model=ModelConfig(ngf=8, ndf=4,
                      n_blocks=1), pool_size=0)
    trainer = Trainer(*sources, cfg, device="cpu")
    rng = np.random.default_rng(99)
    r = torch.from_numpy(sources[0].batch(rng, 8))
    s = torch.from_numpy(sources[1].batch(rng, 8))
    before = _eval_cycle(trainer.model, r, s)
    for _ in range(25):
        trainer.step(*trainer.next_batch())
    after = _eval_cycle(trainer.model, r, s)
    assert after < 0.7 * before, (before, after)


def test_resume_gives_identical_parameters(sources, tmp_path):
    cfg2 = TrainConfig(epochs=2, size=32, batch=2, steps_per_epoch=3, model=TINY, pool_size=2)
    cfg1 = TrainConfig(epochs=1, size=32, batch=2, steps_per_epoch=3, model=TINY, pool_size=2)
    straight = train_sources(*sources, tmp_path / "a", cfg2, device="cpu")
    train_sources(*sources, tmp_path / "b", cfg1, device="cpu")
    with pytest.raises(InputError, match="--resume"):
        train_sources(*sources, tmp_path / "b", cfg2, device="cpu")
    resumed = train_sources(*sources, tmp_path / "b", cfg2, device="cpu", resume=True)
    assert resumed.epoch == straight.epoch == 2
    a, b = straight.model.state_dict(), resumed.model.state_dict()
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert latest_checkpoint(tmp_path / "b").name == "ckpt_epoch0002.pt"
    ckpt = load_checkpoint(tmp_path / "b")
    assert ckpt["epoch"] == 2 and ckpt["train_config"]["model"]["n_blocks"] == 1
    assert {"opt_g", "opt_d", "rng", "pools", "history"} <= ckpt.keys()
    assert [h["epoch"] for h in ckpt["history"]] == [1, 2]
    assert all(h["seconds"] > 0 and h["seconds_per_iter"] > 0 for h in ckpt["history"])
    rebuilt = model_from_checkpoint(ckpt)
    assert all(torch.equal(rebuilt.state_dict()[k], a[k]) for k in a)


def test_seeded_runs_repeat_and_identity_loss_is_optional(sources):
    def run(seed: int, lambda_id: float = 0.0) -> tuple[CycleGAN, dict]:
        cfg = TrainConfig(size=32, batch=1, model=TINY, seed=seed, lambda_id=lambda_id)
        trainer = Trainer(*sources, cfg, device="cpu")
        losses = [trainer.step(*trainer.next_batch()) for _ in range(2)][-1]
        return trainer.model, losses

    (a, la), (b, _), (c, _) = run(0), run(0), run(1)
    pa, pb, pc = (dict(m.named_parameters()) for m in (a, b, c))
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    assert not all(torch.equal(pa[k], pc[k]) for k in pa)
    assert "id_R" not in la
    _, lid = run(0, lambda_id=5.0)
    assert lid["id_R"] > 0 and lid["id_S"] > 0


def test_linear_lr_decay():
    cfg = TrainConfig(epochs=4, decay_from=2)
    assert [cfg.lr_factor(e) for e in range(4)] == pytest.approx([1, 1, 2 / 3, 1 / 3])
    assert TrainConfig(epochs=3).lr_factor(2) == 1.0
    with pytest.raises(ParameterError):
        TrainConfig(size=30)


def test_device_cuda_without_gpu_is_a_clear_error(sources, tmp_path):
    if torch.cuda.is_available():
        pytest.skip("a GPU is visible")
    with pytest.raises(ParameterError, match="no CUDA GPU"):
        Trainer(*sources, TrainConfig(size=32, model=TINY), device="cuda")


def test_not_a_checkpoint(tmp_path):
    bad = tmp_path / "x.pt"
    bad.write_bytes(b"garbage")
    with pytest.raises(InputError, match="x.pt"):
        load_checkpoint(bad)
    with pytest.raises(InputError, match="no ckpt_epoch"):
        load_checkpoint(tmp_path)


# ---------------------------------------------------------------- apply


class _Identity(torch.nn.Module):
    def forward(self, x):
        return x


def test_feathered_tiling_is_seamless_for_an_exact_generator(rng):
    """With an identity network the blended tiles must give back the input exactly."""
    a = rng.uniform(-1, 1, (77, 93)).astype(np.float32)
    for tile, overlap in [(32, 8), (32, 0), (128, None), (16, 7)]:
        out = translate_array(a, _Identity(), tile=tile, overlap=overlap)
        assert out.shape == a.shape
        np.testing.assert_allclose(out, a, atol=1e-6)


def test_translate_small_dem_keeps_grid_crs_and_nodata(trained_ckpt, tmp_path):
    path = _write_synthetic(tmp_path / "hole.tif", n=72, seed=5, hole=True)
    dem = load_dem(path)
    model = model_from_checkpoint(load_checkpoint(trained_ckpt))
    out = translate(dem, model, "s2r", tile=32)
    assert out.shape == dem.shape and out.rio.crs == dem.rio.crs
    np.testing.assert_allclose(tuple(out.rio.transform()), tuple(dem.rio.transform()))
    hole = np.isnan(dem.values)
    assert hole.sum() == 150 and np.array_equal(np.isnan(out.values), hole)
    v = out.values[~hole]
    assert np.isfinite(v).all()
    assert np.nanmin(dem.values) - 1e-3 <= v.min() and v.max() <= np.nanmax(dem.values) + 1e-3
    assert v.std() > 0
    with pytest.raises(ParameterError, match="direction"):
        translate(dem, model, "x2y")


def test_cli_train_then_apply_writes_a_georeferenced_geotiff(dems, tmp_path, capsys):
    import rioxarray

    from ptrmgeo.cli import main

    real = _catalog(tmp_path / "real.csv", [dems / REAL_DEM], "real")
    synth = _catalog(tmp_path / "synth.csv", [_write_synthetic(tmp_path / "s.tif")], "synthetic")
    ck = tmp_path / "ckpt"
    common = ["--size", "32", "--res-blocks", "1", "--ngf", "4", "--ndf", "4",
              "--steps-per-epoch", "2", "--device", "cpu"]
    assert main(["transfer", "train", str(real), str(synth), "--out", str(ck), "--epochs", "1",
                 *common]) == 0
    assert main(["transfer", "train", str(real), str(synth), "--out", str(ck), "--epochs", "2",
                 "--resume", *common]) == 0
    assert latest_checkpoint(ck).name == "ckpt_epoch0002.pt"
    assert "trained 2 epochs" in capsys.readouterr().out

    src = dems / "srtmgl3_boulder_creek_colorado.tif"
    out_tif, report = tmp_path / "out.tif", tmp_path / "report.md"
    assert main(["transfer", "apply", str(ck), str(src), str(out_tif), "--direction", "r2s",
                 "--report", str(report), "--device", "cpu"]) == 0
    before = rioxarray.open_rasterio(src, masked=True).squeeze("band", drop=True)
    after = rioxarray.open_rasterio(out_tif, masked=True).squeeze("band", drop=True)
    assert after.shape == before.shape and after.rio.crs == before.rio.crs
    np.testing.assert_allclose(tuple(after.rio.transform()), tuple(before.rio.transform()))
    assert np.isfinite(after.values).all()
    reread = load_dem(out_tif)  # what `ptrmgeo score` reads
    assert reread.dtype == np.float32 and reread.shape == before.shape
    text = report.read_text()
    assert "## Heights" in text and "mean_slope_deg" in text
    assert ("**PTRM:** before" in text) or ("Not computed:" in text)

    assert main(["transfer", "apply", str(ck), str(src), str(out_tif), "--direction",
                 "r2s", "--device", "cpu", "--tile", "30"]) == 2
    assert "tile must be a multiple of 4" in capsys.readouterr().err


def test_apply_resample_translates_at_the_training_scale(trained_ckpt, dems, tmp_path):
    from ptrmgeo.transfer.apply import translate_file

    src = dems / REAL_DEM
    dem, out, ckpt = translate_file(trained_ckpt, src, tmp_path / "o.tif", "s2r", device="cpu",
                                    resample=True)
    assert ckpt["train_config"]["cell_m"] == 200.0
    assert out.shape == dem.shape and 150 <= out.shape[0] <= 170  # 200 m cells, not 93 m
    assert out.rio.resolution() == pytest.approx((200.0, -200.0))
    assert np.isfinite(out.values[np.isfinite(dem.values)]).all()


def test_report_scores_both_dems_with_geomorphons_and_ptrm(trained_ckpt, tmp_path):
    pytest.importorskip("ptrmgeo.geomorphon.api", reason="ptrmgeo.geomorphons not available")
    from ptrmgeo.reports.transfer import write_report
    from ptrmgeo.transfer.apply import translate_file

    src = _write_synthetic(tmp_path / "s.tif", n=96, seed=3)
    dem, out, _ = translate_file(trained_ckpt, src, tmp_path / "o.tif", "s2r", device="cpu")
    res = write_report(tmp_path / "r.md", dem, out, meta={"input": str(src)})
    assert res["missing"] is None
    for side in (res["before"], res["after"]):
        assert sum(side.fractions.values()) == pytest.approx(1.0)
        assert np.isfinite(side.ptrm)
    text = (tmp_path / "r.md").read_text()
    assert "**PTRM:** before" in text and "| valley (valley) |" in text
