"""Single-file PPO for the eLSD, in CleanRL's style (``ppo_continuous_action.py``).

Plain torch, no stable-baselines3: an ``Agent`` with an actor mean, a state-independent
log std and a critic, generalised advantage estimation, the clipped surrogate objective
and clipped value loss, on the package's native vector env::

    envs = gym.make_vec("LSDiffCorner-v0", num_envs=16, vectorization_mode="vector_entry_point")

That env autoresets ``NEXT_STEP``: the step after a lane's episode ended returns the first
observation of the next episode with reward 0 and ignores the action. So the observation
a lane returns on its done step is its episode's last, the next step's value estimate
V(last observation) bootstraps a truncated (timed-out) episode, and the reset step
itself is no transition: it is masked out of the advantages and of the loss.

Observations are normalised by running statistics (mean, variance, clipped to +-10, as
CleanRL's ``NormalizeObservation`` wrapper) and rewards scaled by the running std of the
discounted return (``NormalizeReward``). ``--export policy.pt`` (TorchScript) or
``--export policy.onnx`` writes the deterministic policy with the final observation
statistics built in: it takes the raw float32 observation batch ``(n, n_obs)`` and returns
the action ``(n, 1)`` clamped to [-1, 1], which :func:`agents.loaders.load_torchscript` and
:func:`agents.loaders.load_onnx` play directly::

    python examples/cleanrl_ppo.py --total-timesteps 200000 --export policy.onnx
    python -c "from agents.loaders import load_onnx; from agents.bench.rollout import \\
        run_episodes; print(run_episodes([load_onnx('policy.onnx')], 'LSDiffCorner-v0', [0]))"
"""

from __future__ import annotations

import argparse
import copy
import random
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, NoReturn

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.optim as optim
import tyro
from gymnasium.vector import AutoresetMode
from torch.distributions.normal import Normal

import lsdiff_env  # noqa: F401 - registers the LSDiff ids
from agents.export import export_path, export_policy


@dataclass
class Args:
    """The experiment's settings, CleanRL's ``Args``: tyro makes each field a flag
    (``num_envs`` is ``--num-envs``; a boolean is ``--anneal-lr`` / ``--no-anneal-lr``),
    the docstring under a field its help."""

    exp_name: str = Path(__file__).stem
    """the name of this experiment (printed)"""
    seed: int = 1
    """seed of the experiment"""
    torch_deterministic: bool = True
    """torch.backends.cudnn.deterministic"""
    cuda: bool = False
    """train on CUDA if available"""
    torch_threads: int = 1
    """torch threads (a 64-unit MLP gains nothing from more)"""

    # algorithm
    env_id: str = "LSDiffCorner-v0"
    """a registered LSDiff id"""
    total_timesteps: int = 1_000_000
    """total env steps (all lanes) of the experiment"""
    learning_rate: float = 3e-4
    """the learning rate of the optimizer"""
    num_envs: int = 16
    """lanes of the native vector env"""
    num_steps: int = 128
    """steps per lane per policy rollout"""
    anneal_lr: bool = True
    """anneal the learning rate linearly to 0"""
    gamma: float = 0.99
    """the discount factor"""
    gae_lambda: float = 0.95
    """the lambda of generalised advantage estimation"""
    num_minibatches: int = 32
    """minibatches per epoch"""
    update_epochs: int = 10
    """epochs of updates per rollout"""
    norm_adv: bool = True
    """normalise advantages per minibatch"""
    clip_coef: float = 0.2
    """the surrogate clipping coefficient"""
    clip_vloss: bool = True
    """clip the value loss"""
    ent_coef: float = 0.0
    """entropy coefficient"""
    vf_coef: float = 0.5
    """value function coefficient"""
    max_grad_norm: float = 0.5
    """the maximum norm for gradient clipping"""
    target_kl: float | None = None
    """stop an update's epochs early above this approximate KL"""
    norm_reward: bool = True
    """scale rewards by the running std of the discounted return"""
    obs_clip: float = 10.0
    """clip normalised observations to +-this"""
    log_every: int = 5
    """print a progress line every this many updates"""
    export: Annotated[list[Path], tyro.conf.UseAppendAction] = field(default_factory=list)
    """write the deterministic policy (raw observations in, action out) to PATH: .pt for
    TorchScript, .onnx for ONNX; repeat it for both"""

    # filled in at runtime
    batch_size: tyro.conf.Suppress[int] = 0
    """env steps per update (num_envs x num_steps)"""
    minibatch_size: tyro.conf.Suppress[int] = 0
    """env steps per minibatch"""
    num_updates: tyro.conf.Suppress[int] = 0
    """policy updates of the experiment"""


