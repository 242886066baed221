"""The actor of an RLlib PPO module as plain torch: a saved RLlib policy that loads and flies without Ray.

RLlib's ``DefaultPPOTorchRLModule`` (new API stack, an MLP on a flat observation) computes its action
distribution's inputs as ``pi(encoder(obs))``: the actor encoder, ``Linear`` layers each followed by the
hidden activation (``fcnet_hiddens``, ``fcnet_activation``), then the policy head, ``Linear`` layers
with ``head_fcnet_activation`` between them and none after the last. The last layer gives the mean and
the log standard deviation of a diagonal Gaussian, one of each per action dimension (with
``free_log_std`` the log std is a separate parameter). The deterministic action is the mean, as in
RLlib's ``to_deterministic()``; a sampled action draws from the Gaussian with the log std clipped at
``log_std_clip_param``.

:class:`ActorNet` rebuilds exactly that from a module record (:func:`.rllib_backend.validate_module_record`)
and the module's state dict read with ``weights_only``: the layer names of the state dict are
checked against what the record describes, so a module of another shape is refused
(``RecordError``), never guessed at. Layer normalisation is not rebuilt: such a module needs Ray's
own loader. A test holds the two to the same actions.
"""

from __future__ import annotations

import re
from typing import Any, Optional

import numpy as np

from radar_avoid_gym.jsonio import RecordError

#: torch activations by RLlib's names (``get_activation_fn`` for torch)
_ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "swish": "SiLU", "silu": "SiLU", "linear": None}
#: the encoder's layer prefix in the state dict: its own actor encoder, or the one shared with the value function
_ENCODERS = ("encoder.actor_encoder.net.mlp", "encoder.encoder.net.mlp")
_HEAD = "pi.net.mlp"


def _linear_layers(sd: dict, prefix: str, what: str) -> list[tuple[Any, Any]]:
    """The (weight, bias) pairs of the ``Linear`` layers under ``prefix``, in order."""
    found: dict[int, dict[str, Any]] = {}
    pat = re.compile(re.escape(prefix) + r"\.(\d+)\.(weight|bias)$")
    for k, v in sd.items():
        m = pat.match(k)
        if m:
            found.setdefault(int(m.group(1)), {})[m.group(2)] = v
    layers = []
    for i in sorted(found):
        wb = found[i]
        if set(wb) != {"weight", "bias"} or wb["weight"].ndim != 2 or wb["bias"].ndim != 1:
            raise RecordError(f"{what}: {prefix}.{i} is not a Linear layer (a layer norm needs Ray's loader)")
        layers.append((wb["weight"], wb["bias"]))
    return layers


