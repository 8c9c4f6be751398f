"""The MAPPO actor, its model file and the policy that plays it (``mappo:PATH`` in ``evaluate``).

A MAPPO model file is a zip of plain data, no pickled code:

* ``mappo.json``: the format tag and version, the actor's architecture (``arch``,
  ``features_dim``, ``hidden``, ``obs_shape``), the env's **observation settings** the actor was
  trained with (every :class:`~coverage_envs.env_config.EnvConfig` keyword that shapes an
  observation, see :func:`observation_settings`), how the policy acts (``acting``:
  ``deterministic``, the most likely action, or sampled from the actor's distribution at
  ``temperature``; ``collision_free``, the team's actions resolved so that the env blocks none
  (:mod:`train.collision_free`); :func:`check_acting`; a key the file lacks takes its value from
  :data:`DEFAULT_ACTING`) and a summary of the training run;
* ``actor.pt`` / ``critic.pt``: ``torch.save`` of the networks' ``state_dict`` (tensors only),
  read back with ``torch.load(weights_only=True)``.

:class:`MAPPOPolicy` computes the observations the actor was trained on itself, whatever
observation keywords the evaluation env was built with: it mirrors the episode in its own
:class:`~coverage_envs.coverage_core.CoverageCore` built from the stored settings (same map,
same starts, the same actions; it checks every step that its robots stand where the env's do).
Actions are the most likely unmasked ones (or drawn from the masked distribution, seeded by
``reset(env, seed)``, when the model's ``acting`` says so), with the deadlock breaking
(``unstick``) and, when ``acting`` says so, the collision-free resolution of
:class:`~train.sb3_policy.SB3Policy`.

:class:`Actor` has the same layers, under the same names, as the policy half of the SB3
(Maskable)PPO network of :func:`train.networks.policy_kwargs`, so a BC or PPO model zip's
weights (its ``policy.pth``, also a plain ``state_dict``) load into it (:func:`actor_from_sb3_zip`).
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from baselines.policy import EnvView
from coverage_envs.coverage_core import CoverageCore
from coverage_envs.env_config import OBSERVATION_KEYWORDS, EnvConfig, same_observations
from coverage_envs.faults import ReplayedFaults
from coverage_envs.results_folder import atomic_path
from train.networks import ARCHITECTURES, SmallCNN
from train.sb3_policy import SB3Policy

#: ``format`` tag of ``mappo.json``.
MODEL_FORMAT = "coverage-envs-mappo"
#: Version of the model file layout.
MODEL_VERSION = 1


#: How a model acts when its file does not say (:func:`check_acting`).
#: ``collision_free`` is on: on the validation suites it removes every blocked move of the shipped
#: models at an equal or lower makespan (docs/training.md, "How a learned policy acts").
DEFAULT_ACTING: dict[str, Any] = {"deterministic": True, "temperature": 1.0, "collision_free": True}


def check_acting(acting: dict[str, Any], source: str = "acting") -> dict[str, Any]:
    """``acting`` with the defaults of :data:`DEFAULT_ACTING` filled in; a clear error naming
    ``source`` for an unknown key, a non-boolean ``deterministic`` or ``collision_free``, or a
    temperature not > 0."""
    unknown = sorted(set(acting) - set(DEFAULT_ACTING))
    if unknown:
        raise ValueError(f"{source}: unknown acting key(s) {', '.join(unknown)} (known: {', '.join(DEFAULT_ACTING)})")
    full = {**DEFAULT_ACTING, **acting}
    for flag in ("deterministic", "collision_free"):
        if not isinstance(full[flag], bool):
            raise ValueError(f"{source}: {flag} must be true or false, got {full[flag]!r}")
    temperature = full["temperature"]
    if isinstance(temperature, bool) or not isinstance(temperature, (int, float)) or not 0 < temperature < math.inf:
        raise ValueError(f"{source}: temperature must be a positive number, got {temperature!r}")
    return {
        "deterministic": full["deterministic"],
        "temperature": float(temperature),
        "collision_free": full["collision_free"],
    }


#: Steps of the policy's mirror core before it would truncate (never, in practice).
_MIRROR_MAX_CYCLES = 2**31 - 1


def observation_settings(config: EnvConfig) -> dict[str, Any]:
    """The observation keywords of ``config`` (``view_radius``, ``global_context``, ...) as JSON
    values: :meth:`EnvConfig.observation_kwargs`, so faults, rewards and the map stay out."""
    return config.observation_kwargs()


def check_observation_settings(settings: dict[str, Any], source: str) -> dict[str, Any]:
    """``settings`` with every observation keyword of this version's :class:`EnvConfig` (those
    added after the model was saved at their defaults), if every key is one of them."""
    known = set(OBSERVATION_KEYWORDS)
    unknown = sorted(set(settings) - known)
    if unknown:
        raise ValueError(
            f"{source}: the model was trained with observation keyword(s) {', '.join(unknown)} that this "
            f"version of coverage-envs does not know (known: {', '.join(sorted(known))})"
        )
    try:
        return observation_settings(EnvConfig(**settings))
    except ValueError as error:
        raise ValueError(f"{source}: the model's observation settings are invalid: {error}") from None


def _orthogonal(module: nn.Module, gain: float) -> None:
    for layer in module.modules():
        if isinstance(layer, (nn.Linear, nn.Conv2d)):
            nn.init.orthogonal_(layer.weight, gain=gain)
            if layer.bias is not None:
                nn.init.zeros_(layer.bias)


class Actor(nn.Module):
    """The shared policy network: one robot's observation -> 5 action logits (masked to ``-inf``).

    Args:
        obs_shape: ``(channels, window, window)``.
        arch: ``"cnn"`` (:class:`SmallCNN` features, one hidden layer) or ``"mlp"`` (the flattened
            observation, two hidden layers), as :func:`train.networks.policy_kwargs`.
        features_dim: Output size of the CNN features.
        hidden: Width of the hidden layers.
    """

    def __init__(
        self, obs_shape: tuple[int, int, int], arch: str = "cnn", features_dim: int = 128, hidden: int = 128
    ) -> None:
        super().__init__()
        if arch not in ARCHITECTURES:
            raise ValueError(f"unknown architecture {arch!r}; choose from {', '.join(ARCHITECTURES)}")
        self.obs_shape = tuple(int(s) for s in obs_shape)
        self.arch, self.features_dim, self.hidden = arch, features_dim, hidden
        self.features: nn.Module
        if arch == "cnn":
            self.features = SmallCNN(spaces.Box(0.0, 1.0, self.obs_shape, dtype=np.float32), features_dim)
            width, sizes = features_dim, [hidden]
        else:
            self.features = nn.Flatten()
            width, sizes = math.prod(self.obs_shape), [2 * hidden, hidden]
        layers: list[nn.Module] = []
        for size in sizes:
            layers += [nn.Linear(width, size), nn.Tanh()]
            width = size
        self.policy_net = nn.Sequential(*layers)
        self.action_net = nn.Linear(width, 5)
        _orthogonal(self.features, math.sqrt(2))
        _orthogonal(self.policy_net, math.sqrt(2))
        _orthogonal(self.action_net, 0.01)

    def forward(self, observations: torch.Tensor, masks: torch.Tensor | None = None) -> torch.Tensor:
        """``(B, 5)`` logits; ``-inf`` where ``masks`` (``(B, 5)`` bool) is False."""
        logits: torch.Tensor = self.action_net(self.policy_net(self.features(observations)))
        if masks is not None:
            logits = logits.masked_fill(~masks, -math.inf)
        return logits

    def spec(self) -> dict[str, Any]:
        """The constructor arguments (stored in ``mappo.json``)."""
        return {
            "arch": self.arch,
            "features_dim": self.features_dim,
            "hidden": self.hidden,
            "obs_shape": self.obs_shape,
        }


#: Prefixes of an SB3 ActorCriticPolicy ``state_dict`` -> the :class:`Actor`'s.
_SB3_PREFIXES = {
    "features_extractor.": "features.",
    "mlp_extractor.policy_net.": "policy_net.",
    "action_net.": "action_net.",
}


def _read_zip_tensors(archive: zipfile.ZipFile, name: str, path: Path) -> dict[str, torch.Tensor]:
    try:
        raw = archive.read(name)
    except KeyError:
        raise ValueError(f"{path}: no {name} in the model zip") from None
    state = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    if not isinstance(state, dict):
        raise ValueError(f"{path}: {name} is not a state_dict")
    return state


def actor_from_sb3_zip(path: str | Path, arch: str, obs_shape: tuple[int, int, int]) -> Actor:
    """An :class:`Actor` with the policy weights of an SB3 PPO / MaskablePPO (BC) model zip.

    Only ``policy.pth`` (a ``state_dict``) is read, with ``torch.load(weights_only=True)``.

    Raises:
        ValueError: when the weights do not fit ``arch`` and ``obs_shape`` (other network or
            observation settings).
    """
    target = Path(path)
    with zipfile.ZipFile(target) as archive:
        state = _read_zip_tensors(archive, "policy.pth", target)
    return actor_from_sb3_state(state, arch, obs_shape, str(target))


def actor_from_sb3_state(
    state: dict[str, torch.Tensor], arch: str, obs_shape: tuple[int, int, int], source: str = "the SB3 model"
) -> Actor:
    """An :class:`Actor` with the policy half of an SB3 ActorCriticPolicy ``state_dict``
    (``model.policy.state_dict()`` of a PPO / MaskablePPO model of :func:`train.networks.policy_kwargs`)."""
    mapped = {}
    for key, value in state.items():
        for old, new in _SB3_PREFIXES.items():
            if key.startswith(old):
                mapped[new + key[len(old) :]] = value
    actor = Actor(obs_shape, arch)
    try:
        actor.load_state_dict(mapped)
    except RuntimeError as error:
        raise ValueError(
            f"{source}: its policy weights do not fit a {arch} actor on observations of shape {obs_shape} "
            f"(same --arch and observation settings as that model?): {error}"
        ) from None
    return actor


def is_mappo_zip(path: str | Path) -> bool:
    """Whether ``path`` is a MAPPO model zip (else, for example, an SB3 one)."""
    with zipfile.ZipFile(path) as archive:
        return "mappo.json" in archive.namelist()


def save_model(
    path: str | Path,
    actor: Actor,
    observation: dict[str, Any],
    *,
    critic: nn.Module | None = None,
    critic_spec: dict[str, Any] | None = None,
    info: dict[str, Any] | None = None,
    acting: dict[str, Any] | None = None,
) -> Path:
    """Write a MAPPO model zip (see the module docstring) and return its path."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    meta = {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        "actor": actor.spec(),
        "observation": observation,
        "acting": check_acting(acting or {}),
        "critic": critic_spec,
        "info": info or {},
    }
    with atomic_path(target) as temporary, zipfile.ZipFile(temporary, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("mappo.json", json.dumps(meta, indent=2, default=str) + "\n")
        for name, module in (("actor.pt", actor), ("critic.pt", critic)):
            if module is not None:
                buffer = io.BytesIO()
                torch.save(module.state_dict(), buffer)
                archive.writestr(name, buffer.getvalue())
    return target


def read_model(path: str | Path) -> tuple[dict[str, Any], Actor, dict[str, torch.Tensor] | None]:
    """``(meta, actor, critic_state)`` of a MAPPO model zip (``critic_state`` ``None`` if absent)."""
    target = Path(path)
    if not target.is_file():
        raise FileNotFoundError(f"no model file {str(target)!r}")
    with zipfile.ZipFile(target) as archive:
        try:
            meta = json.loads(archive.read("mappo.json"))
        except KeyError:
            raise ValueError(f"{target}: not a MAPPO model (no mappo.json); use its own kind (ppo, bc, ...)") from None
        spec = _check_header(meta, target)
        actor = Actor(tuple(spec["obs_shape"]), spec["arch"], spec["features_dim"], spec["hidden"])
        actor.load_state_dict(_read_zip_tensors(archive, "actor.pt", target))
        critic = _read_zip_tensors(archive, "critic.pt", target) if "critic.pt" in archive.namelist() else None
    meta["observation"] = check_observation_settings(meta.get("observation", {}), str(target))
    meta["acting"] = check_acting(meta.get("acting", {}), str(target))
    actor.eval()
    return meta, actor, critic


def _check_header(meta: Any, target: Path) -> dict[str, Any]:
    """The ``actor`` entry of a model's ``mappo.json`` once its format, version and every field
    the actor is built from have the right JSON kind (a clear refusal naming the field if not)."""
    if not isinstance(meta, dict):
        raise ValueError(f"{target}: mappo.json is not a JSON object")
    version = meta.get("version", 0)
    if meta.get("format") != MODEL_FORMAT or not isinstance(version, int) or version > MODEL_VERSION:
        raise ValueError(f"{target}: unsupported model format {meta.get('format')!r} v{version}")
    spec = meta.get("actor")
    if not isinstance(spec, dict):
        raise ValueError(f"{target}: mappo.json field 'actor' must be an object, got {spec!r}")
    shape = spec.get("obs_shape")
    if not (isinstance(shape, list) and len(shape) == 3 and all(type(n) is int and 0 < n <= 4096 for n in shape)):
        raise ValueError(f"{target}: mappo.json field 'actor.obs_shape' must be 3 integers 1-4096, got {shape!r}")
    if not isinstance(spec.get("arch"), str):
        raise ValueError(f"{target}: mappo.json field 'actor.arch' must be a string, got {spec.get('arch')!r}")
    for name in ("features_dim", "hidden"):
        value = spec.get(name)
        if type(value) is not int or not 0 < value <= 65536:
            raise ValueError(f"{target}: mappo.json field 'actor.{name}' must be an integer 1-65536, got {value!r}")
    for name in ("observation", "acting"):
        if not isinstance(meta.get(name, {}), dict):
            raise ValueError(f"{target}: mappo.json field {name!r} must be an object, got {meta[name]!r}")
    return spec


def with_acting(source: str | Path, target: str | Path, **acting: Any) -> Path:
    """Copy the model zip ``source`` to ``target`` with its ``acting`` keys replaced by ``acting``
    (``deterministic``, ``temperature``, ``collision_free``); the networks are copied byte for byte."""
    meta, _, _ = read_model(source)
    new = check_acting({**meta["acting"], **acting}, "with_acting")
    with zipfile.ZipFile(source) as old:
        stored = json.loads(old.read("mappo.json"))
        stored["acting"] = new
        parts = {name: old.read(name) for name in old.namelist() if name != "mappo.json"}
    Path(target).parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as temporary, zipfile.ZipFile(temporary, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("mappo.json", json.dumps(stored, indent=2, default=str) + "\n")
        for name, data in parts.items():
            archive.writestr(name, data)
    return Path(target)


class _ActorModel:
    """What :class:`SB3Policy` reads of a model: its observation space."""

    def __init__(self, actor: Actor) -> None:
        self.actor = actor
        self.observation_space = spaces.Box(0.0, 1.0, actor.obs_shape, dtype=np.float32)


class MAPPOPolicy(SB3Policy):
    """The MAPPO actor acting for every robot, on observations built with its own settings.

    Args:
        actor: The shared policy network.
        observation: The observation settings it was trained with (:func:`observation_settings`).
        name: Label in evaluation tables.
        deterministic: Most likely action (else sampled).
        unstick: Deadlock breaking of :class:`SB3Policy`.
        temperature: Divides the logits before the softmax (the sampled and the unstick draws;
            the most likely action is the same at any temperature).
        collision_free: Resolve the team's actions so that the env blocks none
            (:class:`SB3Policy`); :func:`load_policy` passes the model's ``acting`` value (on
            by default), a policy built here directly (a DAgger student) has it off unless asked.
    """

    def __init__(
        self,
        actor: Actor,
        observation: dict[str, Any],
        name: str = "mappo",
        deterministic: bool = True,
        unstick: bool = True,
        temperature: float = 1.0,
        collision_free: bool = False,
    ) -> None:
        super().__init__(
            _ActorModel(actor),
            name=name,
            deterministic=deterministic,
            use_masks=True,
            unstick=unstick,
            collision_free=collision_free,
        )
        self.actor = actor
        self.temperature = check_acting({"temperature": temperature}, name)["temperature"]
        # every observation keyword, those added after the model was saved at their defaults
        self.observation = observation_settings(EnvConfig(**observation))
        self._mirrors: dict[tuple[int, bool, int | None, bool], tuple[CoverageCore, ReplayedFaults | None]] = {}
        self._replay: ReplayedFaults | None = None
        self._pending: np.ndarray | None = None  # the last actions, replayed once the env took them
        self.mirror: CoverageCore | None = None

    def _mirror_for(
        self, n_robots: int, faulty: bool, sensing_radius: int | None = None, shared_map: bool = True
    ) -> tuple[CoverageCore, ReplayedFaults | None]:
        """The core that replays the env's episode with this policy's observation settings (and
        the env's sensing: its radius and sharing), and with ``faulty`` the record of the env's
        slips and breakdowns it replays."""
        trained = self.observation["sensing_radius"]
        if (trained is None) != (sensing_radius is None):
            raise ValueError(
                f"{self.name}: trained on {'known maps' if trained is None else 'sensed maps'} "
                f"(sensing_radius={trained}) but the env "
                + ("knows the map: play it with --sensing-radius R or sensed-R: maps" if sensing_radius is None
                   else f"senses the map (sensing_radius={sensing_radius}): play a model trained on sensed maps")
            )  # fmt: skip
        key = (n_robots, faulty, sensing_radius, shared_map)
        if key not in self._mirrors:
            settings = {**self.observation, "sensing_radius": sensing_radius}
            config = EnvConfig(
                n_robots=n_robots, max_cycles=_MIRROR_MAX_CYCLES, shared_map=shared_map, **settings
            )
            core = CoverageCore(config)
            replay = core.replay_faults() if faulty else None
            if (core.n_channels, core.window, core.window) != self.obs_shape:
                raise ValueError(
                    f"{self.name}: its observation settings {self.observation} give observations of shape "
                    f"{(core.n_channels, core.window, core.window)}, but the actor takes {self.obs_shape}"
                )
            self._mirrors[key] = (core, replay)
        return self._mirrors[key]

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Start mirroring ``env``'s episode (same map and starts) and reset the deadlock breaking."""
        view = EnvView(env)
        env_config = getattr(view.env, "config", None)
        faulty = bool(getattr(env_config, "faults", False))
        sensing = getattr(env_config, "sensing_radius", None), bool(getattr(env_config, "shared_map", True))
        self.mirror, self._replay = self._mirror_for(view.n_robots, faulty, *sensing)
        self._pending = None
        if self._replay is not None:  # a robot broken from the start
            self._replay.record(view.env.core.slipped, view.env.core.broken)
        self.mirror.reset(view.grid_map, view.starts)
        # The env's own observations are never used, so SB3Policy's check of their shape is moot.
        base = view.env
        own_shape = self.obs_shape
        if view.agents:
            self.obs_shape = tuple(base.observation_space(base.possible_agents[0]).shape)
        try:
            super().reset(env, seed)
        finally:
            self.obs_shape = own_shape

    def probabilities(self, observations: np.ndarray, masks: np.ndarray | None) -> np.ndarray:
        """``(n, 5)`` masked action probabilities for a ``(n, C, H, W)`` batch."""
        obs = torch.as_tensor(np.asarray(observations, dtype=np.float32))
        mask_tensor = None if masks is None else torch.as_tensor(np.asarray(masks, dtype=bool))
        with torch.no_grad():
            probs = torch.softmax(self.actor(obs, mask_tensor) / self.temperature, dim=1)
        return np.asarray(probs.numpy(), dtype=np.float64)

    def act(self, observations: Any, infos: Any) -> Any:
        """Actions for every robot from the mirrored observations, in the env's format."""
        view, mirror = self.view, self.mirror
        if view is None or mirror is None:
            raise RuntimeError(f"{self.name}.act called before reset(env)")
        if self._pending is not None:  # the env has stepped: replay its step (with its faults)
            if self._replay is not None:
                self._replay.record(view.env.core.slipped, view.env.core.broken)
            mirror.step(self._pending)
            self._pending = None
        if not np.array_equal(mirror.positions, view.positions):
            raise RuntimeError(
                f"{self.name}: the env's robots are not where this policy's actions put them; "
                "was the env stepped with other actions, or reset without policy.reset(env)?"
            )
        actions = self._actions_for(view, mirror.observations(), mirror.action_masks().astype(bool))
        self._pending = actions
        return view.format(actions)


def load_policy(path: str | Path, kind: str = "mappo") -> MAPPOPolicy:
    """A MAPPO model zip as a :class:`~baselines.policy.Policy` (``make_policy("mappo:PATH")``)."""
    if kind != "mappo":
        raise ValueError(f"{path}: MAPPO models load as kind 'mappo', not {kind!r}")
    meta, actor, _ = read_model(path)
    acting = meta["acting"]
    return MAPPOPolicy(
        actor,
        meta["observation"],
        name=f"{kind}:{path}",
        deterministic=acting["deterministic"],
        temperature=acting["temperature"],
        collision_free=acting["collision_free"],
    )


class EnvObservationStudent(MAPPOPolicy):
    """A DAgger round's student: the actor on the env's own observations, which the DAgger
    episodes (:func:`train.dagger.collect_mixture`, :mod:`train.background_episodes`) build with
    the run's observation settings (a :class:`MAPPOPolicy` would build the same ones again in its
    mirror core); the same actions otherwise."""

    def reset(self, env: Any, seed: int | None = None) -> None:
        config = getattr(EnvView(env).env, "config", None)
        settings = None if config is None else observation_settings(config)
        if settings is None or not same_observations(settings, self.observation):
            raise ValueError(f"{self.name}: the env's observation settings {settings} are not the student's")
        SB3Policy.reset(self, env, seed)

    def act(self, observations: Any, infos: Any) -> Any:
        view = self.view
        if view is None or view.agents is None:
            raise RuntimeError(f"{self.name}.act called before reset(env) on a PettingZoo env")
        batch = np.stack([observations[agent] for agent in view.agents])
        masks = np.stack([np.asarray(infos[agent]["action_mask"], dtype=bool) for agent in view.agents])
        return view.format(self._actions_for(view, batch, masks))
