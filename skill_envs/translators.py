"""Skill translators ``T_{S->T}: Z_S -> Z_T`` (inference side): the interface, a registry and the built-ins.

A translator maps a source robot's skill latents ``z`` (``z_dim``-dimensional) to the target robot's skill
space. Every translator is a :class:`torch.nn.Module` with three fixed attributes (``source_robot``,
``target_robot``, ``z_dim``), a batched :meth:`Translator.translate`, and one versioned file format
(:meth:`Translator.save`, :func:`load_translator`). Training lives in ``agents.translators``; this module
holds only what a trained translator needs at inference, so ``skill_envs`` never imports ``agents``.

Built-in names (:func:`make_translator`):

* ``identity``: ``z -> z`` (reference: what a policy gets with no translation).
* ``random``: a fixed random linear map drawn from a seed, orthogonal or Gaussian (reference: chance).
* ``mlp``: :class:`MLPTranslator`, the paper's network (4 ReLU layers of 48 units, Gaussian output with a
  fixed std); the density-matching, domain-adversarial and CycleGAN trainers all produce one.
* ``density``: not a class but the *trained* density-matching translator shipped with the package for a
  robot pair (``make_translator("density", source_robot="BaxterLeft", target_robot="Sawyer")`` is
  :func:`load_shipped_translator`); it exists for the pairs in ``skill_envs/translators_data/``
  (:func:`shipped_translators`), written by ``skill-bench evaluate --table 1 --ship``. Train one for another
  pair with ``skill-bench train-translator`` (``benchmarks.commands.train_translator``) and load it with
  :func:`load_translator`.

Third-party translators: subclass :class:`Translator`, implement :meth:`Translator.forward` (and
:meth:`Translator.config` if the constructor takes more than the three fixed arguments), then either call
``register_translator("mine", MyTranslator)`` or declare an entry point in the group
``skill_envs.translators``::

    [project.entry-points."skill_envs.translators"]
    mine = "my_package.translators:MyTranslator"

Example::

    from skill_envs.translators import load_translator, make_translator

    t = make_translator("random", source_robot="BaxterLeft", target_robot="Sawyer", z_dim=16, seed=0)
    z_target = t.translate(z_source)          # numpy in, numpy out; torch in, torch out
    t.save("runs/random.pt")
    same = load_translator("runs/random.pt", source_robot="BaxterLeft", target_robot="Sawyer")
"""

from __future__ import annotations

import difflib
import math
import os
import re
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from skill_envs.common import atomic_path
from skill_envs.robots import ROBOTS

ENTRY_POINT_GROUP = "skill_envs.translators"
SHIPPED_DIR = Path(__file__).resolve().parent / "translators_data"
FILE_FORMAT = "skill_envs.translator"
FILE_VERSION = 1


class TranslatorError(ValueError):
    """A translator was built, called or loaded with values that do not fit (the message says which)."""


def known_robots() -> list[str]:
    """The robots of skill_envs (``skill_envs.robots.ROBOTS``): the ones with skill envs and skill models."""
    return sorted(ROBOTS)