class ActorNet:
    """The deterministic and sampled actions of an RLlib PPO module's actor, in torch, without Ray.

    :param record: the validated module record (``observation_space``, ``action_space``, ``model_config``).
    :param state_dict: the module's state dict (tensors), checked here against the record.
    :param what: names the module in errors.
    :raises RecordError: a state dict of other layers or shapes than the record describes.
    """

    def __init__(self, record: dict, state_dict: dict, what: str = "RLlib module") -> None:
        import torch

        self.observation_space = record["observation_space"]
        self.action_space = record["action_space"]
        mc = record["model_config"]
        n_in, n_act = int(self.observation_space.shape[0]), int(self.action_space.shape[0])
        if mc.get("fcnet_use_layernorm") or mc.get("head_fcnet_use_layernorm"):
            raise RecordError(f"{what}: a module with layer normalisation loads only with Ray's loader")
        self.free_log_std = bool(mc.get("free_log_std", False))
        self.log_std_clip = float(mc.get("log_std_clip_param", 20.0))
        prefix = next((p for p in _ENCODERS if f"{p}.0.weight" in state_dict), None)
        if prefix is None:
            raise RecordError(f"{what}: no actor encoder ({' or '.join(p + '.0' for p in _ENCODERS)}) in the state")
        enc = _linear_layers(state_dict, prefix, what)
        head = _linear_layers(state_dict, _HEAD, what)
        hiddens = [int(w.shape[0]) for w, _ in enc]
        if hiddens != list(mc.get("fcnet_hiddens", [256, 256])):
            raise RecordError(f"{what}: the encoder has layers {hiddens}, the record says {mc.get('fcnet_hiddens')}")
        head_hiddens = [int(w.shape[0]) for w, _ in head[:-1]]
        if not head or head_hiddens != list(mc.get("head_fcnet_hiddens", [])):
            raise RecordError(
                f"{what}: the policy head has hidden layers {head_hiddens}, the record says "
                f"{mc.get('head_fcnet_hiddens', [])}"
            )
        n_out = n_act if self.free_log_std else 2 * n_act
        prev = n_in
        for i, (w, b) in enumerate(enc + head):
            want_out = int(w.shape[0]) if i < len(enc) + len(head) - 1 else n_out
            if tuple(w.shape) != (want_out, prev) or tuple(b.shape) != (want_out,):
                raise RecordError(f"{what}: layer {i} has shape {list(w.shape)}, expected [{want_out}, {prev}]")
            if not (torch.isfinite(w).all() and torch.isfinite(b).all()):
                raise RecordError(f"{what}: layer {i} holds non-finite weights")
            prev = want_out
        self.log_std: Optional[Any] = None
        if self.free_log_std:
            ls = state_dict.get("pi.log_std")
            if ls is None or tuple(ls.shape) != (n_act,):
                raise RecordError(f"{what}: free_log_std without a log std of shape [{n_act}]")
            self.log_std = ls.float()
        layer = re.compile(rf"({re.escape(prefix)}|{re.escape(_HEAD)})\.\d+\.(weight|bias)$")
        known = {"pi.log_std_clip_param_const", "pi.log_std"}
        critic = ("vf.", "encoder.critic_encoder.")
        extra = sorted(k for k in state_dict if not (k in known or layer.match(k) or k.startswith(critic)))
        if extra:
            raise RecordError(f"{what}: the state holds layers this actor does not use: {', '.join(extra[:5])}")

        def act_fn(name: str) -> Any:
            cls = _ACTIVATIONS[name]
            return None if cls is None else getattr(torch.nn, cls)()

        self._enc = [(w.float(), b.float()) for w, b in enc]
        self._head = [(w.float(), b.float()) for w, b in head]
        self._enc_act = act_fn(mc.get("fcnet_activation", "tanh"))
        self._head_act = act_fn(mc.get("head_fcnet_activation", "relu"))
        self.n_act = n_act

    def state_dict(self) -> dict:
        """The actor's weights by layer (``encoder.<i>``, ``pi.<i>``), as tensors."""
        out = {}
        for name, layers in (("encoder", self._enc), ("pi", self._head)):
            for i, (w, b) in enumerate(layers):
                out[f"{name}.{i}.weight"], out[f"{name}.{i}.bias"] = w, b
        if self.log_std is not None:
            out["pi.log_std"] = self.log_std
        return out

    def logits(self, x: Any) -> Any:
        """The action distribution's inputs for a float32 (N, obs) tensor: means, then log stds."""
        import torch

        with torch.no_grad():
            for w, b in self._enc:
                x = torch.nn.functional.linear(x, w, b)
                if self._enc_act is not None:
                    x = self._enc_act(x)
            for i, (w, b) in enumerate(self._head):
                x = torch.nn.functional.linear(x, w, b)
                if i < len(self._head) - 1 and self._head_act is not None:
                    x = self._head_act(x)
            if self.free_log_std:
                x = torch.cat([x, self.log_std.expand_as(x)], dim=-1)  # type: ignore[union-attr]
        return x

    def act(self, x: Any, deterministic: bool = True) -> np.ndarray:
        """Actions (N, act) in the module's [-1, 1] units: the Gaussian's mean, or a sample of it."""
        import torch

        out = self.logits(x)
        mean, log_std = out[..., : self.n_act], out[..., self.n_act :]
        if deterministic:
            return mean.numpy().astype(np.float32)
        log_std = torch.clamp(log_std, -self.log_std_clip, self.log_std_clip)
        return (mean + torch.exp(log_std) * torch.randn_like(mean)).numpy().astype(np.float32)
