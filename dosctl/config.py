"""System description files (TOML) and the embedded paper test system (``data/``)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import control
import numpy as np

from ._validate import FloatArray, as_float_array
from .design import MPCDesign
from .errors import ConfigError, DosctlError
from .plant import NetworkedPlant

__all__ = ["SystemConfig", "default_system_path", "load_system"]

_DEFAULT_NAME = "paper_test_system.toml"


def default_system_path() -> Path:
    """Path of the embedded paper test system (packaged in the wheel, or the repo's data/)."""
    packaged = resources.files("dosctl").joinpath("data", _DEFAULT_NAME)
    if packaged.is_file():
        return Path(str(packaged))
    repo = Path(__file__).resolve().parents[1] / "data" / _DEFAULT_NAME
    if repo.is_file():
        return repo
    raise ConfigError(f"the embedded system file {_DEFAULT_NAME} is missing from the install")


@dataclass(frozen=True)
class SystemConfig:
    """A loaded system description: one plant and one design per channel.

    Attributes
    ----------
    name : str
        Free-text name of the system.
    path : Path
        File it was read from.
    plants, designs : dict
        Per channel name (e.g. ``"shared"``, ``"independent"``).
    epsilon : dict
        Detection half-width per channel name (float or per-channel array), label ``eq:region``.
    steps, realizations, seed : int
        Simulation settings.
    reasons : dict
        One line of justification per chosen parameter.
    """

    name: str
    path: Path
    plants: dict[str, NetworkedPlant]
    designs: dict[str, MPCDesign]
    epsilon: dict[str, float | FloatArray]
    steps: int
    realizations: int
    seed: int
    reasons: dict[str, str] = field(default_factory=dict)

    @property
    def channels(self) -> list[str]:
        """Names of the channel configurations, in file order."""
        return list(self.designs)

    def region(self, channel: str) -> Any:
        """The detection region C(M, L) of a channel (a :class:`dosctl.DetectionRegion`)."""
        from .detection import DetectionRegion

        plant = self.plants[channel]
        return DetectionRegion(plant.channel_delivery, self.epsilon[channel])


def _get(table: dict[str, Any], key: str, where: str) -> Any:
    if key not in table:
        raise ConfigError(f"{where}: missing key '{key}'")
    return table[key]


def _matrix(table: dict[str, Any], key: str, where: str) -> FloatArray:
    value = _get(table, key, where)
    try:
        return as_float_array(f"{where}.{key}", value)
    except DosctlError as exc:
        raise ConfigError(str(exc)) from None


def load_system(path: str | Path | None = None) -> SystemConfig:
    """Read a system description file; without ``path``, the embedded paper system.

    The format is documented in ``data/paper_test_system.toml``.

    Parameters
    ----------
    path : str or Path, optional
        The TOML file; ``None`` loads the embedded paper test system.

    Raises
    ------
    ConfigError
        If the file is missing, not TOML, lacks a key, or a value fails a gate (the gate's
        message is kept, prefixed with the file name).
    """
    p = default_system_path() if path is None else Path(path)
    if not p.is_file():
        raise ConfigError(f"system file not found: {p}")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not a valid TOML file ({exc})") from None
    try:
        plant_t = _get(doc, "plant", str(p))
        design_t = _get(doc, "design", str(p))
        chans = _get(doc, "channels", str(p))
        if not isinstance(chans, dict) or not chans:
            raise ConfigError(f"{p}: [channels] must hold at least one [channels.NAME] table")
        A = _matrix(plant_t, "A", "plant")
        B = _matrix(plant_t, "B", "plant")
        if B.ndim == 1:
            B = B.reshape(-1, 1)
        dt = plant_t.get("dt", 1.0)
        n = A.shape[0] if A.ndim == 2 else 1
        sys = control.ss(A, B, np.eye(n), np.zeros((n, B.shape[1])), dt)
        noise = _matrix(plant_t, "noise_cov", "plant")
        x_mean = plant_t.get("x_mean")
        x_cov = plant_t.get("x_cov")
        horizon = _get(design_t, "horizon", "design")
        Q = _matrix(design_t, "Q", "design")
        Omega = _matrix(design_t, "Omega", "design")
        Psi = _matrix(design_t, "Psi", "design")
        plants: dict[str, NetworkedPlant] = {}
        designs: dict[str, MPCDesign] = {}
        eps: dict[str, float | FloatArray] = {}
        for name, chan in chans.items():
            where = f"channels.{name}"
            delivery = _get(chan, "delivery", where)
            plant = NetworkedPlant(sys, delivery, noise, x_mean=x_mean, x_cov=x_cov)
            plants[name] = plant
            designs[name] = MPCDesign(plant, horizon, Q, Omega, Psi)
            e = _get(chan, "epsilon", where)
            ea = as_float_array(f"{where}.epsilon", e)
            eps[name] = float(ea) if ea.ndim == 0 else ea
        sim = doc.get("simulation", {})
        reasons = {str(k): str(v) for k, v in doc.get("reasons", {}).items()}
        return SystemConfig(
            name=str(doc.get("name", p.stem)),
            path=p,
            plants=plants,
            designs=designs,
            epsilon=eps,
            steps=int(sim.get("steps", 50)),
            realizations=int(sim.get("realizations", 1000)),
            seed=int(sim.get("seed", 0)),
            reasons=reasons,
        )
    except ConfigError:
        raise
    except (DosctlError, ValueError, TypeError) as exc:
        raise ConfigError(f"{p}: {exc}") from None
