#!/usr/bin/env python3
"""Offline policy evaluation of an exported DDPG actor from shellflip MCAP logs.

Fitted Q Evaluation (``fqe.py``) of the actor in ``--policy FILE.npz`` (from
``shellflip export``) on the transitions logged in the given runs (any
controller's unpushed, stable episodes), reported as the estimated discounted
value from the logged start states with a bootstrap confidence interval over
episodes. When a run holds DDPG rollouts, the policy's actual Monte-Carlo
discounted return over them is printed too, with the estimate's error, and the
largest difference between the numpy actor's actions and the logged ones.
"""

from __future__ import annotations

import argparse
import json
import zipfile
from pathlib import Path

from shellflip_mcap import LogError, Run, read_runs, run_cli  # first: it sets numpy's thread count

# isort: split
import numpy as np

import shellflip
from fqe import FqeConfig, discounted_return, fqe

#: Column of each observation entry in ``Run``/``Episode`` observation arrays
#: (``shellflip.OBS_FIELDS``, the Rust side's ``Observation::to_array`` order).
COLUMN = {name: i for i, name in enumerate(shellflip.OBS_FIELDS)}

#: How each input feature named in the npz's ``features`` array (the Rust
#: side's ``shellflip.ACTOR_FEATURES``) is computed from observations: each
#: observation entry by its own name, and φ also as its sine and cosine.
FEATURES = {
    **{name: (lambda o, i=i: o[:, i]) for name, i in COLUMN.items()},
    "sin_phi": lambda o: np.sin(o[:, COLUMN["phi"]]),
    "cos_phi": lambda o: np.cos(o[:, COLUMN["phi"]]),
}


class Actor:
    """The DDPG actor as a numpy function (``docs/ddpg.md``): input features,
    batch norm with the running statistics, ReLU hidden layers, tanh output.

    It computes in float32 like the Rust actor (``control::ddpg::Policy``),
    with the batch norm folded the same way (scale = weight/√(var + ε),
    shift = bias − mean·scale), so it matches the logged actions to ≈ 1e-6
    (under 1e-5 at worst); in float64 the difference is of the same size.
    """

    def __init__(self, features: list[str], norm: dict[str, np.ndarray], layers: list[tuple[np.ndarray, np.ndarray]]):
        self.features = features
        f32 = np.float32
        inv = f32(1.0) / np.sqrt(norm["running_var"] + norm["eps"])
        self.scale = norm["weight"] * inv
        self.shift = norm["bias"] - norm["running_mean"] * self.scale
        self.layers = [(w.astype(f32), b.astype(f32)) for w, b in layers]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions (n,) in [−1, 1] for observations (n, 7) in ``Observation::to_array`` order."""
        obs = np.asarray(obs, dtype=np.float64)
        h = np.column_stack([FEATURES[f](obs) for f in self.features]).astype(np.float32)
        h = h * self.scale + self.shift
        for i, (w, b) in enumerate(self.layers):
            h = h @ w.T + b
            if i < len(self.layers) - 1:
                h = np.maximum(h, np.float32(0.0))
        return np.tanh(h[:, 0]).astype(np.float64)


def _actor_from_arrays(arrays: dict[str, np.ndarray]) -> Actor:
    """Maps the arrays of ``shellflip export`` onto :class:`Actor`.

    Names (``src/export.rs``, ``docs/ddpg.md``): ``bn.weight``, ``bn.bias``,
    ``bn.running_mean``, ``bn.running_var``, ``bn.eps``, then ``l0.weight``,
    ``l0.bias``, ``l1.…`` (the last is the output layer), and ``features``:
    the input feature names as UTF-8 bytes joined by commas.
    """
    try:
        features = bytes(arrays["features"].astype(np.uint8)).decode().split(",")
        norm = {k: arrays[f"bn.{k}"].astype(np.float32).reshape(-1)
                for k in ("weight", "bias", "running_mean", "running_var", "eps")}
        n_layers = sum(1 for k in arrays if k.startswith("l") and k.endswith(".weight"))
        layers = [(arrays[f"l{i}.weight"], arrays[f"l{i}.bias"]) for i in range(n_layers)]
    except KeyError as e:
        raise LogError(f"policy npz lacks array {e} (see docs/ddpg.md)") from None
    unknown = [f for f in features if f not in FEATURES]
    if unknown:
        raise LogError(f"policy npz uses unknown input feature(s) {', '.join(unknown)}")
    if not layers or layers[0][0].shape[1] != len(features) or layers[-1][0].shape[0] != 1:
        raise LogError("policy npz layers do not fit its features and one action output")
    return Actor(features, norm, layers)


def load_actor(path: str | Path) -> Actor:
    """Reads an actor exported by ``shellflip export DIR --npz FILE``."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such policy file")
    try:
        with np.load(path) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (ValueError, OSError, zipfile.BadZipFile) as e:
        raise LogError(f"{path}: not an npz file ({e})") from None
    return _actor_from_arrays(arrays)


