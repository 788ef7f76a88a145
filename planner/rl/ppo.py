"""Masked PPO for the maze sim, in one file (CleanRL's ``ppo.py`` shape: an ``Args``
dataclass, everything seeded, one function from config to metrics).

Masking: invalid actions' logits are set to :data:`planner.rl.policy.MASKED_LOGIT`, and the
entropy is summed over valid actions only. Truncation (the step limit) is not termination:
the reward of a truncated step gets ``gamma * V(final state)`` added, the value the episode
would still have had, and only then is the step treated as an episode end for GAE (CleanRL's
``done = terminated or truncated`` without this bootstraps a time-out as if it were the
goal). ``torch.set_num_threads(args.threads)``, 1 by default: two threads on a shared 2-core
machine are ~10x slower.

The policy is :class:`planner.rl.policy.MazePolicy` (``architecture="vin"``) or, as the
measured baseline of the seed's design, :class:`planner.rl.policy.MlpPolicy` over the seed's
flat state (``architecture="mlp"``: plain PPO, ``num_minibatches`` shuffled minibatches,
the same masking, entropy and truncation rules; :func:`_train_mlp`). For the VIN a rollout computes each maze's plan
once (the weights are fixed during it) and keeps its no-gradient part; the update reuses
that part and differentiates the last ``grad_iterations`` backups (a target network, in
effect), with minibatches grouped by maze so each plan is computed once per minibatch.

Checkpoints: ``<out>/policy.pt`` (best by evaluation) and ``<out>/last.pt`` state dicts with
their JSON metadata, ``<out>/train_state.pt`` (optimizer state dict and counters, for
``resume``), ``<out>/log.csv``, ``<out>/metrics.json``. All loaded with ``weights_only=True``.
A KeyboardInterrupt (Ctrl-C) saves the weights as they are as ``last.pt`` (with
``train_state.pt``, so ``resume`` goes on) and ``metrics.json`` with ``interrupted: true``,
then raises :class:`TrainingInterrupted`.
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from planner.maze import Maze
from planner.words import plural


@dataclass
class Args:
    """Training configuration (every field has a CLI flag in ``micromouse train``)."""

    out: str = "runs/rl"
    seed: int = 0
    timing: str = "classic"
    profile: str = "pivot"
    maze_set: str = ("braid@16x16*600+partial-braid:0.3@16x16*600+partial-braid:0.7@16x16*600"
                     "+perfect@16x16*200")
    disagree_share: float = 0.7
    eval_set: str = "braid@16x16*40+partial-braid:0.5@16x16*40+perfect@16x16*20"
    eval_seed: int = 1_000_000
    curriculum: bool = True
    timing_spread: float = 0.0
    total_steps: int = 1_000_000
    num_envs: int = 64
    num_steps: int = 64
    max_steps: int = 256
    learning_rate: float = 0.01
    gamma: float = 1.0
    gae_lambda: float = 0.95
    update_epochs: int = 2
    minibatch_mazes: int = 16
    clip_coef: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    architecture: str = "vin"
    hidden: int = 256
    num_minibatches: int = 4
    iterations: int = 64
    grad_iterations: int = 4
    goal_reward: float = 1.0
    time_weight: float = 1.0
    turn_cost: float = 0.0
    progress_weight: float = 0.0
    stall: float = 0.0
    wrong_way: float = 0.0
    eval_every: int = 10
    patience: int = 0
    threads: int = 1
    resume: str = ""
    max_minutes: float = 0.0
    max_updates: int = 0
    tensorboard: bool = True
    reproduce: str = ""


@dataclass
class TrainResult:
    """What :func:`train` returns: the final metrics, the log rows and the best checkpoint."""

    metrics: dict[str, Any]
    history: list[dict[str, Any]] = field(default_factory=list)
    checkpoint: str = ""
    interrupted: bool = False
    last_checkpoint: str = ""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C (KeyboardInterrupt) during :func:`train`, after the run folder was given the
    last checkpoint (the weights when interrupted, for ``resume``) and ``metrics.json`` with
    ``interrupted: true``; ``result`` says where they are."""

    def __init__(self, result: TrainResult) -> None:
        super().__init__("training interrupted")
        self.result = result