#: the settings that must be at least 1
_POSITIVE = ("num_envs", "num_steps", "num_minibatches", "update_epochs", "log_every",
             "torch_threads", "total_timesteps")


def _refuse(message: str) -> NoReturn:
    """Stop as a bad flag does: the message on stderr, exit status 2."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def parse_args(argv: list[str] | None = None) -> Args:
    """:class:`Args` from the command line (``argv``; None: ``sys.argv[1:]``), by tyro as
    CleanRL does, then checked: the export suffixes and the settings of at least 1."""
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    for path in args.export:
        try:
            export_path(str(path))
        except argparse.ArgumentTypeError as exc:
            _refuse(str(exc))
    for name in _POSITIVE:
        if getattr(args, name) < 1:
            _refuse(f"--{name.replace('_', '-')} must be >= 1")
    args.batch_size = int(args.num_envs * args.num_steps)
    args.minibatch_size = max(1, int(args.batch_size // args.num_minibatches))
    args.num_updates = max(1, -(-args.total_timesteps // args.batch_size))
    return args


class RunningMeanStd:
    """Running mean and variance of a stream of batches (Chan et al.'s parallel update)."""

    def __init__(self, shape: tuple[int, ...] = (), epsilon: float = 1e-4) -> None:
        self.mean = np.zeros(shape, dtype=np.float64)
        self.var = np.ones(shape, dtype=np.float64)
        self.count = epsilon

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64)
        if x.shape[0] == 0:
            return
        batch_mean, batch_var, batch_count = x.mean(axis=0), x.var(axis=0), x.shape[0]
        delta = batch_mean - self.mean
        total = self.count + batch_count
        self.mean = self.mean + delta * batch_count / total
        m2 = self.var * self.count + batch_var * batch_count
        self.var = (m2 + delta**2 * self.count * batch_count / total) / total
        self.count = total


def layer_init(layer: nn.Linear, std: float = np.sqrt(2), bias_const: float = 0.0) -> nn.Linear:
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