def ddpg_episodes(runs: list[Run]) -> list:
    """The unpushed, stable DDPG episodes in ``runs``: the policy's own rollouts."""
    return [e for r in runs if r.controller == "ddpg" for e in r.plain if not e.unstable]


def action_mismatch(runs: list[Run], actor: Actor) -> float | None:
    """Largest |numpy actor − logged action| over every DDPG step in ``runs``, None without any."""
    diffs = [
        np.max(np.abs(actor(e.observations()) - e.states["action"]))
        for r in runs if r.controller == "ddpg" for e in r.episodes
    ]
    return float(max(diffs)) if diffs else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="RUN.mcap", help="logs whose transitions FQE learns from")
    parser.add_argument("--policy", required=True, metavar="FILE.npz", help="actor from shellflip export")
    d = FqeConfig()
    parser.add_argument("--gamma", type=float, default=d.gamma,
                        help=f"discount factor (default {d.gamma}, the gamma DDPG trains with)")
    parser.add_argument("--rff", type=int, default=d.rff, help=f"random Fourier features (default {d.rff})")
    parser.add_argument("--ridge", type=float, default=d.ridge,
                        help=f"ridge penalty per transition (default {d.ridge})")
    parser.add_argument("--bootstrap", type=int, default=d.bootstrap,
                        help=f"bootstrap resamples (default {d.bootstrap})")
    parser.add_argument("--seed", type=int, default=d.seed, help="seed of the features and the bootstrap")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    if not 0.0 < args.gamma < 1.0:
        raise LogError(f"--gamma must be in (0, 1), got {args.gamma}")
    if args.rff < 0 or args.bootstrap < 2 or args.ridge <= 0:
        raise LogError("--rff must be ≥ 0, --bootstrap ≥ 2 and --ridge > 0")
    actor = load_actor(args.policy)
    runs = read_runs(args.runs)
    cfg = FqeConfig(gamma=args.gamma, rff=args.rff, ridge=args.ridge, bootstrap=args.bootstrap, seed=args.seed)
    episodes = [e for r in runs for e in r.plain]
    est = fqe(episodes, actor, cfg)
    rollouts = ddpg_episodes(runs)
    mc = np.array([discounted_return(e, args.gamma) for e in rollouts])
    out = {
        "gamma": args.gamma,
        "fqe_value": est.value,
        "fqe_ci": [est.ci_low, est.ci_high],
        "ci_level": cfg.level,
        "episodes": est.episodes,
        "transitions": est.transitions,
        "iterations": est.iterations,
        "spectral_radius": est.spectral_radius,
        "bootstrap": cfg.bootstrap,
        "bootstrap_left_out": est.bootstrap_left_out,
        "mc_value": float(mc.mean()) if mc.size else None,
        "mc_sem": float(mc.std(ddof=1) / np.sqrt(mc.size)) if mc.size > 1 else None,
        "mc_episodes": int(mc.size),
        "mc_truncated_episodes": sum(e.end == "truncated" for e in rollouts),
        "error": est.value - float(mc.mean()) if mc.size else None,
        "max_action_diff": action_mismatch(runs, actor),
    }
    if args.json:
        print(json.dumps(out))
        return 0
    sources = ", ".join(sorted({r.controller for r in runs}))
    print(f"FQE (γ = {args.gamma}) from {est.episodes} episodes / {est.transitions} transitions of {sources}")
    print(f"  {est.iterations} iterations, spectral radius of the update {est.spectral_radius:.4f}, "
          f"{cfg.bootstrap - est.bootstrap_left_out} of {cfg.bootstrap} bootstrap resamples used")
    print(f"  estimated value   {est.value:.4f}   {100 * cfg.level:.0f} % CI [{est.ci_low:.4f}, {est.ci_high:.4f}]")
    if mc.size:
        sem = f" ± {out['mc_sem']:.4f} (s.e.)" if out["mc_sem"] is not None else ""
        print(f"  Monte-Carlo value {out['mc_value']:.4f}{sem} over {mc.size} logged DDPG episodes")
        print(f"  error             {out['error']:+.4f}")
        if out["mc_truncated_episodes"]:
            print(f"  ({out['mc_truncated_episodes']} of them truncated at the time limit: their return "
                  "lacks the tail γᵀ·V(s_T) that FQE bootstraps)")
        print(f"  numpy actor vs logged DDPG actions: max |Δa| = {out['max_action_diff']:.2e}")
    else:
        print("  (no DDPG rollouts among the runs: no Monte-Carlo value to compare)")
    return 0


if __name__ == "__main__":
    run_cli(main)
