"""The translator interface in skill_envs: built-ins, batching, registry / entry points, save / load errors."""

from __future__ import annotations

import sys
import textwrap

import numpy as np
import pytest
import torch

from skill_envs import translators as tr
from skill_envs.translators import (
    IdentityTranslator,
    MLPTranslator,
    RandomTranslator,
    Translator,
    TranslatorError,
    load_translator,
    make_translator,
    register_translator,
)

ROBOTS = {"source_robot": "BaxterLeft", "target_robot": "Sawyer", "z_dim": 16}


class ScaleTranslator(Translator):
    """A toy third-party translator: ``z -> factor * z``."""

    def __init__(self, source_robot: str, target_robot: str, z_dim: int, factor: float = 2.0):
        super().__init__(source_robot, target_robot, z_dim)
        self.factor = float(factor)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.factor * z

    def config(self):
        return {**super().config(), "factor": self.factor}


@pytest.fixture
def toy_registered():
    register_translator("toy-scale", ScaleTranslator)
    yield "toy-scale"
    tr.unregister_translator("toy-scale")


@pytest.mark.parametrize("name", ["identity", "random", "mlp"])
def test_builtins_batch_over_leading_dims_numpy_and_torch(name):
    t = make_translator(name, **ROBOTS)
    assert (t.source_robot, t.target_robot, t.z_dim) == ("BaxterLeft", "Sawyer", 16)
    z = np.random.default_rng(0).standard_normal((3, 5, 16))
    out64 = t.translate(z)
    out32 = t.translate(z.astype(np.float32))
    assert out64.shape == (3, 5, 16) and out64.dtype == np.float64
    assert out32.dtype == np.float32
    np.testing.assert_allclose(out64, out32, atol=1e-5)
    flat = t.translate(z.reshape(15, 16))
    np.testing.assert_allclose(flat.reshape(3, 5, 16), out64, atol=1e-6)
    single = t.translate(z[0, 0])
    np.testing.assert_allclose(single, out64[0, 0], atol=1e-6)
    tensor = t.translate(torch.as_tensor(z))
    assert isinstance(tensor, torch.Tensor) and tensor.dtype == torch.float64
    np.testing.assert_allclose(tensor.detach().numpy(), out64, atol=1e-6)


def test_identity_and_random_maps():
    z = np.random.default_rng(1).standard_normal((10, 16)).astype(np.float32)
    np.testing.assert_array_equal(IdentityTranslator(**ROBOTS).translate(z), z)
    rot = RandomTranslator(**ROBOTS, seed=3)
    out = rot.translate(z)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), np.linalg.norm(z, axis=1), rtol=1e-5)
    assert not np.allclose(out, z)
    np.testing.assert_array_equal(RandomTranslator(**ROBOTS, seed=3).translate(z), out)
    assert not np.allclose(RandomTranslator(**ROBOTS, seed=4).translate(z), out)
    gauss = RandomTranslator(**ROBOTS, seed=3, kind="gaussian")
    assert not np.allclose(gauss.translate(z), out)
    with pytest.raises(TranslatorError, match="kind"):
        RandomTranslator(**ROBOTS, kind="nope")


def test_mlp_translator_architecture_and_sampling():
    t = MLPTranslator(**ROBOTS)
    linears = [m for m in t.net if isinstance(m, torch.nn.Linear)]
    assert [m.out_features for m in linears] == [48, 48, 48, 48, 16]
    z = torch.zeros(1000, 16)
    with torch.no_grad():
        draws = t.sample(z, generator=torch.Generator().manual_seed(0)) - t(z)
    assert abs(float(draws.std()) - 0.05) < 0.005
    assert t.inverse() is None
    same = MLPTranslator(**ROBOTS, seed=0)
    np.testing.assert_array_equal(same.translate(np.ones(16)), t.translate(np.ones(16)))
    assert not np.allclose(MLPTranslator(**ROBOTS, seed=1).translate(np.ones(16)), t.translate(np.ones(16)))


def test_two_way_mlp_inverse_shares_weights():
    t = MLPTranslator(**ROBOTS, two_way=True)
    back = t.inverse()
    assert (back.source_robot, back.target_robot) == ("Sawyer", "BaxterLeft")
    assert back.net is t.net_back and back.inverse() is t


def test_translate_rejects_wrong_dim():
    t = IdentityTranslator(**ROBOTS)
    with pytest.raises(TranslatorError, match=r"\(\.\.\., 16\).*\(4, 8\)"):
        t.translate(np.zeros((4, 8)))
    with pytest.raises(TranslatorError, match="dtype"):
        t.translate(np.array(["a"] * 16))


@pytest.mark.parametrize("bad", [{"z_dim": 0}, {"z_dim": 2.5}, {"source_robot": ""}, {"target_robot": None}])
def test_constructor_rejects_bad_values(bad):
    with pytest.raises(TranslatorError):
        IdentityTranslator(**{**ROBOTS, **bad})


SAVE_CASES = [
    ("identity", {}),
    ("random", {"seed": 5, "kind": "gaussian"}),
    ("mlp", {"hidden": 8, "layers": 2, "two_way": True}),
]