class Agent(nn.Module):
    def __init__(self, n_obs: int, n_act: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(
            layer_init(nn.Linear(n_obs, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, 1), std=1.0),
        )
        self.actor_mean = nn.Sequential(
            layer_init(nn.Linear(n_obs, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, n_act), std=0.01),
        )
        self.actor_logstd = nn.Parameter(torch.zeros(1, n_act))

    def get_value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def get_action_and_value(self, x: torch.Tensor, action: torch.Tensor | None = None
                             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        action_mean = self.actor_mean(x)
        action_logstd = self.actor_logstd.expand_as(action_mean)
        action_std = torch.exp(action_logstd)
        probs = Normal(action_mean, action_std)
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action).sum(1), probs.entropy().sum(1), self.critic(x)


class ExportedPolicy(nn.Module):
    """The deterministic policy on raw observations: normalise (frozen statistics), actor
    mean, clamp to [-1, 1]. Input float32 ``(n, n_obs)``, output ``(n, 1)``."""

    def __init__(self, actor_mean: nn.Module, obs_mean: np.ndarray, obs_var: np.ndarray,
                 obs_clip: float, epsilon: float = 1e-8) -> None:
        super().__init__()
        self.actor_mean = copy.deepcopy(actor_mean).cpu().eval()
        self.register_buffer("obs_mean", torch.as_tensor(obs_mean, dtype=torch.float32))
        self.register_buffer("obs_std", torch.as_tensor(np.sqrt(obs_var + epsilon),
                                                        dtype=torch.float32))
        self.obs_clip = float(obs_clip)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = torch.clamp((obs - self.obs_mean) / self.obs_std, -self.obs_clip, self.obs_clip)
        return torch.clamp(self.actor_mean(x), -1.0, 1.0)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    print(f"{args.exp_name}: {args.env_id}, {args.num_envs} lanes x {args.num_steps} steps, "
          f"{args.num_updates} updates ({args.num_updates * args.batch_size} steps)",
          flush=True)

    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    torch.set_num_threads(args.torch_threads)
    device = torch.device("cuda" if torch.cuda.is_available() and args.cuda else "cpu")

    envs = gym.make_vec(args.env_id, num_envs=args.num_envs,
                        vectorization_mode="vector_entry_point")
    if envs.metadata.get("autoreset_mode") != AutoresetMode.NEXT_STEP:
        raise RuntimeError(f"{args.env_id}'s vector env autoresets "
                           f"{envs.metadata.get('autoreset_mode')}: this script expects "
                           f"NEXT_STEP")
    assert isinstance(envs.single_action_space, gym.spaces.Box), "continuous actions only"
    n_obs = int(np.prod(envs.single_observation_space.shape))
    n_act = int(np.prod(envs.single_action_space.shape))
    low, high = envs.single_action_space.low, envs.single_action_space.high
    N, T = args.num_envs, args.num_steps

    agent = Agent(n_obs, n_act).to(device)
    optimizer = optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    obs_rms, ret_rms = RunningMeanStd((n_obs,)), RunningMeanStd(())

    def normalize(raw: np.ndarray) -> torch.Tensor:
        x = (raw - obs_rms.mean) / np.sqrt(obs_rms.var + 1e-8)
        x = np.clip(x, -args.obs_clip, args.obs_clip)
        return torch.as_tensor(x, dtype=torch.float32, device=device)

    # rollout storage; valid: the step was a transition (not a NEXT_STEP reset step)
    obs = torch.zeros((T, N, n_obs), device=device)
    actions = torch.zeros((T, N, n_act), device=device)
    logprobs = torch.zeros((T, N), device=device)
    rewards = torch.zeros((T, N), device=device)
    terms = torch.zeros((T, N), device=device)
    dones = torch.zeros((T, N), device=device)
    values = torch.zeros((T, N), device=device)
    valid = torch.zeros((T, N), dtype=torch.bool, device=device)

    global_step = 0
    start_time = time.time()
    raw_obs, _ = envs.reset(seed=args.seed)
    obs_rms.update(raw_obs)
    next_obs = normalize(raw_obs)
    autoreset = np.zeros(N, dtype=bool)  # lanes whose next step resets them
    ep_return, disc_return = np.zeros(N), np.zeros(N)
    finished: deque[float] = deque(maxlen=20)
    n_episodes = 0

    for update in range(1, args.num_updates + 1):
        if args.anneal_lr:
            frac = 1.0 - (update - 1.0) / args.num_updates
            optimizer.param_groups[0]["lr"] = frac * args.learning_rate

        for step in range(T):
            global_step += N
            obs[step] = next_obs
            live = ~autoreset
            valid[step] = torch.as_tensor(live, device=device)
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs)
                values[step] = value.flatten()
            actions[step] = action
            logprobs[step] = logprob

            raw_obs, reward, term, trunc, _ = envs.step(
                np.clip(action.cpu().numpy(), low, high).astype(np.float32))
            done = term | trunc  # all False on the reset lanes
            ep_return[live] += reward[live]
            if args.norm_reward:
                disc_return = disc_return * args.gamma + reward
                ret_rms.update(disc_return[live])
                scaled = np.clip(reward / np.sqrt(ret_rms.var + 1e-8), -10.0, 10.0)
            else:
                scaled = reward
            for i in np.flatnonzero(done):
                finished.append(float(ep_return[i]))
                n_episodes += 1
            ep_return[done] = 0.0
            disc_return[done] = 0.0
            rewards[step] = torch.as_tensor(scaled, dtype=torch.float32, device=device)
            terms[step] = torch.as_tensor(term, dtype=torch.float32, device=device)
            dones[step] = torch.as_tensor(done, dtype=torch.float32, device=device)
            obs_rms.update(raw_obs)
            next_obs = normalize(raw_obs)  # on a done lane: its episode's last observation
            autoreset = done

        # GAE. values[t + 1] of a lane done at t is V(its last observation), computed on the
        # reset step: it bootstraps a truncation, (1 - term) drops it after a termination.
        with torch.no_grad():
            next_value = agent.get_value(next_obs).reshape(1, -1)
            advantages = torch.zeros_like(rewards)
            lastgaelam = torch.zeros(N, device=device)
            for t in reversed(range(T)):
                nextvalues = next_value[0] if t == T - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * nextvalues * (1.0 - terms[t]) - values[t]
                lastgaelam = delta + args.gamma * args.gae_lambda * (1.0 - dones[t]) * lastgaelam
                lastgaelam = lastgaelam * valid[t]  # a reset step is no transition
                advantages[t] = lastgaelam
            returns = advantages + values

        # flatten the batch, keeping the real transitions only
        keep = valid.reshape(-1)
        b_obs = obs.reshape((-1, n_obs))[keep]
        b_logprobs = logprobs.reshape(-1)[keep]
        b_actions = actions.reshape((-1, n_act))[keep]
        b_advantages = advantages.reshape(-1)[keep]
        b_returns = returns.reshape(-1)[keep]
        b_values = values.reshape(-1)[keep]
        n_batch = b_obs.shape[0]

        clipfracs = []
        approx_kl = torch.zeros(())
        for _epoch in range(args.update_epochs):
            b_inds = np.random.permutation(n_batch)
            for start in range(0, n_batch, args.minibatch_size):
                mb_inds = b_inds[start:start + args.minibatch_size]
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(
                    b_obs[mb_inds], b_actions[mb_inds])
                logratio = newlogprob - b_logprobs[mb_inds]
                ratio = logratio.exp()

                with torch.no_grad():
                    # calculate approx_kl http://joschu.net/blog/kl-approx.html
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs += [((ratio - 1.0).abs() > args.clip_coef).float().mean().item()]

                mb_advantages = b_advantages[mb_inds]
                if args.norm_adv and len(mb_inds) > 1:
                    mb_advantages = ((mb_advantages - mb_advantages.mean())
                                     / (mb_advantages.std() + 1e-8))

                # policy loss
                pg_loss1 = -mb_advantages * ratio
                pg_loss2 = -mb_advantages * torch.clamp(ratio, 1 - args.clip_coef,
                                                        1 + args.clip_coef)
                pg_loss = torch.max(pg_loss1, pg_loss2).mean()

                # value loss
                newvalue = newvalue.view(-1)
                if args.clip_vloss:
                    v_loss_unclipped = (newvalue - b_returns[mb_inds]) ** 2
                    v_clipped = b_values[mb_inds] + torch.clamp(
                        newvalue - b_values[mb_inds], -args.clip_coef, args.clip_coef)
                    v_loss_clipped = (v_clipped - b_returns[mb_inds]) ** 2
                    v_loss = 0.5 * torch.max(v_loss_unclipped, v_loss_clipped).mean()
                else:
                    v_loss = 0.5 * ((newvalue - b_returns[mb_inds]) ** 2).mean()

                entropy_loss = entropy.mean()
                loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef

                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()

            if args.target_kl is not None and approx_kl > args.target_kl:
                break

        if update % args.log_every == 0 or update in (1, args.num_updates):
            sps = global_step / max(time.time() - start_time, 1e-9)
            mean_return = (f"{np.mean(finished):.3f} (last {len(finished)} of {n_episodes} "
                           f"episodes)" if finished else "n/a (no episode finished yet)")
            print(f"update {update}/{args.num_updates}  steps {global_step}  "
                  f"{sps:.0f} steps/s  mean episode return {mean_return}  "
                  f"approx_kl {approx_kl.item():.4f}  "
                  f"clipfrac {np.mean(clipfracs) if clipfracs else 0.0:.3f}", flush=True)

    envs.close()
    elapsed = time.time() - start_time
    print(f"done: {global_step} steps in {elapsed:.1f} s, {global_step / elapsed:.0f} steps/s",
          flush=True)
    policy = ExportedPolicy(agent.actor_mean, obs_rms.mean, obs_rms.var, args.obs_clip)
    for path in args.export:
        export_policy(policy, path, n_obs)
        print(f"exported the deterministic policy to {path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
