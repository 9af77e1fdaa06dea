"""Centralized training, decentralized execution (MAPPO-style) as a small SB3 extension.

The ``mappo`` learner trains the ``shared`` learner's actor (one policy for both robots, each slot
seeing only its robot's padded, id-tagged local observation) with a critic that also sees the env's
``state()``. Its vector env (:class:`~cable_comanip_env.learning.shared.SharedPolicyVecEnv` or
:class:`~cable_comanip_env.learning.batched_vec_env.BatchedSharedVecEnv` with ``with_state=True``)
hands every slot ``concat(actor observation, state)``; :class:`CentralizedCriticPolicy` is an SB3
``ActorCriticPolicy`` whose actor network reads only the first ``actor_dim`` features and whose value
network reads them all. PPO itself is unchanged (the advantages come from the centralized value; the
policy gradient flows only through the actor's inputs), and so are ``VecNormalize`` (per-feature
statistics), the data-only run format and ``compare``.

Why the state helps in training only: the value of a robot's situation depends on the load and the
partner, which its own observation does not contain; a value function of the local observation
alone must average over them (a noisy baseline for the advantages). At execution the value head is
not used, so the actions depend on the robot's own observation only
(:class:`~cable_comanip_env.learning.policies.LearnedPolicy` feeds NaN in place of the state: an
actor that read it would act NaN).

Why not BenchMARL/TorchRL, RLlib or AgileRL: each brings its own training loop, env wrappers and
checkpoint format, so none of the package's pipeline (the batched vec env, the reward wrappers'
SB3 path, ``VecNormalize``, periodic validation, the data-only ``policy.pt`` + JSON run format,
``compare``) would carry over, and the comparison with the SB3 ``shared`` learner would change the
algorithm's implementation along with the critic. The extension is one policy class (this module)
and a flag on the shared learner's vector envs.
"""

from __future__ import annotations

from typing import Any, Dict, List, Tuple, Type, Union

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor, MlpExtractor
from torch import nn


class SplitMlpExtractor(nn.Module):
    """SB3's ``MlpExtractor`` with the actor on the first `actor_dim` features only.

    The two networks are those ``MlpExtractor(actor_dim, ...)`` and ``MlpExtractor(feature_dim, ...)``
    build (same ``net_arch`` semantics, same parameter names ``policy_net.*`` / ``value_net.*``).

    Args:
        feature_dim: the features (the flattened observation: actor part, then state).
        actor_dim: how many leading features the actor sees (1..feature_dim).
        net_arch: as ``MlpExtractor``'s (a list: both networks; a dict with ``pi``/``vf``).
        activation_fn: the hidden layers' activation.
        device: torch device.

    Raises:
        ValueError: `actor_dim` out of range.
    """

    def __init__(self, feature_dim: int, actor_dim: int, net_arch: Union[List[int], Dict[str, List[int]]],
                 activation_fn: Type[nn.Module], device: Union[th.device, str] = "auto"):
        super().__init__()
        if not isinstance(actor_dim, int) or isinstance(actor_dim, bool) or not 1 <= actor_dim <= feature_dim:
            raise ValueError(f"actor_dim={actor_dim!r} must be an integer in 1..{feature_dim} (the features)")
        self.actor_dim = actor_dim
        actor = MlpExtractor(actor_dim, net_arch, activation_fn, device)
        critic = MlpExtractor(feature_dim, net_arch, activation_fn, device)
        self.policy_net = actor.policy_net
        self.value_net = critic.value_net
        self.latent_dim_pi = actor.latent_dim_pi
        self.latent_dim_vf = critic.latent_dim_vf

    def forward(self, features: th.Tensor) -> Tuple[th.Tensor, th.Tensor]:
        """``(latent_pi, latent_vf)``."""
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        """The actor's latent from the local (leading) features only."""
        return self.policy_net(features[..., :self.actor_dim])

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        """The critic's latent from every feature (local observation and state)."""
        return self.value_net(features)


class CentralizedCriticPolicy(ActorCriticPolicy):
    """An ``ActorCriticPolicy`` whose actor sees the first `actor_dim` observation entries and whose
    critic sees all of them (:class:`SplitMlpExtractor`).

    Args:
        observation_space: ``Box`` of ``actor_dim + state_dim`` (1-D).
        action_space, lr_schedule: as ``ActorCriticPolicy``'s.
        actor_dim: the actor's leading observation entries (the shared learner's 20).
        **kwargs: ``ActorCriticPolicy``'s (``net_arch``, ``activation_fn``, ``log_std_init``, ...).
            The features extractor is flattening (the default); a learned one would mix the state
            into the actor's input, so others are refused.

    Raises:
        ValueError: a non-1-D observation space, `actor_dim` out of range, another features extractor.
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space, lr_schedule: Any,
                 actor_dim: int = 0, **kwargs: Any):
        if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
            raise ValueError(f"the centralized-critic policy takes a 1-D Box observation, got {observation_space}")
        if kwargs.get("features_extractor_class", FlattenExtractor) is not FlattenExtractor:
            raise ValueError("the centralized-critic policy flattens its observation (FlattenExtractor): a learned "
                             "features extractor would feed the state to the actor")
        size = int(observation_space.shape[0])
        if not isinstance(actor_dim, int) or isinstance(actor_dim, bool) or not 1 <= actor_dim <= size:
            raise ValueError(f"actor_dim={actor_dim!r} must be an integer in 1..{size} (the observation's entries)")
        self.actor_dim = actor_dim
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build_mlp_extractor(self) -> None:
        # SB3 annotates mlp_extractor as its MlpExtractor; this one has the same interface (forward,
        # forward_actor, forward_critic, latent_dim_pi/vf). Typed Any so that mypy agrees with and
        # without SB3's annotations (versions differ), rather than a version-dependent ignore.
        extractor: Any = SplitMlpExtractor(self.features_dim, self.actor_dim, self.net_arch, self.activation_fn,
                                           self.device)
        self.mlp_extractor = extractor

    def _get_constructor_parameters(self) -> Dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["actor_dim"] = self.actor_dim
        return data