@pytest.mark.parametrize("name, kwargs", SAVE_CASES)
def test_save_load_round_trip(tmp_path, name, kwargs):
    t = make_translator(name, **ROBOTS, **kwargs)
    if isinstance(t, MLPTranslator):
        with torch.no_grad():
            for p in t.parameters():
                p.add_(0.1)  # weights differ from a fresh init with the same seed
    path = t.save(tmp_path / "sub" / "t.pt", metadata={"method": "test", "objective": -1.5})
    assert [p.name for p in path.parent.iterdir()] == ["t.pt"]  # no temp file left behind
    loaded = load_translator(path, source_robot="BaxterLeft", target_robot="Sawyer", z_dim=16)
    assert type(loaded) is type(t) and loaded.config() == t.config()
    z = np.random.default_rng(0).standard_normal((7, 16)).astype(np.float32)
    np.testing.assert_array_equal(loaded.translate(z), t.translate(z))
    assert tr.read_translator_metadata(path) == {"method": "test", "objective": -1.5}
    assert type(t).load(path) is not None
    if name == "mlp":
        np.testing.assert_array_equal(loaded.inverse().translate(z), t.inverse().translate(z))


def test_load_errors_name_file_and_value(tmp_path):
    path = IdentityTranslator(**ROBOTS).save(tmp_path / "id.pt")
    with pytest.raises(TranslatorError, match=r"id\.pt.*target_robot='Sawyer'.*'BaxterRight'"):
        load_translator(path, target_robot="BaxterRight")
    with pytest.raises(TranslatorError, match=r"id\.pt.*source_robot='BaxterLeft'"):
        load_translator(path, source_robot="Sawyer")
    with pytest.raises(TranslatorError, match=r"z_dim=16.*z_dim=8"):
        load_translator(path, z_dim=8)
    with pytest.raises(TranslatorError, match=r"id\.pt.*not a RandomTranslator"):
        RandomTranslator.load(path)
    old = tmp_path / "old.pt"
    torch.save({**torch.load(path, weights_only=True), "version": 0}, old)
    with pytest.raises(TranslatorError, match=r"old\.pt.*version 0"):
        load_translator(old)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(TranslatorError, match=r"other\.pt.*not a skill_envs translator file"):
        load_translator(other)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(TranslatorError, match=r"junk\.pt.*not a readable"):
        load_translator(junk)
    with pytest.raises(TranslatorError, match="no such"):
        load_translator(tmp_path / "missing.pt")


def test_atomic_save_keeps_old_file_when_writing_fails(tmp_path, monkeypatch):
    path = IdentityTranslator(**ROBOTS).save(tmp_path / "t.pt")
    before = path.read_bytes()

    def broken_save(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(tr.torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        RandomTranslator(**ROBOTS).save(path)
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["t.pt"]


def test_registry_register_make_save_load_toy(tmp_path, toy_registered):
    assert toy_registered in tr.available_translators()
    t = make_translator(toy_registered, **ROBOTS, factor=3.0)
    np.testing.assert_allclose(t.translate(np.ones(16)), 3.0)
    loaded = load_translator(t.save(tmp_path / "toy.pt"))
    assert isinstance(loaded, ScaleTranslator) and loaded.factor == 3.0
    with pytest.raises(TranslatorError, match="already registered"):
        register_translator(toy_registered, IdentityTranslator)
    with pytest.raises(TranslatorError, match="not a Translator subclass"):
        register_translator("bad", dict)


def test_unknown_and_unregistered_names():
    with pytest.raises(TranslatorError, match=r"unknown translator 'nope'.*identity"):
        make_translator("nope", **ROBOTS)

    class Unregistered(IdentityTranslator):
        pass

    with pytest.raises(TranslatorError, match="not registered"):
        Unregistered(**ROBOTS).save("unused.pt")


def test_entry_point_plugin_is_discovered(tmp_path, monkeypatch):
    (tmp_path / "toy_translator_plugin.py").write_text(textwrap.dedent("""
        import torch
        from skill_envs.translators import Translator

        class NegateTranslator(Translator):
            def forward(self, z: torch.Tensor) -> torch.Tensor:
                return -z
    """))
    info = tmp_path / "toy_translator_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-translator-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[skill_envs.translators]\nnegate = toy_translator_plugin:NegateTranslator\n"
        "broken = toy_translator_plugin:DoesNotExist\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        assert "negate" in tr.available_translators()
        t = make_translator("negate", **ROBOTS)
        np.testing.assert_array_equal(t.translate(np.ones(16)), -np.ones(16))
        assert isinstance(load_translator(t.save(tmp_path / "neg.pt")), Translator)
        with pytest.raises(TranslatorError, match="entry point 'broken'.*failed to load"):
            make_translator("broken", **ROBOTS)
    finally:
        tr.unregister_translator("negate")
        sys.modules.pop("toy_translator_plugin", None)


def test_skill_envs_does_not_import_agents_or_benchmarks():
    import subprocess

    code = (
        "import sys, skill_envs.translators, skill_envs.wrappers; "
        "print([m for m in sys.modules if m.split('.')[0] in ('agents', 'benchmarks')])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