def _normalized(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def _meant_robots(name: str) -> list[str]:
    """The robot of skill_envs that ``name`` looks like a misspelling of (case, separators, a typo, a prefix
    or suffix of it, or the two-arm data name ``Baxter``); empty for none."""
    robots = known_robots()
    by_norm = {_normalized(r): r for r in robots}
    norm = _normalized(name)
    if norm in by_norm:
        return [by_norm[norm]]
    close = difflib.get_close_matches(norm, list(by_norm), n=1, cutoff=0.8)
    if close:
        return [by_norm[close[0]]]
    if len(norm) < 4:
        return []
    return [robot for known, robot in by_norm.items() if known.startswith(norm) or norm.startswith(known)]


def check_robot_name(name: Any, role: str, *, known_only: bool = False) -> str:
    """``name`` checked as a translator's ``role`` (``source_robot`` / ``target_robot``); returns it.

    A robot of skill_envs passes. A name that looks like a misspelling of one (``"sawyer"``, ``"Baxter"``,
    ``"BaxterLft"``) raises :class:`TranslatorError` (a ``ValueError``) listing the known robots. Any other
    name is a custom robot (a synthetic or third-party skill space) and passes, unless ``known_only``:
    where a skill model or a shipped file of the robot is looked up, only the known robots can work.
    """
    robots = known_robots()
    if not isinstance(name, str) or not name:
        raise TranslatorError(f"{role} must be a non-empty robot name, got {name!r}; known robots: {robots}")
    if name in robots:
        return name
    meant = _meant_robots(name)
    if meant:
        raise TranslatorError(f"{role}={name!r} is not a robot of skill_envs (did you mean "
                              f"{' or '.join(map(repr, meant))}?); known robots: {robots}")
    if known_only:
        raise TranslatorError(f"{role}={name!r} is not a robot of skill_envs; known robots: {robots}")
    return name


# ---------------------------------------------------------------------------------------- interface
class Translator(nn.Module):
    """Base class: maps ``source_robot`` skills to ``target_robot`` skills, both ``z_dim``-dimensional.

    Subclasses implement :meth:`forward` on a float tensor of shape ``(N, z_dim)`` and, when their
    constructor takes extra arguments, :meth:`config` (the keyword arguments that rebuild them; the
    weights travel in the state dict). Two-way models also implement :meth:`inverse`.

    Robot names go through :func:`check_robot_name`: a misspelt robot of skill_envs (``"sawyer"``,
    ``"Baxter"``) raises :class:`TranslatorError` listing the known robots; other names are custom robots.
    """

    def __init__(self, source_robot: str, target_robot: str, z_dim: int):
        super().__init__()
        check_robot_name(source_robot, "source_robot")
        check_robot_name(target_robot, "target_robot")
        if isinstance(z_dim, bool) or not isinstance(z_dim, (int, np.integer)) or z_dim < 1:
            raise TranslatorError(f"z_dim must be a positive integer, got {z_dim!r}")
        self._source_robot = source_robot
        self._target_robot = target_robot
        self._z_dim = int(z_dim)
        self.metadata: dict[str, Any] = {}
        """The ``metadata`` its file was saved with (training settings, the skill models' ``sha256``, ...)."""

    @property
    def source_robot(self) -> str:
        """The robot whose skills this translator reads."""
        return self._source_robot

    @property
    def target_robot(self) -> str:
        """The robot whose skill space this translator writes."""
        return self._target_robot

    @property
    def z_dim(self) -> int:
        """Skill latent dimension (the same on both sides)."""
        return self._z_dim

    def forward(self, z: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        """Translates a float tensor of shape ``(N, z_dim)``; returns ``(N, z_dim)``."""
        raise NotImplementedError(f"{type(self).__name__} must implement forward(z)")

    def config(self) -> dict[str, Any]:
        """Constructor keyword arguments that rebuild this translator (saved with the weights)."""
        return {"source_robot": self.source_robot, "target_robot": self.target_robot, "z_dim": self.z_dim}

    def inverse(self) -> "Translator | None":
        """The target->source translator of a two-way model (shares weights), or ``None``."""
        return None

    # ------------------------------------------------------------------------------------ translate
    def translate(self, z):
        """Translates source skills ``z`` of shape ``(..., z_dim)`` into target skills of the same shape.

        numpy in, numpy out (float32 stays float32, anything else becomes float64), computed without
        gradients; a torch tensor in gives a tensor of the same dtype and device out, differentiable.
        """
        if isinstance(z, torch.Tensor):
            return self._translate_tensor(z)
        array = np.asarray(z)
        if array.dtype.kind not in "fiub":
            raise TranslatorError(f"{type(self).__name__}.translate: z must be numeric, got dtype {array.dtype}")
        out_dtype = np.float32 if array.dtype == np.float32 else np.float64
        with torch.no_grad():
            out = self._translate_tensor(torch.from_numpy(np.ascontiguousarray(array, dtype=out_dtype)))
        return out.numpy().astype(out_dtype, copy=False)

    def _translate_tensor(self, z: torch.Tensor) -> torch.Tensor:
        if z.ndim == 0 or z.shape[-1] != self.z_dim:
            raise TranslatorError(
                f"{type(self).__name__}.translate: expected skills of shape (..., {self.z_dim}) for "
                f"{self.source_robot}->{self.target_robot}, got shape {tuple(z.shape)}"
            )
        if not z.is_floating_point():
            z = z.to(torch.float64)
        dtype = self._compute_dtype()
        flat = z.reshape(-1, self.z_dim).to(dtype)
        out = self.forward(flat)
        return out.reshape(z.shape).to(z.dtype)

    def _compute_dtype(self) -> torch.dtype:
        for tensor in self.parameters():
            return tensor.dtype
        for tensor in self.buffers():
            return tensor.dtype
        return torch.float64

    # ---------------------------------------------------------------------------------- save / load
    def save(self, path: str | os.PathLike, metadata: dict[str, Any] | None = None) -> Path:
        """Writes this translator (class name, config, state dict, optional JSON-like ``metadata``) atomically."""
        name = registered_name(type(self))
        payload = {
            "format": FILE_FORMAT,
            "version": FILE_VERSION,
            "name": name,
            "config": self.config(),
            "state_dict": {key: value.detach().cpu().clone() for key, value in self.state_dict().items()},
            "metadata": dict(metadata or {}),
        }
        path = Path(path)
        with atomic_path(path) as temp, open(temp, "wb") as file:
            torch.save(payload, file)
        return path

    @classmethod
    def load(
        cls,
        path: str | os.PathLike,
        *,
        source_robot: str | None = None,
        target_robot: str | None = None,
        z_dim: int | None = None,
    ) -> "Translator":
        """Loads a translator file (see :func:`load_translator`) and checks it is a ``cls``."""
        translator = load_translator(path, source_robot=source_robot, target_robot=target_robot, z_dim=z_dim)
        if not isinstance(translator, cls):
            raise TranslatorError(
                f"{path}: holds a {type(translator).__name__} ({registered_name(type(translator))!r}), "
                f"not a {cls.__name__}; use skill_envs.translators.load_translator to load any translator"
            )
        return translator

    def extra_repr(self) -> str:
        return f"{self.source_robot}->{self.target_robot}, z_dim={self.z_dim}"


def read_translator_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """The ``metadata`` dict saved with a translator file (training config, objectives, ...)."""
    return dict(_read_payload(Path(path))["metadata"])


def load_translator(
    path: str | os.PathLike,
    *,
    source_robot: str | None = None,
    target_robot: str | None = None,
    z_dim: int | None = None,
) -> Translator:
    """Loads any translator file written by :meth:`Translator.save`, dispatching on its stored name.

    Passing ``source_robot`` / ``target_robot`` / ``z_dim`` checks the file is for those values.
    """
    for role, want in (("source_robot", source_robot), ("target_robot", target_robot)):
        if want is not None:
            check_robot_name(want, role)
    path = Path(path)
    payload = _read_payload(path)
    config = payload["config"]
    expected = {"source_robot": source_robot, "target_robot": target_robot, "z_dim": z_dim}
    for key, want in expected.items():
        if want is not None and config.get(key) != want:
            raise TranslatorError(
                f"{path}: translator is for {key}={config.get(key)!r}, but {key}={want!r} was asked for "
                f"(file translates {config.get('source_robot')!r}->{config.get('target_robot')!r})"
            )
    cls = get_translator_class(payload["name"])
    try:
        translator = cls(**config)
    except (TypeError, TranslatorError) as err:
        raise TranslatorError(f"{path}: cannot rebuild {cls.__name__} from config {config}: {err}") from err
    try:
        translator.load_state_dict(payload["state_dict"])
    except RuntimeError as err:
        raise TranslatorError(f"{path}: weights do not fit {cls.__name__}({config}): {err}") from err
    translator.metadata = dict(payload["metadata"])
    translator.eval()
    return translator


def _read_payload(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise TranslatorError(f"{path}: no such translator file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unreadable file gets the same message
        raise TranslatorError(f"{path}: not a readable translator file ({type(err).__name__}: {err})") from err
    if not isinstance(payload, dict) or payload.get("format") != FILE_FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise TranslatorError(f"{path}: not a skill_envs translator file (format {found!r}, expected {FILE_FORMAT!r})")
    if payload.get("version") != FILE_VERSION:
        raise TranslatorError(
            f"{path}: translator file version {payload.get('version')!r} is not supported (this skill_envs "
            f"reads version {FILE_VERSION}); re-save it with a matching skill_envs"
        )
    missing = [key for key in ("name", "config", "state_dict", "metadata") if key not in payload]
    if missing:
        raise TranslatorError(f"{path}: translator file lacks {missing}")
    return payload


# ----------------------------------------------------------------------------------------- registry
_REGISTRY: dict[str, type[Translator]] = {}


def register_translator(name: str, cls: type[Translator], *, overwrite: bool = False) -> None:
    """Makes ``cls`` available as ``make_translator(name, ...)`` and loadable from saved files."""
    if not isinstance(name, str) or not name:
        raise TranslatorError(f"translator name must be a non-empty string, got {name!r}")
    if not (isinstance(cls, type) and issubclass(cls, Translator)):
        raise TranslatorError(f"register_translator({name!r}, ...): {cls!r} is not a Translator subclass")
    if name in _REGISTRY and _REGISTRY[name] is not cls and not overwrite:
        raise TranslatorError(
            f"translator name {name!r} is already registered to {_REGISTRY[name].__qualname__}; "
            "pass overwrite=True to replace it"
        )
    _REGISTRY[name] = cls


def unregister_translator(name: str) -> None:
    """Removes a registered name (tests and plugins that clean up after themselves)."""
    _REGISTRY.pop(name, None)


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {entry.name: entry for entry in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def get_translator_class(name: str) -> type[Translator]:
    """The class registered (or declared through the ``skill_envs.translators`` entry points) as ``name``."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    entry = _entry_points().get(name)
    if entry is None:
        raise TranslatorError(
            f"unknown translator {name!r}; known: {available_translators()}. Register it with "
            f"skill_envs.translators.register_translator or an entry point in the group {ENTRY_POINT_GROUP!r}"
        )
    try:
        cls = entry.load()
    except Exception as err:  # noqa: BLE001 - report any plugin import failure the same way
        raise TranslatorError(f"translator entry point {name!r} ({entry.value}) failed to load: {err}") from err
    register_translator(name, cls)
    return cls


def available_translators() -> list[str]:
    """Registered names, ``density`` (the shipped trained translators) and entry-point names (not imported
    until used)."""
    return sorted(set(_REGISTRY) | set(_FACTORIES) | set(_entry_points()))


def registered_name(cls: type[Translator]) -> str:
    """The registry name of ``cls`` (needed to save it)."""
    for name, registered in _REGISTRY.items():
        if registered is cls:
            return name
    raise TranslatorError(
        f"{cls.__qualname__} is not registered, so a saved file could not be loaded again; call "
        f"skill_envs.translators.register_translator('<name>', {cls.__name__}) first"
    )


def make_translator(name: str, **kwargs: Any) -> Translator:
    """Builds the translator registered as ``name`` with constructor keyword arguments ``kwargs``.

    ``"density"`` (unless a class was registered under that name) loads the shipped trained translator
    of ``source_robot`` -> ``target_robot`` (:func:`load_shipped_translator`); ``z_dim`` is checked if given.
    """
    for role in ("source_robot", "target_robot"):
        if role in kwargs:
            check_robot_name(kwargs[role], role)
    if name in _FACTORIES and name not in _REGISTRY:
        return _FACTORIES[name](**kwargs)
    return get_translator_class(name)(**kwargs)


# ----------------------------------------------------------------------------------- shipped files
def shipped_translator_path(source_robot: str, target_robot: str) -> Path:
    """Where the package keeps the trained density translator of a pair: ``translators_data/<S>-<T>.pt``."""
    return SHIPPED_DIR / f"{source_robot}-{target_robot}.pt"


def shipped_translators() -> list[tuple[str, str]]:
    """The ``(source_robot, target_robot)`` pairs with a shipped translator file."""
    if not SHIPPED_DIR.is_dir():
        return []
    return sorted(tuple(p.stem.split("-", 1)) for p in SHIPPED_DIR.glob("*-*.pt"))  # type: ignore[misc]


def load_shipped_translator(source_robot: str, target_robot: str, z_dim: int | None = None) -> Translator:
    """The trained density-matching translator shipped for ``source_robot`` -> ``target_robot``.

    Raises :class:`TranslatorError` naming the shipped pairs when there is none for this pair.
    """
    check_robot_name(source_robot, "source_robot", known_only=True)  # also keeps the path inside SHIPPED_DIR
    check_robot_name(target_robot, "target_robot", known_only=True)
    path = shipped_translator_path(source_robot, target_robot)
    if not path.is_file():
        raise TranslatorError(
            f"no shipped translator for {source_robot}->{target_robot} (looked for {path}); shipped pairs: "
            f"{shipped_translators()}. Train one with `skill-bench train-translator --source {source_robot} "
            f"--target {target_robot} --method density --out FILE` and load it with load_translator(FILE)"
        )
    return load_translator(path, source_robot=source_robot, target_robot=target_robot, z_dim=z_dim)


def _shipped_density(source_robot: str, target_robot: str, z_dim: int | None = None, **unused: Any) -> Translator:
    if unused:
        raise TranslatorError(
            f"make_translator('density', ...) loads the shipped trained translator and takes only source_robot, "
            f"target_robot and z_dim; got also {sorted(unused)} (train a new one with agents.translators)"
        )
    return load_shipped_translator(source_robot, target_robot, z_dim)


_FACTORIES: dict[str, Callable[..., Translator]] = {"density": _shipped_density}


# ----------------------------------------------------------------------------------------- built-ins
class IdentityTranslator(Translator):
    """``z -> z``: the reference for "no translation" (and the paper's unfrozen-skill-space ablation)."""

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return z.clone()

    def inverse(self) -> "IdentityTranslator":
        return IdentityTranslator(self.target_robot, self.source_robot, self.z_dim)


class RandomTranslator(Translator):
    """A fixed random linear map ``z -> scale * z @ W`` drawn from ``seed`` (chance-level reference).

    ``kind="orthogonal"``: ``W`` is a random rotation/reflection (QR of a Gaussian matrix, sign-fixed), so
    norms are kept. ``kind="gaussian"``: ``W`` has i.i.d. ``N(0, 1/z_dim)`` entries.
    """

    KINDS = ("orthogonal", "gaussian")

    def __init__(
        self,
        source_robot: str,
        target_robot: str,
        z_dim: int,
        seed: int = 0,
        kind: str = "orthogonal",
        scale: float = 1.0,
    ):
        super().__init__(source_robot, target_robot, z_dim)
        if kind not in self.KINDS:
            raise TranslatorError(f"RandomTranslator kind must be one of {self.KINDS}, got {kind!r}")
        if not math.isfinite(scale):
            raise TranslatorError(f"RandomTranslator scale must be finite, got {scale!r}")
        self.seed, self.kind, self.scale = int(seed), kind, float(scale)
        generator = torch.Generator().manual_seed(self.seed)
        gaussian = torch.randn(self.z_dim, self.z_dim, generator=generator, dtype=torch.float64)
        if kind == "orthogonal":
            q, r = torch.linalg.qr(gaussian)
            matrix = q * torch.sign(torch.diagonal(r))
        else:
            matrix = gaussian / math.sqrt(self.z_dim)
        self.register_buffer("matrix", (self.scale * matrix).to(torch.float32))

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return z @ self.matrix

    def config(self) -> dict[str, Any]:
        return {**super().config(), "seed": self.seed, "kind": self.kind, "scale": self.scale}


def _init_linear(layer: nn.Linear, generator: torch.Generator | None) -> None:
    """PyTorch's default ``nn.Linear`` initialisation, drawn from ``generator`` (no global RNG)."""
    nn.init.kaiming_uniform_(layer.weight, a=math.sqrt(5), generator=generator)
    bound = 1.0 / math.sqrt(layer.in_features)
    nn.init.uniform_(layer.bias, -bound, bound, generator=generator)


def gaussian_mlp(in_dim: int, out_dim: int, hidden: int, layers: int, seed: int | None) -> nn.Sequential:
    """``layers`` ReLU layers of ``hidden`` units then a linear head to ``out_dim`` (seeded init)."""
    generator = None if seed is None else torch.Generator().manual_seed(int(seed))
    modules: list[nn.Module] = []
    width = in_dim
    for _ in range(layers):
        modules += [nn.Linear(width, hidden), nn.ReLU()]
        width = hidden
    modules.append(nn.Linear(width, out_dim))
    with torch.no_grad():
        for module in modules:
            if isinstance(module, nn.Linear):
                _init_linear(module, generator)
    return nn.Sequential(*modules)


class MLPTranslator(Translator):
    """The paper's translation network: an MLP with a Gaussian output of fixed std (the authors' 0.05).

    ``net`` is ``layers`` ReLU layers of ``hidden`` units and a linear mean head. The paper also predicts the
    variance; the authors' code fixes it (``output_std``), and so do we. :meth:`translate` returns the
    mean; :meth:`sample` draws from ``N(mean, output_std^2)``. With ``two_way=True`` a second network
    ``net_back`` translates target->source (CycleGAN), exposed as :meth:`inverse`.
    """

    def __init__(
        self,
        source_robot: str,
        target_robot: str,
        z_dim: int,
        hidden: int = 48,
        layers: int = 4,
        output_std: float = 0.05,
        two_way: bool = False,
        seed: int | None = 0,
    ):
        super().__init__(source_robot, target_robot, z_dim)
        if hidden < 1 or layers < 1:
            raise TranslatorError(f"MLPTranslator needs hidden >= 1 and layers >= 1, got {hidden=} {layers=}")
        if not (output_std >= 0 and math.isfinite(output_std)):
            raise TranslatorError(f"MLPTranslator output_std must be finite and >= 0, got {output_std!r}")
        self.hidden, self.layers, self.output_std = int(hidden), int(layers), float(output_std)
        self.two_way, self.seed = bool(two_way), seed
        self.net = gaussian_mlp(self.z_dim, self.z_dim, self.hidden, self.layers, seed)
        if self.two_way:
            back_seed = None if seed is None else int(seed) + 7919
            self.net_back = gaussian_mlp(self.z_dim, self.z_dim, self.hidden, self.layers, back_seed)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.net(z)

    def sample(self, z: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """A reparameterised draw from ``N(forward(z), output_std^2)`` (differentiable in the mean)."""
        mean = self.net(z)
        if self.output_std == 0:
            return mean
        noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        return mean + self.output_std * noise

    def inverse(self) -> "_InverseMLP | None":
        return _InverseMLP(self) if self.two_way else None

    def config(self) -> dict[str, Any]:
        return {
            **super().config(),
            "hidden": self.hidden,
            "layers": self.layers,
            "output_std": self.output_std,
            "two_way": self.two_way,
            "seed": self.seed,
        }


class _InverseMLP(Translator):
    """The target->source direction of a two-way :class:`MLPTranslator` (shares its ``net_back``)."""

    def __init__(self, owner: MLPTranslator):
        super().__init__(owner.target_robot, owner.source_robot, owner.z_dim)
        self.net = owner.net_back
        self._owner: Callable[[], MLPTranslator] = lambda: owner

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.net(z)

    def inverse(self) -> MLPTranslator:
        return self._owner()

    def save(self, path, metadata=None):  # noqa: ANN001 - same signature as Translator.save
        raise TranslatorError("save the two-way MLPTranslator itself; its inverse() is a view of it")


register_translator("identity", IdentityTranslator)
register_translator("random", RandomTranslator)
register_translator("mlp", MLPTranslator)

__all__ = [
    "ENTRY_POINT_GROUP",
    "FILE_FORMAT",
    "FILE_VERSION",
    "IdentityTranslator",
    "MLPTranslator",
    "RandomTranslator",
    "Translator",
    "TranslatorError",
    "available_translators",
    "gaussian_mlp",
    "get_translator_class",
    "load_shipped_translator",
    "load_translator",
    "make_translator",
    "read_translator_metadata",
    "register_translator",
    "registered_name",
    "shipped_translator_path",
    "shipped_translators",
    "unregister_translator",
]