@dataclass
class _Progress:
    """What an interrupted run saves, filled in as the run builds it (the counters after
    every finished update)."""

    policy: Any = None
    meta: Any = None
    optimizer: Any = None
    global_step: int = 0
    update: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    checkpoints: "_Checkpoints | None" = None
    files: list[Any] = field(default_factory=list)


def gae(rewards: np.ndarray, values: np.ndarray, dones: np.ndarray, next_value: np.ndarray,
        gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates and returns over a (T, B) rollout. ``dones[t]`` ends the
    episode after step t; a truncated step's reward already carries its bootstrapped value
    (CleanRL's ``terminated or truncated`` bug avoided at the source)."""
    advantages = np.zeros_like(rewards)
    last = np.zeros(rewards.shape[1:])
    steps = len(rewards)
    for t in reversed(range(steps)):
        nv = next_value if t == steps - 1 else values[t + 1]
        nonterminal = 1.0 - dones[t]
        delta = rewards[t] + gamma * nv * nonterminal - values[t]
        last = delta + gamma * lam * nonterminal * last
        advantages[t] = last
    return advantages, advantages + values


def eval_score(summary: dict[str, Any]) -> tuple[float, ...]:
    """How good an evaluation is, compared as a tuple: success first, then the median ratio to
    the fastest route, gap closed, share within 1% and mean time (a missing figure is worst)."""
    return (summary["success_rate"] or 0.0, -(summary["median_ratio_fastest"] or math.inf),
            summary["gap_closed"] or -math.inf, summary["within_1pct"] or 0.0,
            -(summary["mean_time_s"] or math.inf))


@dataclass
class _Checkpoints:
    """A run's checkpoints: the last one (policy and optimizer state, for --resume) after every
    evaluation, the best one by score, and how many evaluations the best has stood."""

    out: Path
    best_score: tuple[float, ...] | None = None
    best_path: str = ""
    evals_since_best: int = 0

    def save(self, score: tuple[float, ...], policy: Any, meta: Any, optimizer: Any,
             global_step: int, update: int) -> None:
        from planner.rl.policy import save_policy

        self.save_last(policy, meta, optimizer, global_step, update)
        if self.best_score is None or score > self.best_score:
            self.best_score, self.evals_since_best = score, 0
            self.best_path = str(save_policy(policy, meta, self.out / "policy.pt"))
        else:
            self.evals_since_best += 1

    def save_last(self, policy: Any, meta: Any, optimizer: Any, global_step: int, update: int) -> str:
        """The last checkpoint (weights and optimizer state, what ``resume`` reads); its path."""
        import torch

        from planner.rl.policy import save_policy

        path = save_policy(policy, meta, self.out / "last.pt")
        torch.save({"optimizer": optimizer.state_dict(), "global_step": global_step, "update": update},
                   self.out / "train_state.pt")
        return str(path)

    def patience_spent(self, patience: int) -> bool:
        """Early stopping: ``patience`` evaluations (0 = never) without a better one."""
        return bool(patience) and self.evals_since_best >= patience


def _finish_run(out: Path, history: list[dict[str, Any]], best_path: str, global_step: int,
                started: float) -> TrainResult:
    """The run's metrics (the last evaluation, the best checkpoint, speed), also in metrics.json."""
    metrics = dict(history[-1]) if history else {}
    last = str(out / "last.pt") if (out / "last.pt").is_file() else ""
    metrics.update(best_checkpoint=best_path, last_checkpoint=last, interrupted=False,
                   steps_per_s=global_step / max(time.monotonic() - started, 1e-9))
    _write_metrics(out, metrics)
    return TrainResult(metrics, history, best_path, last_checkpoint=last)


def _write_metrics(out: Path, metrics: dict[str, Any]) -> None:
    """``metrics.json``, strict JSON: a figure not measured (NaN) is ``null``."""
    finite = {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in metrics.items()}
    (out / "metrics.json").write_text(json.dumps(finite, indent=1, default=str, allow_nan=False) + "\n",
                                      encoding="utf-8")


def _save_interrupted(out: Path, progress: _Progress, started: float) -> TrainResult:
    """An interrupted run's folder: the weights as they are (with the optimizer state and the
    finished updates' counters, so ``resume`` goes on from here) and metrics.json: the last
    evaluation's figures, the steps done and ``interrupted: true``."""
    for file in progress.files:
        file.close()
    last = ""
    if progress.policy is not None and progress.optimizer is not None:
        checkpoints = progress.checkpoints or _Checkpoints(out)
        last = checkpoints.save_last(progress.policy, progress.meta, progress.optimizer,
                                     progress.global_step, progress.update)
    best = progress.checkpoints.best_path if progress.checkpoints is not None else ""
    metrics = dict(progress.history[-1]) if progress.history else {}
    minutes = (time.monotonic() - started) / 60
    metrics.update(step=progress.global_step, update=progress.update, minutes=minutes, best_checkpoint=best,
                   last_checkpoint=last, interrupted=True,
                   steps_per_s=progress.global_step / max(60 * minutes, 1e-9))
    _write_metrics(out, metrics)
    return TrainResult(metrics, progress.history, best, interrupted=True, last_checkpoint=last)


def resume_files(folder: str | Path) -> tuple[Path, Path]:
    """(last.pt, train_state.pt) of the run folder ``folder``; a :class:`PolicyError` naming
    the folder when it is not one (checked before any work)."""
    from planner.rl.checkpoint import PolicyError

    root = Path(folder)
    if not root.is_dir():
        raise PolicyError(f"--resume {folder}: no such folder (give the --out folder of an earlier run)",
                          path=str(folder))
    files = root / "last.pt", root / "train_state.pt"
    for file in files:
        if not file.is_file():
            raise PolicyError(f"--resume {folder}: no {file.name} there (not the --out folder of a "
                              "micromouse train run, or one stopped before its first checkpoint)", path=str(folder))
    return files


def _left_to_train(args: Args, update: int, steps_per_update: int) -> None:
    """Refuse a resumed run that has nothing left to do (it would write no checkpoint)."""
    from planner.rl.checkpoint import PolicyError

    total_updates = max(1, args.total_steps // steps_per_update)
    if update >= total_updates or (args.max_updates and update >= args.max_updates):
        limit = (f"--total-steps {args.total_steps} is {plural(total_updates, 'update')} "
                 f"of {steps_per_update} steps" if update >= total_updates else f"--max-updates is {args.max_updates}")
        raise PolicyError(f"--resume {args.resume}: that run already did {update} updates, and {limit}: "
                          "nothing is left to train (give more)", path=args.resume)


def _resume(folder: str | Path, policy: Any, optimizer: Any) -> tuple[int, int]:
    """Load a run folder's last weights and optimizer state into ``policy`` and ``optimizer``;
    returns (global step, update). One :class:`PolicyError` for a file that does not fit."""
    import torch

    from planner.rl.checkpoint import PolicyError

    weights, state_path = resume_files(folder)
    try:
        policy.load_state_dict(torch.load(weights, weights_only=True))
    except Exception:  # noqa: BLE001 (unreadable, or another network's tensors: the same fact)
        raise PolicyError(f"{weights}: its weights do not fit this run (another architecture, maze size "
                          "or damaged file)", path=str(weights)) from None
    try:
        state = torch.load(state_path, weights_only=True)
        optimizer.load_state_dict(state["optimizer"])
        return int(state["global_step"]), int(state["update"])
    except Exception:  # noqa: BLE001
        raise PolicyError(f"{state_path}: not a training state that fits this run", path=str(state_path)) from None


def train(args: Args, *, mazes: Sequence[Maze] | None = None, eval_mazes: Sequence[Maze] | None = None,
          on_progress: Callable[[dict[str, Any]], None] | None = None) -> TrainResult:
    """Train a policy; ``mazes`` (e.g. one explored contest maze) replaces ``args.maze_set``,
    ``eval_mazes`` the held-apart ``args.eval_set``. Returns metrics; writes ``args.out``.

    On KeyboardInterrupt the run folder keeps the last checkpoint and metrics.json, and
    :class:`TrainingInterrupted` (a KeyboardInterrupt) is raised with the result."""
    started = time.monotonic()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    progress = _Progress()
    try:
        return _train(args, mazes, eval_mazes, on_progress, out, started, progress)
    except KeyboardInterrupt:
        raise TrainingInterrupted(_save_interrupted(out, progress, started)) from None


def _train(args: Args, mazes: Sequence[Maze] | None, eval_mazes: Sequence[Maze] | None,
           on_progress: Callable[[dict[str, Any]], None] | None, out: Path, started: float,
           progress: _Progress) -> TrainResult:
    """:func:`train`'s work, filling ``progress`` in as it goes."""
    import torch
    from planner.rl import observation
    from planner.rl.evaluate import NetworkAgent, evaluate_agent, reference_times
    from planner.rl.mazesets import Curriculum, generate_set, time_tables
    from planner.rl.policy import PolicyMeta, build_policy
    from planner.rl.sim import BatchSim, MazePool, RewardConfig, action_table
    from planner.timing import load_timing

    if args.profile != "pivot":
        from planner.errors import PlanOptionError
        raise PlanOptionError(f"the RL sim runs the pivot profile only, not {args.profile!r}")
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    model = load_timing(args.timing)
    train_mazes = list(mazes) if mazes else generate_set(args.maze_set, seed=args.seed, model=model,
                                                         disagree_share=args.disagree_share)
    held = list(eval_mazes) if eval_mazes else (list(mazes) if mazes else
                                                generate_set(args.eval_set, seed=args.eval_seed))
    pool = MazePool.of(train_mazes)
    width, height = pool.size
    actions = action_table(max(width, height))
    tables = time_tables(actions, model, spread=args.timing_spread, seed=args.seed)
    reward = RewardConfig(args.goal_reward, args.time_weight, args.turn_cost, args.progress_weight,
                          args.stall, args.wrong_way)
    curriculum = Curriculum.of(train_mazes) if args.curriculum and len(train_mazes) > 1 else None
    sim = BatchSim(pool, tables, args.num_envs, max_steps=args.max_steps, reward=reward, seed=args.seed,
                   maze_weights=curriculum.weights(0.0) if curriculum else None)
    static = torch.as_tensor(observation.maze_features(pool))
    held_refs = [reference_times(m, model, args.profile) for m in held]
    held_names = [f"eval{i}" for i in range(len(held))]

    if args.architecture not in ("vin", "mlp"):
        raise ValueError(f"architecture must be vin or mlp, not {args.architecture!r}")
    if args.architecture == "mlp":
        from planner.rl.policy import SEED_FIELDS
        arch: dict[str, Any] = {"kind": "mlp", "fields": list(SEED_FIELDS), "hidden": args.hidden, "layers": 2}
    else:
        arch = {"kind": "value-iteration-network", "iterations": args.iterations,
                "grad_iterations": args.grad_iterations}
    meta = PolicyMeta(width, height, tuple(c.text for c in actions), args.timing, args.profile, arch,
                      tuple(observation.layout(width, height, len(actions))), args.reproduce,
                      {"args": asdict(args), "train_mazes": len(train_mazes), "eval_mazes": len(held)})
    policy = build_policy(meta)
    if args.architecture == "mlp":
        return _train_mlp(args, policy, meta, sim, pool, held, held_refs, model, out, started, rng, on_progress,
                          progress)
    optimizer = torch.optim.Adam(policy.parameters(), lr=args.learning_rate, eps=1e-5)
    global_step, update = _resume(args.resume, policy, optimizer) if args.resume else (0, 0)
    if args.resume:
        _left_to_train(args, update, args.num_envs * args.num_steps)
    progress.policy, progress.meta, progress.optimizer = policy, meta, optimizer
    progress.global_step, progress.update = global_step, update

    writer = None
    if args.tensorboard:
        try:
            from torch.utils.tensorboard import SummaryWriter
            writer = SummaryWriter(str(out / "tb"))
            progress.files.append(writer)
        except ImportError:
            writer = None

    n_envs, n_steps, n_actions = args.num_envs, args.num_steps, len(actions)
    mz = np.zeros((n_steps, n_envs), np.int64)
    xs, ys, hs = (np.zeros((n_steps, n_envs), np.int64) for _ in range(3))
    masks = np.zeros((n_steps, n_envs, n_actions), bool)
    acts = np.zeros((n_steps, n_envs), np.int64)
    logps, values, rewards, dones = (np.zeros((n_steps, n_envs)) for _ in range(4))
    h_, w_ = height, width
    q_all = torch.zeros(len(pool), 4, h_, w_, n_actions)
    v_all = torch.zeros(len(pool), 4, h_, w_)
    frozen_all = torch.zeros(len(pool), 4, h_ * w_)
    fresh = np.zeros(len(pool), bool)

    def ensure_plans(ids: np.ndarray) -> None:
        need = np.unique(ids[~fresh[ids]])
        if need.size:
            with torch.no_grad():
                for i in range(0, need.size, 64):
                    part = torch.as_tensor(need[i:i + 64])
                    plan = policy.plan(static[part])
                    q_all[part], v_all[part], frozen_all[part] = plan.q, plan.v, plan.frozen
            fresh[need] = True

    def state_values(ids: np.ndarray, x: np.ndarray, y: np.ndarray, h: np.ndarray) -> np.ndarray:
        ensure_plans(ids)
        v = v_all[torch.as_tensor(ids), torch.as_tensor(h), torch.as_tensor(y), torch.as_tensor(x)]
        return (policy.value_scale * v + policy.value_bias).detach().numpy()

    history: list[dict[str, Any]] = progress.history
    checkpoints = progress.checkpoints = _Checkpoints(out)
    stats: dict[str, float] = {}
    episode_times: list[float] = []
    episode_success: list[float] = []
    log_path = out / "log.csv"
    log_file = log_path.open("a" if args.resume else "w", newline="", encoding="utf-8")
    progress.files.append(log_file)
    log: csv.DictWriter | None = None
    total_updates = max(1, args.total_steps // (n_envs * n_steps))

    def out_of_budget() -> bool:
        """Stopped early by wall time or by ``max_updates`` (the schedule, e.g. the
        curriculum, still runs on ``total_steps``, so a stopped run can be replayed)."""
        return bool((args.max_minutes and time.monotonic() - started > 60 * args.max_minutes)
                    or (args.max_updates and update >= args.max_updates))

    while update < total_updates:
        if out_of_budget():
            break
        update += 1
        if curriculum is not None:
            sim.maze_weights = curriculum.weights(update / total_updates)
        fresh[:] = False
        # ---------------------------------------------------------------- rollout
        for t in range(n_steps):
            ids = sim.maze.copy()
            ensure_plans(ids)
            mask = sim.action_mask()
            mz[t], xs[t], ys[t], hs[t], masks[t] = ids, sim.x, sim.y, sim.h, mask
            with torch.no_grad():
                plan = (q_all, v_all, frozen_all)
                q = plan[0][torch.as_tensor(ids), torch.as_tensor(sim.h), torch.as_tensor(sim.y),
                            torch.as_tensor(sim.x)]
                logits = torch.where(torch.as_tensor(mask), q / policy.temperature(),
                                     torch.full_like(q, -1e9))
                dist = torch.distributions.Categorical(logits=logits)
                action = dist.sample()
                logps[t] = dist.log_prob(action).numpy()
                vv = plan[1][torch.as_tensor(ids), torch.as_tensor(sim.h), torch.as_tensor(sim.y),
                             torch.as_tensor(sim.x)]
                values[t] = (policy.value_scale * vv + policy.value_bias).numpy()
            acts[t] = action.numpy()
            result = sim.step(acts[t])
            r = result.reward.copy()
            trunc = np.nonzero(result.truncated)[0]
            if trunc.size:
                fs = result.final_state[trunc]
                r[trunc] += args.gamma * state_values(fs[:, 0], fs[:, 1], fs[:, 2], fs[:, 3])
            rewards[t] = r
            dones[t] = result.terminated | result.truncated
            for i in np.nonzero(dones[t])[0]:
                episode_success.append(float(result.terminated[i]))
                if result.terminated[i]:
                    episode_times.append(float(result.final_time[i]))
            global_step += n_envs
        next_value = state_values(sim.maze, sim.x, sim.y, sim.h)
        # ---------------------------------------------------------------- GAE
        advantages, returns = gae(rewards, values, dones, next_value, args.gamma, args.gae_lambda)
        # ---------------------------------------------------------------- update
        flat = lambda a: a.reshape(n_steps * n_envs, *a.shape[2:])  # noqa: E731
        b_mz, b_x, b_y, b_h = flat(mz), flat(xs), flat(ys), flat(hs)
        b_mask, b_act, b_logp = flat(masks), flat(acts), flat(logps)
        b_adv, b_ret, b_val = flat(advantages), flat(returns), flat(values)
        unique = np.unique(b_mz)
        clipfracs, kls = [], []
        for _ in range(args.update_epochs):
            order = rng.permutation(unique)
            for g in range(0, order.size, args.minibatch_mazes):
                group = order[g:g + args.minibatch_mazes]
                rows = np.nonzero(np.isin(b_mz, group))[0]
                local = {int(m): i for i, m in enumerate(group)}
                index = torch.as_tensor([local[int(m)] for m in b_mz[rows]])
                gt = torch.as_tensor(group)
                plan = policy.plan(static[gt], frozen_all[gt])
                logits, value = policy.head(plan, index, torch.as_tensor(b_x[rows]), torch.as_tensor(b_y[rows]),
                                            torch.as_tensor(b_h[rows]), torch.as_tensor(b_mask[rows]))
                logp_all = torch.log_softmax(logits, dim=1)
                act = torch.as_tensor(b_act[rows])
                new_logp = logp_all.gather(1, act[:, None])[:, 0]
                mask_t = torch.as_tensor(b_mask[rows])
                probs = logp_all.exp()
                entropy = -torch.where(mask_t, probs * logp_all, torch.zeros_like(probs)).sum(dim=1)
                log_ratio = new_logp - torch.as_tensor(b_logp[rows], dtype=torch.float32)
                ratio = log_ratio.exp()
                with torch.no_grad():
                    kls.append(float(((ratio - 1) - log_ratio).mean()))
                    clipfracs.append(float(((ratio - 1.0).abs() > args.clip_coef).float().mean()))
                adv = torch.as_tensor(b_adv[rows], dtype=torch.float32)
                if adv.numel() > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_loss = 0.5 * ((value - torch.as_tensor(b_ret[rows], dtype=torch.float32)) ** 2).mean()
                ent = entropy.mean()
                loss = pg_loss - args.ent_coef * ent + args.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(policy.parameters(), args.max_grad_norm)
                optimizer.step()
        progress.global_step, progress.update = global_step, update
        explained = 1 - np.var(b_ret - b_val) / (np.var(b_ret) + 1e-12)
        stats = {"policy_loss": pg_loss.item(), "value_loss": v_loss.item(), "entropy": ent.item(),
                 "approx_kl": float(np.mean(kls)), "clipfrac": float(np.mean(clipfracs)),
                 "explained_variance": float(explained)}
        # ---------------------------------------------------------------- evaluate / log
        last_update = update >= total_updates or out_of_budget()
        if update % args.eval_every == 0 or last_update:
            summary = evaluate_agent(NetworkAgent(policy), held, held_names, model, profile=args.profile,
                                     max_steps=args.max_steps, references=held_refs)["summary"]
            row = {"step": global_step, "update": update, "minutes": (time.monotonic() - started) / 60,
                   "eval_success_rate": summary["success_rate"],
                   "eval_median_ratio_fastest": summary["median_ratio_fastest"],
                   "eval_gap_closed": summary["gap_closed"], "eval_within_1pct": summary["within_1pct"],
                   "eval_mean_time_s": summary["mean_time_s"],
                   "train_success_rate": float(np.mean(episode_success)) if episode_success else math.nan,
                   "train_mean_time_s": float(np.mean(episode_times)) if episode_times else math.nan,
                   **stats, "temperature": policy.temperature().item(),
                   "costs": " ".join(f"{c:.4f}" for c in policy.costs().detach().tolist())}
            episode_times, episode_success = [], []
            history.append(row)
            if log is None:
                log = csv.DictWriter(log_file, fieldnames=list(row))
                if not args.resume:
                    log.writeheader()
            log.writerow(row)
            log_file.flush()
            if writer is not None:
                for k, v in row.items():
                    if isinstance(v, (int, float)) and v is not None and k != "step":
                        writer.add_scalar(k, v, global_step)
            checkpoints.save(eval_score(summary), policy, meta, optimizer, global_step, update)
            if on_progress is not None:
                on_progress({**row, "total_steps": args.total_steps})
            if checkpoints.patience_spent(args.patience):
                break
    log_file.close()
    if writer is not None:
        writer.close()
    return _finish_run(out, history, checkpoints.best_path, global_step, started)


def _train_mlp(args: Args, policy: Any, meta: Any, sim: Any, pool: Any, held: Sequence[Maze],
               held_refs: Sequence[Any], model: Any, out: Path, started: float, rng: np.random.Generator,
               on_progress: Callable[[dict[str, Any]], None] | None, progress: _Progress) -> TrainResult:
    """Plain masked PPO for :class:`planner.rl.policy.MlpPolicy` on the flat observation
    (the seed's design): same masking, valid-only entropy and truncation bootstrap as the
    VIN loop, shuffled minibatches of steps; evaluation, checkpoints and log as there."""
    import torch
    from planner.rl import observation
    from planner.rl.evaluate import NetworkAgent, evaluate_agent

    optimizer = torch.optim.Adam(policy.parameters(), lr=args.learning_rate, eps=1e-5)
    global_step, update = _resume(args.resume, policy, optimizer) if args.resume else (0, 0)
    if args.resume:
        _left_to_train(args, update, args.num_envs * args.num_steps)
    progress.policy, progress.meta, progress.optimizer = policy, meta, optimizer
    progress.global_step, progress.update = global_step, update
    static = observation.maze_features(pool)
    n_envs, n_steps, n_actions = args.num_envs, args.num_steps, sim.n_actions
    width, height = pool.size
    dim = observation.size(width, height, n_actions)
    obs_buf = np.zeros((n_steps, n_envs, dim), np.float32)
    masks = np.zeros((n_steps, n_envs, n_actions), bool)
    acts = np.zeros((n_steps, n_envs), np.int64)
    logps, values, rewards, dones = (np.zeros((n_steps, n_envs)) for _ in range(4))
    total_updates = max(1, args.total_steps // (n_envs * n_steps))
    history: list[dict[str, Any]] = progress.history
    checkpoints = progress.checkpoints = _Checkpoints(out)
    episode_times: list[float] = []
    episode_success: list[float] = []
    held_names = [f"eval{i}" for i in range(len(held))]
    log_file = (out / "log.csv").open("a" if args.resume else "w", newline="", encoding="utf-8")
    progress.files.append(log_file)
    log: csv.DictWriter | None = None

    def out_of_budget() -> bool:
        return bool((args.max_minutes and time.monotonic() - started > 60 * args.max_minutes)
                    or (args.max_updates and update >= args.max_updates))

    while update < total_updates and not out_of_budget():
        update += 1
        for t in range(n_steps):
            obs = observation.observe(sim, static)
            mask = sim.action_mask()
            obs_buf[t], masks[t] = obs, mask
            with torch.no_grad():
                obs_t = torch.as_tensor(obs)
                dist = torch.distributions.Categorical(logits=policy(obs_t, torch.as_tensor(mask)))
                action = dist.sample()
                logps[t] = dist.log_prob(action).numpy()
                values[t] = policy.value(obs_t).numpy()
            acts[t] = action.numpy()
            result = sim.step(acts[t])
            r = result.reward.copy()
            trunc = np.nonzero(result.truncated)[0]
            if trunc.size:
                fs = result.final_state[trunc]
                final_obs = observation.observe_states(pool, fs[:, 0], fs[:, 1], fs[:, 2], fs[:, 3],
                                                       acts[t][trunc], n_actions, static)
                with torch.no_grad():
                    r[trunc] += args.gamma * policy.value(torch.as_tensor(final_obs)).numpy()
            rewards[t] = r
            dones[t] = result.terminated | result.truncated
            for i in np.nonzero(dones[t])[0]:
                episode_success.append(float(result.terminated[i]))
                if result.terminated[i]:
                    episode_times.append(float(result.final_time[i]))
            global_step += n_envs
        with torch.no_grad():
            next_value = policy.value(torch.as_tensor(observation.observe(sim, static))).numpy()
        advantages, returns = gae(rewards, values, dones, next_value, args.gamma, args.gae_lambda)
        n_batch = n_steps * n_envs
        b_obs = torch.as_tensor(obs_buf.reshape(n_batch, dim))
        b_mask = torch.as_tensor(masks.reshape(n_batch, n_actions))
        b_act = torch.as_tensor(acts.reshape(-1))
        b_logp = torch.as_tensor(logps.reshape(-1), dtype=torch.float32)
        b_adv = torch.as_tensor(advantages.reshape(-1), dtype=torch.float32)
        b_ret = torch.as_tensor(returns.reshape(-1), dtype=torch.float32)
        chunk = max(1, n_batch // max(1, args.num_minibatches))
        kls, clipfracs = [], []
        for _ in range(args.update_epochs):
            order = torch.as_tensor(rng.permutation(n_batch))
            for g in range(0, n_batch, chunk):
                rows = order[g:g + chunk]
                logits = policy(b_obs[rows], b_mask[rows])
                logp_all = torch.log_softmax(logits, dim=1)
                new_logp = logp_all.gather(1, b_act[rows][:, None])[:, 0]
                probs = logp_all.exp()
                entropy = -torch.where(b_mask[rows], probs * logp_all, torch.zeros_like(probs)).sum(dim=1)
                log_ratio = new_logp - b_logp[rows]
                ratio = log_ratio.exp()
                with torch.no_grad():
                    kls.append(float(((ratio - 1) - log_ratio).mean()))
                    clipfracs.append(float(((ratio - 1.0).abs() > args.clip_coef).float().mean()))
                adv = b_adv[rows]
                if adv.numel() > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_loss = 0.5 * ((policy.value(b_obs[rows]) - b_ret[rows]) ** 2).mean()
                ent = entropy.mean()
                loss = pg_loss - args.ent_coef * ent + args.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(policy.parameters(), args.max_grad_norm)
                optimizer.step()
        progress.global_step, progress.update = global_step, update
        b_val = values.reshape(-1)
        explained = 1 - np.var(returns.reshape(-1) - b_val) / (np.var(returns.reshape(-1)) + 1e-12)
        stats = {"policy_loss": pg_loss.item(), "value_loss": v_loss.item(), "entropy": ent.item(),
                 "approx_kl": float(np.mean(kls)), "clipfrac": float(np.mean(clipfracs)),
                 "explained_variance": float(explained)}
        if update % args.eval_every == 0 or update >= total_updates or out_of_budget():
            summary = evaluate_agent(NetworkAgent(policy), held, held_names, model, profile=args.profile,
                                     max_steps=args.max_steps, references=held_refs)["summary"]
            row = {"step": global_step, "update": update, "minutes": (time.monotonic() - started) / 60,
                   "eval_success_rate": summary["success_rate"],
                   "eval_median_ratio_fastest": summary["median_ratio_fastest"],
                   "eval_gap_closed": summary["gap_closed"], "eval_within_1pct": summary["within_1pct"],
                   "eval_mean_time_s": summary["mean_time_s"],
                   "train_success_rate": float(np.mean(episode_success)) if episode_success else math.nan,
                   "train_mean_time_s": float(np.mean(episode_times)) if episode_times else math.nan, **stats}
            episode_times, episode_success = [], []
            history.append(row)
            if log is None:
                log = csv.DictWriter(log_file, fieldnames=list(row))
                if not args.resume:
                    log.writeheader()
            log.writerow(row)
            log_file.flush()
            train_success = row["train_success_rate"]
            checkpoints.save(eval_score(summary) + (0.0 if math.isnan(train_success) else train_success,),
                             policy, meta, optimizer, global_step, update)
            if on_progress is not None:
                on_progress({**row, "total_steps": args.total_steps})
            if checkpoints.patience_spent(args.patience):
                break
    log_file.close()
    return _finish_run(out, history, checkpoints.best_path, global_step, started)
