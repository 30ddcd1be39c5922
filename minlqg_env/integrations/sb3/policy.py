"""A trained stable-baselines3 model behind the baselines' ``predict`` protocol.

``SB3Policy.load(path)`` reads a run directory written by ``train.py``::

    runs/<name>/model.zip         the SB3 model (PPO, SAC, TD3, ...)
    runs/<name>/config.json       algorithm, game, action bound, fixed observation scaling
    runs/<name>/vecnormalize.pkl  SB3 VecNormalize statistics (optional)

``path`` may be the directory or the ``model.zip`` inside it (``config.json`` and
``vecnormalize.pkl`` are then read next to it). The policy takes observations in the
*environment's* raw layout and returns actions in the environment's units, like every baseline:
it applies the run's fixed observation scaling (:class:`minlqg_env.wrappers.ObservationScaling`),
VecNormalize's observation normalisation if the run used it (``train.py`` does not: it
normalises rewards only), and maps SB3's actions in [-1, 1] to ``u = a * action_bound``.

:meth:`SB3Policy.load` checks the run before trusting it: ``config.json`` must be a JSON object
with a known ``algo``, a valid game and observation scaling and a positive ``action_bound``; the
model must load (a random-bytes or truncated ``model.zip`` is refused) and its observation and
action shapes must be those of the configured game. Every refusal is one ``ValueError`` (or
``FileNotFoundError``) whose message names the file.

This module imports torch and stable-baselines3 (through :mod:`minlqg_env.integrations.sb3`);
:mod:`minlqg_env` itself never imports them.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from minlqg_env.integrations.policy_base import FrameworkPolicy
from minlqg_env.integrations.sb3.framework import ALGORITHM_CLASSES
from minlqg_env.params import MinLQGParams
from minlqg_env.validation import real_number

if TYPE_CHECKING:
    from minlqg_env.wrappers import ObservationScaling

__all__ = ["SB3Policy", "ALGORITHMS", "MODEL_FILE", "CONFIG_FILE", "VECNORMALIZE_FILE"]

MODEL_FILE = "model.zip"
CONFIG_FILE = "config.json"
VECNORMALIZE_FILE = "vecnormalize.pkl"


ALGORITHMS = tuple(ALGORITHM_CLASSES)
"""Algorithm names accepted in ``config.json`` (``"algo"``)."""


class SB3Policy(FrameworkPolicy):
    """An SB3 model as a population policy: raw observations (N, obs_dim) -> controls (N, m).

    Parameters
    ----------
    model : stable_baselines3 BaseAlgorithm
        Trained on :func:`minlqg_env.integrations.sb3.vec_env` (normalised actions, scaled observations).
    obs_scaling : ObservationScaling
        The fixed observation scaling the model was trained with.
    action_bound : float
        The environment action bound: an SB3 action ``a`` in [-1, 1] is the control ``a * bound``.
    obs_normalizer : VecNormalize, optional
        Statistics whose ``normalize_obs`` is applied after the scaling, when ``norm_obs`` is set.
    params : MinLQGParams, optional
        The game the model was trained on (informational; checked against the observation size).
    name : str
        Label used in tables.
    config : dict, optional
        The run's ``config.json``.
    """

    def __init__(
        self,
        model: Any,
        obs_scaling: ObservationScaling,
        action_bound: float,
        obs_normalizer: Any = None,
        params: MinLQGParams | None = None,
        name: str = "sb3",
        config: dict | None = None,
    ) -> None:
        bound = real_number("action_bound", action_bound, positive=True)
        obs_scaling.require_game(params)
        self.model = model
        self.obs_scaling = obs_scaling
        self.action_bound = bound
        self.obs_normalizer = obs_normalizer
        self.params = params
        self.name = name
        self.config = dict(config or {})
        self.obs_dim = obs_scaling.layout.dim

    # -------------------------------------------------------------------------- loading
    @staticmethod
    def _paths(path: str | Path) -> tuple[Path, Path, Path]:
        p = Path(path)
        if p.is_dir():
            model_path = p / MODEL_FILE
            run_dir = p
        else:
            if not p.exists() and p.suffix != ".zip" and p.with_suffix(".zip").exists():
                p = p.with_suffix(".zip")
            model_path = p
            run_dir = p.parent
        if not model_path.exists():
            raise FileNotFoundError(
                f"no SB3 model at {model_path}: pass a run directory written by train.py "
                f"(holding {MODEL_FILE}, {CONFIG_FILE}) or the path of its {MODEL_FILE}"
            )
        config_path = run_dir / CONFIG_FILE
        if not config_path.exists():
            raise FileNotFoundError(
                f"{config_path} not found: SB3Policy needs the run's {CONFIG_FILE} (algorithm, action "
                "bound, observation scaling) next to the model"
            )
        return model_path, config_path, run_dir / VECNORMALIZE_FILE

    @staticmethod
    def read_config(config_path: str | Path) -> dict[str, Any]:
        """The run's ``config.json`` as a dict, checked: a JSON object with a known ``algo``, a valid
        ``params`` (if present), an observation scaling for that game and a positive ``action_bound``.

        Raises ``ValueError`` naming the file and the problem.
        """
        config_path = Path(config_path)
        try:
            config = json.loads(config_path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(
                f"{config_path} is not valid JSON ({exc}); is it a {CONFIG_FILE} written by train.py?"
            ) from None
        if not isinstance(config, dict):
            raise ValueError(f"{config_path} must hold a JSON object, got {type(config).__name__}")
        algo = str(config.get("algo", "")).lower()
        if algo not in ALGORITHMS:
            raise ValueError(f"{config_path}: unknown algo {config.get('algo')!r}; expected one of {ALGORITHMS}")
        try:
            params = MinLQGParams.from_dict(config["params"]) if "params" in config else None
            scaling = _scaling(config, params)
            bound = float(config["action_bound"])
        except KeyError as exc:
            raise ValueError(f"{config_path} has no {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{config_path}: {exc}") from None
        if not np.isfinite(bound) or bound <= 0:
            raise ValueError(f"{config_path}: action_bound must be a positive finite number, got {bound!r}")
        try:
            scaling.require_game(params)
        except ValueError as exc:
            raise ValueError(f"{config_path}: {exc}") from None
        return config

    @classmethod
    def load(cls, path: str | Path, device: str = "cpu") -> SB3Policy:
        """Load a run directory written by ``train.py``, or the ``model.zip`` inside one.

        Parameters
        ----------
        path : str or Path
            The run directory, or its model zip (``config.json`` and the optional
            ``vecnormalize.pkl`` are read from the same directory).
        device : str
            Torch device for the model (default ``"cpu"``).

        Raises
        ------
        FileNotFoundError
            No model or no ``config.json`` at ``path``.
        ValueError
            A malformed ``config.json`` (see :meth:`read_config`), a ``model.zip`` that is not a
            readable SB3 model of that algorithm, a model whose observation or action shape is not
            the configured game's, or an unreadable ``vecnormalize.pkl``.
        """
        model_path, config_path, vecnorm_path = cls._paths(path)
        config = cls.read_config(config_path)
        algo = str(config["algo"]).lower()
        params = MinLQGParams.from_dict(config["params"]) if "params" in config else None
        scaling = _scaling(config, params)
        # The schedules are only needed to continue training; replacing them on load avoids
        # unpickling closures saved by another Python version.
        custom_objects = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
        try:
            model = ALGORITHM_CLASSES[algo].load(model_path, device=device, custom_objects=custom_objects)
        except Exception as exc:  # noqa: BLE001 - whatever a damaged zip raises, one clear error
            raise ValueError(
                f"{model_path} is not a readable {algo.upper()} model ({type(exc).__name__}: {exc}); "
                "is the file damaged or truncated?"
            ) from None
        _check_shapes(model, scaling, params, model_path, config_path)
        obs_normalizer = None
        if vecnorm_path.exists():
            try:
                with vecnorm_path.open("rb") as fh:
                    obs_normalizer = pickle.load(fh)  # noqa: S301 - a file this project wrote
            except Exception as exc:  # noqa: BLE001
                raise ValueError(f"{vecnorm_path} is not readable ({type(exc).__name__}: {exc})") from None
        return cls.from_model(model, config, obs_normalizer=obs_normalizer, name=config.get("name") or algo)

    @classmethod
    def from_model(
        cls, model: Any, config: dict[str, Any], obs_normalizer: Any = None, name: str | None = None
    ) -> SB3Policy:
        """A policy around an SB3 model in memory (e.g. during training), described by ``config``.

        ``config`` has the keys of a run's ``config.json`` that the policy needs: ``action_bound``
        and ``obs_scaling`` (or ``params``, whose default scaling is then used), optionally
        ``params``, ``algo`` and ``name``. The model is used as it is (not copied): the policy
        follows its training. Raises ``ValueError`` for a config that does not describe the model.
        """
        try:
            params = MinLQGParams.from_dict(config["params"]) if "params" in config else None
            scaling = _scaling(config, params)
            bound = config["action_bound"]
        except KeyError as exc:
            raise ValueError(f"config has no {exc.args[0]!r}") from None
        return cls(
            model,
            obs_scaling=scaling,
            action_bound=bound,
            obs_normalizer=obs_normalizer,
            params=params,
            name=name or config.get("name") or str(config.get("algo", "sb3")),
            config=config,
        )

    # ------------------------------------------------------------------------ predicting
    def scale_observation(self, observation: np.ndarray) -> np.ndarray:
        """What the SB3 model sees for raw observations: the fixed scaling, then VecNormalize."""
        obs = self.obs_scaling.apply(observation)
        vn = self.obs_normalizer
        if vn is not None and getattr(vn, "norm_obs", False):
            obs = np.asarray(vn.normalize_obs(obs), dtype=np.float32)
        return obs

    def model_actions(
        self, obs: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """The SB3 model's actions (N, m) in [-1, 1] for raw observations (N, obs_dim), and its state.

        ``state`` and ``episode_start`` are passed to the model (they matter for recurrent policies only).
        """
        actions, state = self.model.predict(
            self.scale_observation(obs), state=state, episode_start=episode_start, deterministic=deterministic
        )
        return np.asarray(actions, dtype=np.float64).reshape(obs.shape[0], -1), state

    def repr_fields(self) -> list[str]:
        """The algorithm, then the action bound and the observation scales."""
        return [str(self.config.get("algo", type(self.model).__name__)), *self.scaling_fields()]


def _scaling(config: dict[str, Any], params: MinLQGParams | None) -> ObservationScaling:
    """The run's observation scaling: ``obs_scaling``, else the default of its game."""
    from minlqg_env.wrappers import ObservationScaling

    if "obs_scaling" in config:
        if not isinstance(config["obs_scaling"], dict):
            raise ValueError(f"obs_scaling must be an object, got {config['obs_scaling']!r}")
        return ObservationScaling.from_dict(config["obs_scaling"])
    if params is not None:
        return ObservationScaling.from_params(params)
    raise ValueError("it has neither 'obs_scaling' nor 'params'")


def _check_shapes(
    model: Any, scaling: ObservationScaling, params: MinLQGParams | None, model_path: Path, config_path: Path
) -> None:
    """Refuse a model whose observation or action shape is not that of the configured game."""
    obs_shape = tuple(getattr(model.observation_space, "shape", None) or ())
    if obs_shape != (scaling.layout.dim,):
        raise ValueError(
            f"{model_path} takes observations of shape {obs_shape} but {config_path} describes a game with "
            f"observations of shape ({scaling.layout.dim},): the model and the config are not of the same run"
        )
    act_shape = tuple(getattr(model.action_space, "shape", None) or ())
    if params is not None and act_shape != (params.m,):
        raise ValueError(
            f"{model_path} returns actions of shape {act_shape} but {config_path} describes a game with "
            f"actions of shape ({params.m},): the model and the config are not of the same run"
        )
